"""The serial IMUs end to end, in real time: the demo's stand-ins with the IMU as Xsens MTData2
(config/demo-xsens.toml) or KVH 1750 frames (config/demo-kvh.toml) on a pseudo-terminal, NMEA on
another pty with RTCM from the loopback caster, the encoder on a virtual CAN bus, simulated PPS.
The daemon runs in-process for 8 s of the paper drive (4 s parked, then driving) from a
configured initial state; a ZeroMQ subscriber captures what it publishes, and the time tags of
the logged IMU samples are compared with the simulator's sample times.

Each run also has one 150 ms stall of the event loop, as a loaded host has now and then: the
IMU frames sent meanwhile reach the daemon in one read.
"""

import asyncio
import dataclasses
import statistics
import time
from pathlib import Path

import pytest

from surveynav.service.demo import run_demo
from surveynav.service.demo_rig import DemoPlan, simulate_plan
from surveynav.service.feeder import initial_section
from surveynav.service.rawlog import RawFlag, decode_raw, read_messages
from surveynav.service.sensors import ImuChannel
from test_demo_e2e import Capture, private_demo_text  # tests/service is on the path

ROOT = Path(__file__).resolve().parents[2]
KINDS = ("xsens", "kvh")
PLAN = DemoPlan(duration_s=8.0, start_offset_s=176.0)
NOMINAL_HZ = 100.0
# s after the loop starts (playback begins about 1.5 s in, stamping about a second later): the
# sample clocks are locked by then, and the rate the last status reports (over its last 5 s)
# does not include the stall
STALL_AT_S, STALL_S = 4.2, 0.15


@pytest.fixture(scope="module")
def drive():
    return simulate_plan(PLAN)


def serial_demo_config(kind: str, tmp: Path, drive) -> Path:
    """config/demo-KIND.toml with free ports, private ptys and CAN bus, the log under ``tmp``,
    and the simulator's truth while parked as the configured initial state."""
    text = (ROOT / "config" / f"demo-{kind}.toml").read_text()
    t0 = drive.start_t + PLAN.start_offset_s
    parked = dataclasses.replace(drive, imu=[s for s in drive.imu if s.t > t0])
    initial = '[initial]\nmode = "align"\n'
    assert initial in text
    text = private_demo_text(text, tmp).replace(initial, initial_section(parked))
    path = tmp / f"demo-{kind}.toml"
    path.write_text(text)
    return path


async def _with_a_stall(config: Path, drive):
    asyncio.get_running_loop().call_later(STALL_AT_S, time.sleep, STALL_S)
    return await run_demo(config, PLAN, live=False, drive=drive)


@pytest.fixture(scope="module", params=KINDS)
def serial_run(request, drive, tmp_path_factory):
    kind = request.param
    config = serial_demo_config(kind, tmp_path_factory.mktemp(f"demo-{kind}"), drive)
    endpoint = next(line.split('"')[1] for line in config.read_text().splitlines()
                    if line.startswith("endpoint"))
    cap = Capture(endpoint)
    cap.start()
    result = asyncio.run(_with_a_stall(config, drive))
    time.sleep(0.3)
    cap.stop.set()
    cap.join(2)
    return kind, result, cap.messages


def logged_imu(result) -> list[tuple[float, RawFlag, object, object]]:
    """``(GPS stamp, flag, record, played sample)`` for every IMU record in the run's log, the
    records decoded by the daemon's own channel for the run's [imu] settings.

    The stand-in sends every played sample in order, so the k-th record in the log is the k-th
    sample played (checked: the sensor's counter shows no gap, no frame was bad)."""
    channel = ImuChannel(result.rig.settings.imu)
    played = result.rig.imu
    out = []
    for topic, _enc, data, _t in read_messages(result.log_files[0]):
        if topic != "imu":
            continue
        raw = decode_raw(topic, data)
        for (t, flag), rec in zip(raw.stamps, channel.parse(raw.raw), strict=True):
            out.append((t, flag, rec, played[len(out)]))
    assert out and channel.missed == 0 and channel.stats.bad_frames == 0
    return out


def stamp_errors(result) -> list[tuple[float, RawFlag]]:
    """(logged stamp - the simulator's time of that sample, s; flag) per stamped IMU sample."""
    return [(t - sample.t, flag) for t, flag, _rec, sample in logged_imu(result)
            if not flag & RawFlag.UNSTAMPED]


def test_solutions_are_published_at_the_imu_rate(serial_run):
    kind, result, messages = serial_run
    assert result.exit_code == 0
    solutions = [m for t, m in messages if t == "solution"]
    statuses = [m for t, m in messages if t == "status"]
    assert len(solutions) > 400, kind  # 100 Hz from the first stamped sample
    assert {m["schema"] for _, m in messages} == {1}
    assert "DGPS_INS" in {m["mode"] for m in solutions}
    imu = statuses[-1]["sensors"]["imu"]
    # accepted samples per second: 100 Hz on an idle host; a loaded one (make test beside other
    # work) stalls the loop now and then (the stall test below: nothing may be dropped then)
    assert 0.8 * NOMINAL_HZ <= imu["rate_hz"] <= 1.1 * NOMINAL_HZ, imu
    assert imu["bad_frames"] == 0 and imu["missed"] == 0 and imu["frames"] >= imu["samples"] > 400
    assert statuses[-1]["filter"]["engine_errors"] == 0


def test_horizontal_error_against_the_truth(serial_run):
    kind, result, _messages = serial_run
    # the ch10 demo over the same span: about 0.4 m; a mounting or time tag that is wrong by a
    # sample period or more gives several metres
    assert result.summary["horizontal_rms_m"] < 1.5, (kind, result.summary)


def test_the_daemon_decodes_the_played_increments(serial_run):
    """The mounting end to end: the stand-in rotates the body-frame increments into the sensor
    frame with the config's mounting_rpy_deg, the daemon's parser rotates them back. A wrong
    or transposed mounting (the KVH's 90 deg yaw is not its own inverse) moves them by up to
    g * dt; float32 on the wire allows a few parts in 1e7."""
    kind, result, _messages = serial_run
    worst_dtheta = worst_dvel = 0.0
    for _t, _flag, rec, sample in logged_imu(result):
        worst_dtheta = max(worst_dtheta, *(abs(a - b) for a, b in zip(rec.dtheta, sample.dtheta)))
        worst_dvel = max(worst_dvel, *(abs(a - b) for a, b in zip(rec.dvel, sample.dvel)))
    assert worst_dtheta < 1e-8 and worst_dvel < 1e-6, (kind, worst_dtheta, worst_dvel)  # rad, m/s


def test_time_tags_agree_with_the_sample_times(serial_run):
    """Xsens: SampleTimeFine fitted to arrival - latency_s; KVH: arrival - latency_s. Both
    stand-ins deliver a frame one wire time after its sample, so the tags are the sample times
    up to the pty's and the loop's wake-up (a few tenths of a millisecond)."""
    kind, result, _messages = serial_run
    errors = [abs(e) for e, _flag in stamp_errors(result)]
    assert len(errors) > 400
    assert statistics.median(errors) < 1e-3, kind


def test_a_loop_stall_neither_drops_nor_mis_stamps_samples(serial_run):
    kind, result, _messages = serial_run
    stamped = stamp_errors(result)
    dropped = [f for _e, f in stamped if f & (RawFlag.LATE | RawFlag.DUPLICATE)]
    worst = max(abs(e) for e, _f in stamped)
    assert not dropped and worst < 2e-3, (kind, len(dropped), worst)
