"""`surveynav run` as a process: it publishes status, logs what a bridge sends, and on SIGTERM or
SIGINT finishes its MCAP file and exits 0 within 2 s."""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from surveynav.protocols.ch10_1553 import load_ins_map
from surveynav.service.loginfo import summarize
from surveynav.service.publisher import subscribe
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario
from surveynav.sim.standin_bridge import bridge_datagrams

ROOT = Path(__file__).resolve().parents[2]


def _port(kind):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _config(tmp: Path) -> tuple[Path, int, str]:
    udp, zport = _port(socket.SOCK_DGRAM), _port(socket.SOCK_STREAM)
    endpoint = f"tcp://127.0.0.1:{zport}"
    text = f"""
[imu]
protocol = "ch10"
port = {udp}
message_map = "{ROOT}/drivers/ins-1553.toml"
[publish]
endpoint = "{endpoint}"
[log]
directory = "{tmp}/runs"
"""
    path = tmp / "imu-only.toml"
    path.write_text(text)
    return path, udp, endpoint


class _NotifySocket(threading.Thread):
    """What systemd would receive on NOTIFY_SOCKET (read continuously: the queue holds only 10)."""

    def __init__(self, path: Path) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.1)
        self.said: list[str] = []
        self.done = threading.Event()
        self.start()

    def run(self) -> None:
        while not self.done.is_set():
            try:
                self.said.append(self.sock.recv(4096).decode())
            except socket.timeout:
                pass
        self.sock.close()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_finishes_the_log_and_exits_0(tmp_path, sig):
    config, udp, endpoint = _config(tmp_path)
    notify = _NotifySocket(tmp_path / "notify")
    env = dict(os.environ, NOTIFY_SOCKET=str(tmp_path / "notify"), WATCHDOG_USEC="1000000")
    proc = subprocess.Popen([sys.executable, "-m", "surveynav.cli", "run", "--config", str(config)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    sub = subscribe(endpoint, ["status"])
    try:
        assert sub.poll(15000), "no status from the daemon"
        status = json.loads(sub.recv_multipart()[1])
        assert status["schema"] == 1 and status["mode"] in ("ALIGNING", "DEGRADED")
        drive = simulate(load_scenario("paper"), 1, duration_s=3.0)
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _t, datagram in bridge_datagrams(drive.imu[:280], load_ins_map(str(ROOT / "drivers" / "ins-1553.toml"))):
            out.sendto(datagram, ("127.0.0.1", udp))
            time.sleep(0.002)
        out.close()
        time.sleep(1.2)
        t0 = time.monotonic()
        proc.send_signal(sig)
        rc = proc.wait(timeout=5)
        elapsed = time.monotonic() - t0
    finally:
        sub.close(linger=0)
        if proc.poll() is None:
            proc.kill()
    assert rc == 0, proc.stderr.read().decode()
    assert elapsed < 2.0
    time.sleep(0.2)
    notify.done.set()
    notify.join(1)
    said = notify.said
    assert any("READY=1" in m for m in said) and any("STOPPING=1" in m for m in said)
    assert any(m.startswith("STATUS=") or "\nSTATUS=" in m for m in said)
    assert any("WATCHDOG=1" in m for m in said)
    (log,) = list((tmp_path / "runs").glob("*.mcap"))
    info = summarize(log)
    assert info["complete"]
    # status at its configured 1 Hz although the watchdog (WATCHDOG_USEC 1 s) is pinged at 2 Hz;
    # a status is also published at each mode change (logged on the "mode" channel) and at the
    # stop, which a rate over a run this short must not count (it made this flaky)
    events = info["channels"].get("mode", {}).get("messages", 0) + 1
    periodic = info["channels"]["status"]["messages"] - events
    assert periodic >= 2
    assert periodic <= info["duration_s"] + 1.5  # 1 Hz; at 2 Hz about twice that
    pings = sum(m.count("WATCHDOG=1") for m in said)
    assert pings >= 1.5 * periodic - 2
    # (a UDP port silent for 2 s is rebound, as a vanished bridge would be: a few may be lost)
    assert info["channels"]["imu"]["messages"] >= 50


@pytest.mark.parametrize("delay_s,sig", [(0.25, signal.SIGTERM), (0.6, signal.SIGTERM),
                                         (0.12, signal.SIGINT)])
def test_a_signal_during_start_up_exits_0(tmp_path, delay_s, sig):
    """SIGTERM while the interpreter loads the libraries or the daemon is being built: exit 0,
    not death by the signal (-15); Ctrl-C right after Enter: 0, not a KeyboardInterrupt
    traceback (130)."""
    config, _udp, _endpoint = _config(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "surveynav.cli", "run", "--config", str(config)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(delay_s)
    proc.send_signal(sig)
    try:
        rc = proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 0, (rc, proc.stderr.read().decode()[-500:])
