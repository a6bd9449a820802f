"""Latency from an IMU sample's arrival to its solution on the ZeroMQ socket, at 200 Hz.

A `surveynav run` process is fed in real time by a LiveFeeder (the paper drive at 200 Hz as
Chapter 10 packets on UDP, DGPS NMEA at 1 Hz on a pty; with --no-gnss the IMU alone, started
from a given initial state, navigating free-inertial). Prints p50, p99 and max of:

* ``sent_to_socket`` -- the issue's figure: from the sample's send in the feeder to the moment
  the daemon put its solution on the ZeroMQ socket (the wall-clock time the daemon logged with
  the published body, less the send's wall-clock time, taken as it was sent). Target: p99 <= 5 ms.
* ``all`` -- end to end: a subscriber in a third process takes every published solution; its
  receive time minus the send time (both CLOCK_MONOTONIC, shared by all processes). This adds
  the subscriber's own wake-up, which on a 2-CPU host competes with the feeder and the daemon.

    .venv/bin/python benchmarks/bench_latency.py [--duration 30] [--rate 200] [--no-gnss]
                                                 [--fifo PRIO]

``--fifo 20`` runs the daemon under SCHED_FIFO, as ``CPUSchedulingPolicy=fifo`` in a drop-in
for the systemd unit would (docs/service.md; the shipped unit does not ask for it): the daemon then preempts the feeder and the subscriber, which on a
2-CPU host otherwise take its CPU at the moment a sample arrives.

With GNSS, a fix reaches the daemon ~50 ms after its epoch (NMEA latency); the daemon does not
hold IMU samples back for it but rewinds the engine when it comes (surveynav.livefeed), which
costs the next sample ~2 ms: the figures are printed with and without the samples in the first
0.15 s after an epoch (``between_epochs``).
``socket_on_time`` keeps the samples the feeder sent less than 1 ms late, i.e. not in a burst of
catch-up sends after a stall of the feeder (which queue in the daemon behind each other).
``in_daemon`` is the part spent inside the daemon, from its read of the datagram to the
publication of the solution (from the MCAP log); the rest is the host's scheduling of three
processes (feeder, daemon, subscriber) and the sockets. ``feeder wake-up`` is measured during the
run: how late the feeder's sending thread woke for each sample behind its due time (catch-up after
a stall included), the same host delay the daemon meets when a datagram wakes it, but outside
every figure above (each starts at the send). ``host baseline`` is measured first: a
UDP round trip through a Python process doing ~0.2 ms of work per message at the same rate, the
floor this host's scheduler puts under any figure here (a busy or virtualized host shows it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


_RECEIVER = """
import json, signal, sys, time
from surveynav.service.publisher import subscribe
signal.signal(signal.SIGTERM, lambda *a: sys.exit(0))
sock = subscribe(sys.argv[1], ["solution"])
out = open(sys.argv[2], "w")
try:
    while True:
        body = sock.recv_multipart()[1]
        ns = time.monotonic_ns()
        out.write(f"{json.loads(body)['t_gps_s']!r} {ns}" + chr(10))
finally:
    out.close()
"""


_ECHO = """
import json, socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1], flush=True)
out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
while True:
    data, peer = s.recvfrom(4096)
    for i in range(40):  # ~0.2 ms of Python, about what the daemon does per sample
        json.dumps({"t": i * 1.5, "v": [1.0] * 20})
    out.sendto(data, ("127.0.0.1", int(sys.argv[1])))
"""


def host_baseline(rate_hz: float, seconds: float = 10.0) -> list[float]:
    """Round trips through a trivial Python UDP echo process at the IMU rate, ms: what the host's
    scheduling alone gives two processes, the floor under the daemon's figures."""
    import socket

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(1.0)
    echo = subprocess.Popen([sys.executable, "-c", _ECHO, str(rx.getsockname()[1])],
                            stdout=subprocess.PIPE, text=True)
    port = int(echo.stdout.readline())
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    out = []
    try:
        start = time.monotonic()
        for i in range(int(seconds * rate_hz)):
            delay = start + i / rate_hz - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            a = time.monotonic_ns()
            tx.sendto(b"x" * 200, ("127.0.0.1", port))
            try:
                rx.recvfrom(4096)
            except TimeoutError:
                continue
            out.append((time.monotonic_ns() - a) / 1e6)
    finally:
        echo.kill()
        echo.wait()
    return out


STALL_PROBE_S = 5.0  # s, length of the host stall probe


def host_stalls(seconds: float = STALL_PROBE_S, gap_s: float = 0.001) -> list[float]:
    """Gaps longer than ``gap_s`` in a thread that does nothing but read the clock, ms: the time
    the host took the CPU away from a runnable thread (other processes, or the hypervisor; an
    idle bare-metal machine shows few or none over 1 ms). Like cyclictest, without the sleep."""
    gaps, last = [], time.perf_counter()
    end = last + seconds
    while last < end:
        now = time.perf_counter()
        if now - last > gap_s:
            gaps.append((now - last) * 1e3)
        last = now
    return gaps


