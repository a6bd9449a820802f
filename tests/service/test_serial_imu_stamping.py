"""Serial IMU frames through the daemon's data path (Pipeline: channel, Stamping, merge) with
synthetic arrival times: no sockets, no real time, so the cases a loaded host or a long-running
sensor produces can be made exactly.

The host clock is locked to GPS by PPS edges given up front; each frame arrives one wire time
(the config's ``latency_s``) plus 0.2 ms after its sample, one frame per read, except where a
case says otherwise. The frames are the demo stand-in's (``serial_schedule``) for the demo
configs' [imu] sections.
"""

import math

import pytest

from surveynav.service import demo_rig
from surveynav.service.pipeline import Pipeline
from surveynav.service.sensors import ImuChannel, Kind, Stamping
from surveynav.service.timing import TimeKeeper
from surveynav.settings import load_settings
from surveynav.service.feeder import NullEngine
from surveynav.sim.imu_encode import serial_schedule
from surveynav.commands.demo import IMU_CONFIGS
from surveynav.types import ImuSample, PpsEdge

RATE_HZ = 100.0
T0 = 1_400_000_000.0  # GPS s of the first sample (since 1980, as the demo plays)
HOST_OFFSET_NS = 5_000_000_000_000  # host monotonic ns = GPS ns - this
PTY_WAKEUP_NS = 200_000  # ns, the pty's and the loop's share of the arrival delay


class _Stamps:
    """Stands in for the raw log: keeps the stamps the pipeline gives each read's records."""

    def __init__(self) -> None:
        self.stamps: list[tuple[float, object]] = []

    def write_raw(self, channel, host_ns, stamps, raw, flags) -> None:
        self.stamps += stamps

    def write_json(self, *args) -> None:
        pass


def run(kind: str, seconds: float = 10.0, stall: tuple[float, float] | None = None,
        sample_time_fine0: int = demo_rig.XSENS_SAMPLE_TIME_FINE0,
        lost: tuple[float, float] | None = None):
    """Feed ``seconds`` of frames; ``stall=(start_s, length_s)``: no read happens meanwhile,
    the frames due then arrive together when it ends; ``lost=(start_s, length_s)``: the frames
    due then never arrive (a line dropout). Returns (stamp errors s, pipeline)."""
    imu = load_settings(IMU_CONFIGS[kind]).imu
    samples = [ImuSample(T0 + i / RATE_HZ, (1e-6, -2e-6, 5e-7), (0.001, -0.002, -0.0981), i)
               for i in range(round(seconds * RATE_HZ))]
    mount = demo_rig.Mounting.from_euler_deg(*imu.mounting_rpy_deg)
    frames = serial_schedule(samples, kind, mounting=mount, baud=demo_rig._serial_baud(
        imu.source.url), sample_time_fine0=sample_time_fine0)
    tk = TimeKeeper(use_pps=True)
    for sec in range(math.floor(T0) - 2, math.ceil(T0 + seconds) + 1):
        assert tk.host.add_pps(PpsEdge(sec * 10**9 - HOST_OFFSET_NS, sec, "test"))
    log = _Stamps()
    pipe = Pipeline({"imu": ImuChannel(imu)},
                    {"imu": Stamping(Kind.IMU, tk.host, RATE_HZ, imu.latency_s)}, tk, NullEngine(),
                    1.0, lambda sol: None, log, nominal_hz={"imu": RATE_HZ})
    reads: list[tuple[int, bytes]] = []
    if lost is not None:
        kept = [k for k, (t_rel, _) in enumerate(frames) if not lost[0] <= t_rel < sum(lost)]
        frames, samples = [frames[k] for k in kept], [samples[k] for k in kept]
    for t_rel, frame in frames:
        due = round((T0 + t_rel) * 1e9) - HOST_OFFSET_NS + PTY_WAKEUP_NS
        if stall is not None and stall[0] <= t_rel < stall[0] + stall[1]:
            due = round((T0 + stall[0] + stall[1]) * 1e9) - HOST_OFFSET_NS + PTY_WAKEUP_NS
            if reads and reads[-1][0] == due:
                reads[-1] = (due, reads[-1][1] + frame)
                continue
        reads.append((due, frame))
    for host_ns, data in sorted(reads, key=lambda r: r[0]):
        pipe.on_bytes("imu", data, host_ns)
    errors = [t - s.t for (t, _flag), s in zip(log.stamps, samples, strict=True)
              if not math.isnan(t)]
    return errors, pipe


