"""End to end, in real time: the demo's stand-ins (1553 bridge on UDP, NMEA on a pty with RTCM from
the loopback caster, encoder on a virtual CAN bus, simulated PPS) feed the daemon for about 10 s.
A ZeroMQ subscriber captures what is published; the receiver's pty vanishes and comes back in the
middle. Then the MCAP log is replayed through the same parsers and the engine: the solutions are
exactly the ones published live."""

import asyncio
import json
import socket
import threading
import time
from pathlib import Path

import pytest
import zmq

from surveynav.dataset import run_engine
from surveynav.service.demo import run_demo
from surveynav.service.demo_rig import DemoPlan
from surveynav.service.loginfo import summarize
from surveynav.service.messages import numeric_part, solution_message
from surveynav.service.publisher import subscribe
from surveynav.service.replay import load_mcap_dataset

ROOT = Path(__file__).resolve().parents[2]


def _free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def private_demo_text(text: str, tmp: Path) -> str:
    """A demo config's text with free ports, a private CAN bus and ptys, the log under ``tmp``
    and absolute driver paths, so that tests can run beside each other and a demo."""
    zmq_port = _free_port()
    return (text.replace("port = 15600", f"port = {_free_port(socket.SOCK_DGRAM)}")
            .replace("127.0.0.1:12101", f"127.0.0.1:{_free_port()}")
            .replace("tcp://127.0.0.1:5557", f"tcp://127.0.0.1:{zmq_port}")
            .replace('"surveynav-demo"', f'"surveynav-test-{zmq_port}"')
            .replace('"../runs/demo/ttyGNSS"', f'"{tmp}/ttyGNSS"')
            .replace('"../runs/demo/ttyIMU"', f'"{tmp}/ttyIMU"')
            .replace('directory = "../runs"', f'directory = "{tmp}/runs"')
            .replace('"../drivers/', f'"{ROOT}/drivers/'))


def demo_config(tmp: Path, align_s: float = 3.0) -> Path:
    """config/demo.toml made private (:func:`private_demo_text`), the live outputs on."""
    text = private_demo_text((ROOT / "config" / "demo.toml").read_text(), tmp)
    text = (text.replace("align_s = 15.0", f"align_s = {align_s}")
            .replace("[outputs.gpsd]\nenabled = false", "[outputs.gpsd]\nenabled = true\nport = 0")
            .replace("[outputs.nmea]\nenabled = false", "[outputs.nmea]\nenabled = true\nport = 0"))
    path = tmp / "demo.toml"
    path.write_text(text)
    return path


class Capture(threading.Thread):
    def __init__(self, endpoint: str) -> None:
        super().__init__(daemon=True)
        self.sock = subscribe(endpoint)
        self.messages: list[tuple[str, dict]] = []
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            if self.sock.poll(100):
                topic, body = self.sock.recv_multipart()
                self.messages.append((topic.decode(), json.loads(body)))
        self.sock.close(linger=0)


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("demo")
    config = demo_config(tmp)
    endpoint = next(line.split('"')[1] for line in config.read_text().splitlines()
                    if line.startswith("endpoint"))
    cap = Capture(endpoint)
    cap.start()
    plan = DemoPlan(duration_s=10.0, start_offset_s=176.0)
    result_box = {}

    def vanish_and_return():
        time.sleep(6.0)
        rig = result_box.get("rig")
        if rig is not None:
            rig.gnss_pty.vanish()
            time.sleep(1.2)
            rig.gnss_pty.reappear()

    import surveynav.service.demo as demo_mod

    original = demo_mod.DemoRig

    class RecordingRig(original):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            result_box["rig"] = self

    demo_mod.DemoRig = RecordingRig
    try:
        threading.Thread(target=vanish_and_return, daemon=True).start()
        result = asyncio.run(run_demo(config, plan, live=False))
    finally:
        demo_mod.DemoRig = original
    time.sleep(0.3)
    cap.stop.set()
    cap.join(2)
    return result, cap.messages


def test_demo_navigates_publishes_and_logs(demo_run):
    result, messages = demo_run
    assert result.exit_code == 0
    # every source (PPS, NTRIP, CAN, pty, UDP), both live outputs and the log: stopped within 2 s
    assert result.shutdown_s is not None and result.shutdown_s < 2.0
    solutions = [m for t, m in messages if t == "solution"]
    statuses = [m for t, m in messages if t == "status"]
    assert len(solutions) > 300  # 100 Hz after alignment
    assert all(m["schema"] == 1 for _, m in messages)
    assert {"DGPS_INS"} <= {m["mode"] for m in solutions}
    assert len(statuses) >= 5
    last = statuses[-1]
    assert last["sensors"]["imu"]["rate_hz"] > 90
    # the host clock locks after 5 labelled PPS edges; labels pause while the receiver is away
    assert {"LOCKING", "LOCKED"} & {m["time_sync"]["state"] for m in statuses}
    assert max(m["time_sync"]["pps_labelled"] for m in statuses) >= 3
    assert last["sensors"]["gnss"]["reopens"] >= 1  # the pty vanished and came back
    assert last["corrections"]["frames"] > 0
    assert result.summary["horizontal_rms_m"] < 5.0
    assert last["outputs"]["nmea"]["epochs"] > 5 and last["outputs"]["gpsd"]["port"] > 0
    (log,) = result.log_files
    info = summarize(log)
    assert info["complete"] and {"imu", "gnss", "wheel", "rtcm", "pps", "solution", "status",
                                 "truth"} <= set(info["channels"])
    ch = info["channels"]
    assert 90 < ch["imu"]["rate_hz"] < 110  # (the GNSS pty vanishes for a while in this run)
    # the truth is written in bursts ahead of the drive: a rate over the log, not over the burst
    assert ch["truth"]["rate_hz"] < ch["truth"]["messages"] / info["duration_s"] * 1.5


def test_replay_reproduces_the_published_solutions(demo_run):
    result, messages = demo_run
    live = [m for t, m in messages if t == "solution"]
    dataset = load_mcap_dataset(result.log_files[0])
    assert dataset.mismatches == 0 and dataset.truth is not None
    replayed = [solution_message(s) for s in run_engine(dataset).solutions]
    by_t = {m["t_gps_s"]: numeric_part(m) for m in replayed}
    assert len(live) > 300
    assert all(numeric_part(m) == by_t[m["t_gps_s"]] for m in live)
    assert len(replayed) == len(result.solutions)


def test_a_log_cut_short_still_replays(demo_run, tmp_path):
    result, _messages = demo_run
    data = result.log_files[0].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])  # as a power cut leaves it: no summary
    full = load_mcap_dataset(result.log_files[0])
    part = load_mcap_dataset(cut)
    assert 0 < len(part.imu) < len(full.imu)
    assert part.imu == full.imu[: len(part.imu)]
    assert not summarize(cut)["complete"]