def _drive(rate_hz: float, offset_s: float, seconds: float):
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, imu=dataclasses.replace(sc.imu, rate_hz=rate_hz))
    d = simulate(sc, 1, duration_s=offset_s + seconds + 2)
    t0 = d.start_t + offset_s
    d.imu = [s for s in d.imu if s.t > t0]
    d.gnss = [f for f in d.gnss if f.t > t0]
    return d


def measure(duration_s: float, rate_hz: float, gnss: bool, log: bool = True,
            fifo: int = 0) -> list:
    from surveynav.protocols.ch10_1553 import load_ins_map
    from surveynav.service.feeder import LiveFeeder, bench_config, initial_section
    from surveynav.sim.standin_serial import PtyStandin

    align_s = 5.0
    drive = _drive(rate_hz, 180.0 - align_s - 2.0, duration_s + align_s + 4)
    mmap = str(ROOT / "drivers" / "ins-1553.toml")
    with tempfile.TemporaryDirectory() as tmp:
        config, udp, endpoint, link = bench_config(
            tmp, rate_hz=rate_hz, gnss=gnss, align_s=align_s, message_map=mmap, log=log,
            initial="" if gnss else initial_section(drive))
        pty = PtyStandin((), link=link).start() if gnss else None
        run_s = duration_s + align_s + 4
        prefix = ["chrt", "--fifo", str(fifo)] if fifo else []
        proc = subprocess.Popen([*prefix, sys.executable, "-m", "surveynav.cli", "run", "--config", config,
                                 "--duration", str(run_s + 2), "--log-level", "WARNING"])
        sent: dict[float, int] = {}
        sent_wall: dict[float, int] = {}
        # The subscriber runs in its own process, so that neither it nor the feeder's thread
        # competes with the other for a GIL; CLOCK_MONOTONIC is the same for every process.
        received = Path(tmp) / "received.txt"
        rx = subprocess.Popen([sys.executable, "-c", _RECEIVER, endpoint, str(received)])
        time.sleep(3.0)  # the daemon binds its sockets, the subscriber joins
        feeder = LiveFeeder(drive, load_ins_map(mmap), ("127.0.0.1", udp), rate_hz=rate_hz,
                            nmea_write=pty.write if pty else None,
                            on_sent=lambda t, ns: _note_sent(sent, sent_wall, t, ns)).start()
        time.sleep(run_s)
        feeder.stop()
        time.sleep(0.5)
        rx.terminate()
        rx.wait(timeout=10)
        got = [(float(a), int(b)) for a, b in
               (line.split() for line in received.read_text().splitlines() if line)]
        proc.wait(timeout=30)
        if pty:
            pty.close()
        internal = _internal(Path(tmp)) if log else []
        published = _published(Path(tmp), sent_wall) if log else []
    pairs = [(t, (ns - sent[round(t, 4)]) / 1e6) for t, ns in got if round(t, 4) in sent]
    return pairs, internal, published, feeder_lateness(sent)


def feeder_lateness(sent: dict[float, int]) -> dict[float, float]:
    """How late the feeder's IMU thread woke for each send, ms, relative to its earliest send:
    the feeder sleeps until each sample's due time (start + sample time), so its send time minus
    the sample time is constant but for the host's delay in waking a sleeping thread. Measured
    during the run, by a thread that the figures do not include (each latency starts at the send),
    it is the host's share that the daemon meets too, each time a datagram wakes it."""
    if not sent:
        return {}
    lag = {t: ns - t * 1e9 for t, ns in sent.items()}
    floor = min(lag.values())
    return {t: (x - floor) / 1e6 for t, x in lag.items()}


def _note_sent(sent: dict, sent_wall: dict, t: float, mono_ns: int) -> None:
    """A sample's send at CLOCK_MONOTONIC ``mono_ns``, also as wall-clock ns: converted with the
    wall-minus-monotonic offset read at this moment, so that a slew of the wall clock over the run
    (NTP) does not enter the figure."""
    key = round(t, 4)
    sent[key] = mono_ns
    sent_wall[key] = mono_ns + min(time.time_ns() - time.monotonic_ns() for _ in range(2))


def _published(folder: Path, sent_wall: dict[float, int]) -> list[tuple[float, float]]:
    """A sample's send (the feeder, as wall-clock ns) to its solution's publication on the ZeroMQ
    socket (the daemon logs the body it published with the wall-clock time of that moment), ms:
    the issue's 'arrival to solution on the socket', plus the ~20 us of the loopback datagram."""
    from surveynav.service.rawlog import read_messages

    (log,) = list(folder.glob("runs/*.mcap"))
    out = []
    for topic, _enc, data, log_time in read_messages(log):
        if topic == "solution":
            t = round(json.loads(data)["t_gps_s"], 4)
            if t in sent_wall:
                out.append((t, (log_time - sent_wall[t]) / 1e6))
    return out