@pytest.mark.parametrize("kind", ["xsens", "kvh"])
def test_frames_read_one_by_one_are_stamped_with_their_sample_times(kind):
    errors, pipe = run(kind)
    h = pipe.health["imu"]
    assert h.late == h.duplicate == h.missed == 0 and h.samples == len(errors) > 900
    assert max(abs(e) for e in errors) < 0.3e-3  # s: the pty's wake-up, nothing else


@pytest.mark.parametrize("kind", ["xsens", "kvh"])
@pytest.mark.parametrize("stall_s", [0.15, 1.5, 3.0])
def test_a_stall_neither_drops_nor_mis_stamps_samples(kind, stall_s):
    """One longer than the KVH sequence's wrap (1.28 s) too: the frames that waited are all in
    the one read, a sequence step apart."""
    errors, pipe = run(kind, stall=(5.0, stall_s))
    h = pipe.health["imu"]
    assert h.late == h.duplicate == 0, (h.late, h.duplicate)
    assert max(abs(e) for e in errors) < 1e-3


@pytest.mark.parametrize("kind", ["xsens", "kvh"])
@pytest.mark.parametrize("lost_s", [0.5, 1.5, 3.0])
def test_frames_lost_for_longer_than_the_sequence_wrap_keep_their_times(kind, lost_s):
    """A KVH frame's 7-bit sequence wraps every 1.28 s at 100 Hz: after 1.5 s of lost frames
    its shortest step is 0.22 s, and the frames after the dropout were stamped 1.28 s early
    until a second of rejects restarted the sample clock. The host time says how many wraps."""
    errors, pipe = run(kind, lost=(5.0, lost_s))
    h = pipe.health["imu"]
    assert h.late == h.duplicate == 0, (h.late, h.duplicate)
    assert len(errors) > 900 - 100 * lost_s and max(abs(e) for e in errors) < 1e-3
    assert pipe.stampings["imu"].device.device.stats.restarts == 0


def test_xsens_sample_time_fine_wrap_changes_nothing():
    errors, pipe = run("xsens", sample_time_fine0=2**32 - 50_000)  # wraps 5 s in
    h = pipe.health["imu"]
    assert h.late == h.duplicate == 0, (h.late, h.duplicate)
    assert max(abs(e) for e in errors) < 1e-3


def test_kvh_samples_flagged_invalid_are_logged_not_fed():
    """A KVH 1750 frame whose status byte has a gyro or accelerometer valid bit off is stamped
    and logged with flag INVALID, counted in sensors.imu.invalid, and not fed to the engine."""
    from surveynav.service.rawlog import RawFlag
    from surveynav.sim.imu_encode import kvh_frame

    errors, pipe = run("kvh", seconds=2.0)
    fed_clean = pipe.fed
    imu = load_settings(IMU_CONFIGS["kvh"]).imu
    mount = demo_rig.Mounting.from_euler_deg(*imu.mounting_rpy_deg)
    tk = TimeKeeper(use_pps=True)
    for sec in range(math.floor(T0) - 2, math.ceil(T0 + 3) + 1):
        assert tk.host.add_pps(PpsEdge(sec * 10**9 - HOST_OFFSET_NS, sec, "test"))
    log = _Stamps()
    pipe = Pipeline({"imu": ImuChannel(imu)},
                    {"imu": Stamping(Kind.IMU, tk.host, RATE_HZ, imu.latency_s)}, tk, NullEngine(),
                    1.0, lambda sol: None, log, nominal_hz={"imu": RATE_HZ})
    bad = {50, 51, 120}
    for i in range(200):
        s = ImuSample(T0 + i / RATE_HZ, (1e-6, -2e-6, 5e-7), (0.001, -0.002, -0.0981), i)
        frame = kvh_frame(s, i, mounting=mount, status=0x73 if i in bad else 0x77)
        host_ns = round(s.t * 1e9) - HOST_OFFSET_NS + round(imu.latency_s * 1e9) + PTY_WAKEUP_NS
        pipe.on_bytes("imu", frame, host_ns)
    flags = [flag for _t, flag in log.stamps]
    assert [i for i, f in enumerate(flags) if f is RawFlag.INVALID] == sorted(bad)
    assert pipe.health["imu"].invalid == 3 and pipe.health["imu"].drops >= 3
    assert pipe.fed == fed_clean - 3  # 200 frames either way, three of them held back
