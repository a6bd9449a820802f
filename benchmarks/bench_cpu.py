"""CPU share of one core and resident memory of `surveynav run` in real time.

A daemon process is fed by a LiveFeeder (the paper drive as Chapter 10 packets on UDP, DGPS NMEA
at 1 Hz on a pty, MCAP log on) at 100 Hz and at 200 Hz IMU. CPU = (utime + stime) of the daemon
process over the measured span / wall time, from /proc. Resident memory (VmRSS) is sampled every
few seconds of the 200 Hz run; the growth is the last minus the first sample after start-up.
Targets: CPU <= 10 % of a core at 200 Hz; memory flat (growth < 5 MB) over 30 minutes.

    .venv/bin/python benchmarks/bench_cpu.py                 # 60 s at 100 Hz, 30 min at 200 Hz
    .venv/bin/python benchmarks/bench_cpu.py --duration 60   # both runs 60 s
    .venv/bin/python benchmarks/bench_cpu.py --rate 200      # the 30-minute soak only
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TICK = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime, stime


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _drive(rate_hz: float):
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, imu=dataclasses.replace(sc.imu, rate_hz=rate_hz))
    d = simulate(sc, 1)
    t0 = d.start_t + 170.0  # 10 s of static alignment left, then the laps
    d.imu = [s for s in d.imu if s.t > t0]
    d.gnss = [f for f in d.gnss if f.t > t0]
    return d


def measure(rate_hz: float, duration_s: float, warmup_s: float = 20.0) -> dict:
    from surveynav.protocols.ch10_1553 import load_ins_map
    from surveynav.service.feeder import LiveFeeder, bench_config
    from surveynav.sim.standin_serial import PtyStandin

    drive = _drive(rate_hz)
    mmap = str(ROOT / "drivers" / "ins-1553.toml")
    with tempfile.TemporaryDirectory() as tmp:
        config, udp, _endpoint, link = bench_config(tmp, rate_hz=rate_hz, gnss=True, align_s=8.0,
                                                    message_map=mmap)
        pty = PtyStandin((), link=link).start()
        proc = subprocess.Popen([sys.executable, "-m", "surveynav.cli", "run", "--config", config,
                                 "--log-level", "WARNING"])
        time.sleep(3.0)
        feeder = LiveFeeder(drive, load_ins_map(mmap), ("127.0.0.1", udp), rate_hz=rate_hz,
                            nmea_write=pty.write).start()
        time.sleep(warmup_s)  # alignment and the first fixes
        cpu0, wall0 = _cpu_s(proc.pid), time.monotonic()
        rss = [(0.0, _rss_mb(proc.pid))]
        while time.monotonic() - wall0 < duration_s:
            time.sleep(min(5.0, duration_s))
            rss.append((time.monotonic() - wall0, _rss_mb(proc.pid)))
        cpu = (_cpu_s(proc.pid) - cpu0) / (time.monotonic() - wall0)
        sent = feeder.sent
        feeder.stop()
        proc.terminate()
        proc.wait(timeout=10)
        pty.close()
    return {"rate_hz": rate_hz, "cpu_share": cpu, "rss_mb": rss, "imu_sent": sent,
            "duration_s": duration_s}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=None,
                    help="s measured in each run (default: 60 s at 100 Hz, 1800 s at 200 Hz)")
    ap.add_argument("--rate", type=float, action="append", default=None,
                    help="IMU rate to run, Hz (repeatable; default: 100 and 200)")
    args = ap.parse_args()
    print(f"host: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} "
          "(other processes inflate these figures)")
    for rate, default in ((100.0, 60.0), (200.0, 1800.0)):
        if args.rate and rate not in args.rate:
            continue
        res = measure(rate, args.duration or default)
        rss = [m for _, m in res["rss_mb"]]
        print(f"{rate:5.0f} Hz IMU: CPU {100 * res['cpu_share']:5.1f} % of one core over "
              f"{res['duration_s']:.0f} s; RSS {rss[0]:.1f} -> {rss[-1]:.1f} MB "
              f"(growth {rss[-1] - rss[0]:+.2f} MB, max {max(rss):.1f} MB)")
        if res["duration_s"] >= 600:  # the trajectory: a rise that levels off is not a leak
            marks = [(t, m) for t, m in res["rss_mb"] if t == 0 or int(t // 300) != int((t - 5) // 300)]
            print("       RSS over the run: " + ", ".join(f"{t / 60:.0f} min {m:.1f} MB" for t, m in marks))
            half = [m for t, m in res["rss_mb"] if t >= res["duration_s"] / 2]
            print(f"       growth over the second half: {half[-1] - half[0]:+.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