def _internal(folder: Path) -> list[tuple[float, float]]:
    """Inside the daemon, from the log: a datagram's read (monotonic ns) to its solution's
    publication (the log's wall-clock time of the published body), less the smallest such
    difference, which absorbs the constant offset between the two clocks."""
    from surveynav.service.rawlog import decode_raw, read_messages

    (log,) = list(folder.glob("runs/*.mcap"))
    read_ns, pub_ns = {}, {}
    for topic, _enc, data, log_time in read_messages(log):
        if topic == "imu":
            rec = decode_raw(topic, data)
            for t, _flag in rec.stamps:
                if t == t:
                    read_ns[round(t, 4)] = rec.host_ns
        elif topic == "solution":
            pub_ns[round(json.loads(data)["t_gps_s"], 4)] = log_time
    d = [(t, pub_ns[t] - read_ns[t]) for t in pub_ns if t in read_ns]
    base = min(x for _, x in d) if d else 0
    return [(t, (x - base) / 1e6) for t, x in d]


def _steal_ms() -> float | None:
    """CPU time the hypervisor has taken from this (virtual) machine so far, all CPUs, ms: the
    ``steal`` column of /proc/stat's ``cpu`` line (None where there is no such column)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _q(xs: list[float], q: float) -> float:
    return statistics.quantiles(xs, n=1000)[round(q * 1000) - 1] if len(xs) > 10 else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="s of navigation measured")
    ap.add_argument("--rate", type=float, default=200.0, help="IMU rate, Hz")
    ap.add_argument("--no-gnss", action="store_true", help="IMU only")
    ap.add_argument("--no-log", action="store_true", help="daemon without its MCAP log")
    ap.add_argument("--no-baseline", action="store_true", help="skip the host's own figure")
    ap.add_argument("--fifo", type=int, default=0, metavar="PRIO",
                    help="run the daemon under SCHED_FIFO at this priority (1-99; as with the "
                         "unit's CPUSchedulingPolicy=fifo); needs root or CAP_SYS_NICE")
    args = ap.parse_args()
    base = [] if args.no_baseline else host_baseline(args.rate)
    stalls = [] if args.no_baseline else host_stalls()
    steal0, wall0 = _steal_ms(), time.monotonic()
    pairs, internal, published, lateness = measure(args.duration, args.rate, not args.no_gnss,
                                                   not args.no_log, args.fifo)
    steal1, wall1 = _steal_ms(), time.monotonic()
    # With GNSS: samples in the first 0.15 s after a fix epoch may wait for that fix.
    res = {"sent_to_socket": [ms for _, ms in published],
           "socket_between": [ms for t, ms in published if (t % 1.0) >= 0.15 or args.no_gnss],
           "socket_on_time": [ms for t, ms in published if lateness.get(t, 0.0) < 1.0],
           "all": [ms for _, ms in pairs],
           "between_epochs": [ms for t, ms in pairs if (t % 1.0) >= 0.15 or args.no_gnss],
           "in_daemon": [ms for _, ms in internal],
           "in_daemon_between": [ms for t, ms in internal if (t % 1.0) >= 0.15 or args.no_gnss]}
    print(f"host: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} "
          "(other processes inflate these figures)")
    print(f"latency, IMU sample sent -> solution received over ZeroMQ, {args.rate:.0f} Hz IMU, "
          f"{'with' if not args.no_gnss else 'without'} 1 Hz DGPS, {args.duration:.0f} s")
    if base:
        print(f"  {'host baseline':<15} n={len(base):6d}  p50 {_q(base, 0.5):7.3f} ms  p99 "
              f"{_q(base, 0.99):7.3f} ms  max {max(base):7.3f} ms  (UDP echo through a trivial "
              "Python process: the host's own floor)")
    if not args.no_baseline:
        print(f"  {'host stalls':<15} a busy thread lost {sum(stalls) / (10.0 * STALL_PROBE_S):.1f} "
              f"% of {STALL_PROBE_S:.0f} s in "
              f"{len(stalls)} gaps > 1 ms, longest {max(stalls, default=0.0):.1f} ms (an idle bare-metal "
              "host shows few or none)")
    if lateness:
        late = list(lateness.values())
        print(f"  {'feeder wake-up':<15} n={len(late):6d}  p50 {_q(late, 0.5):7.3f} ms  p99 "
              f"{_q(late, 0.99):7.3f} ms  max {max(late):7.3f} ms  (how late the feeder's "
              "thread woke for each send, during the run: the host's own share)")
    if steal0 is not None and steal1 is not None:
        print(f"  hypervisor steal during the run: {steal1 - steal0:.0f} ms of CPU over "
              f"{wall1 - wall0:.0f} s (all CPUs; /proc/stat; 0 on bare metal)")
    for name, xs in res.items():
        if not xs:
            print(f"  {name:<15} no solutions received")
            continue
        print(f"  {name:<15} n={len(xs):6d}  p50 {_q(xs, 0.5):7.3f} ms  p99 {_q(xs, 0.99):7.3f} ms"
              f"  max {max(xs):7.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
