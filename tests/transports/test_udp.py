"""UDP transport and the 1553 bridge stand-in on 127.0.0.1: bridge -> UDP -> Ch10 parser."""

import math
import socket
import time
from pathlib import Path

import pytest

from surveynav.errors import DriverError
from surveynav.protocols import ch10_1553 as c10
from surveynav.sim.standin_bridge import BridgeStandin, bridge_datagrams
from surveynav.transports.backoff import Backoff, LinkState, Reopening
from surveynav.transports.base import open_transport
from surveynav.transports.udp import UdpTransport
from surveynav.types import ImuSample

MAP = c10.load_ins_map(str(Path(__file__).parents[2] / "drivers" / "ins-1553.toml"))
SAMPLES = [ImuSample(100.0 + 0.005 * i, (1e-4, 2e-4 * math.sin(i), -3e-4), (0.05, 0.0, -0.049), i)
           for i in range(200)]  # 200 Hz


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pump(transport, parser, until, timeout=5.0):
    out = []
    deadline = time.monotonic() + timeout
    while not until(out) and time.monotonic() < deadline:
        data = transport.read()
        if data:
            out += [r for _, r in parser.feed(data)]
        else:
            time.sleep(0.001)
    return out


def test_scheme_is_registered():
    assert isinstance(open_transport("udp://127.0.0.1:5555"), UdpTransport)
    with pytest.raises(DriverError):
        UdpTransport("udp://127.0.0.1")


def test_schedule_paces_samples_and_stamps_rtc():
    samples = [ImuSample(99.99 + 0.005 * i, s.dtheta, s.dvel, i) for i, s in enumerate(SAMPLES[:10])]
    sched = bridge_datagrams(samples, MAP, rtc0=1_000, samples_per_packet=2)
    assert [round(t, 6) for t, _ in sched] == [0.005, 0.01, 0.015, 0.025, 0.035, 0.045]
    p = c10.Ch10UdpParser(MAP)
    recs = [r for _, d in sched for _, r in p.feed(d)]
    imu = [r for r in recs if not isinstance(r, c10.Ch10Time)]
    assert [r.counter for r in imu] == list(range(10)) and p.datagrams_lost == 0
    assert imu[3].time_ns == (1_000 + 3 * 50_000) * 100  # 5 ms = 50 000 ticks of 10 MHz
    (pps,) = [r for r in recs if isinstance(r, c10.Ch10Time)]  # GPS second 100 at 0.01 s
    assert pps.time_format == c10.TIME_FORMAT_GPS
    assert pps.gps_ns(leap_seconds=18) == 100 * 10**9
    assert pps.rtc_ns == round((1_000 + 0.01 * 10_000_000) * 100)


def test_bridge_time_packets_map_the_counter_to_gps_time():
    recs = [r for _, d in bridge_datagrams(SAMPLES, MAP, rtc0=123_456)
            for _, r in c10.Ch10UdpParser(MAP).feed(d)]
    times = [r for r in recs if isinstance(r, c10.Ch10Time)]
    imu = [r for r in recs if not isinstance(r, c10.Ch10Time)]
    assert len(times) == 1 and len(imu) == len(SAMPLES)  # 100.0 .. 100.995 s holds one second
    # the counter -> GPS mapping from the time packet gives each sample its own time back
    for r, s in zip(imu, SAMPLES):
        gps_ns = times[0].gps_ns(18) + (r.time_ns - times[0].rtc_ns)
        assert abs(gps_ns - round(s.t * 1e9)) < 1_000


def test_bridge_standin_to_udp_transport_to_parser():
    t = UdpTransport("udp://127.0.0.1:0")
    t.open()
    parser = c10.Ch10UdpParser(MAP)
    with BridgeStandin(SAMPLES, MAP, t.bound_port, speed=4.0):
        recs = pump(t, parser, lambda out: len(out) >= len(SAMPLES) + 1)
    t.close()
    assert sum(isinstance(r, c10.Ch10Time) for r in recs) == 1
    recs = [r for r in recs if not isinstance(r, c10.Ch10Time)]
    assert [r.counter for r in recs] == list(range(len(SAMPLES)))
    assert parser.datagrams_lost == 0 and parser.stats.bad_frames == 0
    for r, s in zip(recs, SAMPLES):
        assert all(abs(a - b) < 1e-9 for a, b in zip(r.dtheta, s.dtheta))


def test_silent_bridge_is_reported_and_reopened_with_backoff():
    port = free_port()
    bridge = BridgeStandin(SAMPLES * 10, MAP, port, speed=1.0)  # encoded before the clock runs
    link = Reopening(UdpTransport(f"udp://127.0.0.1:{port}?silence=0.15"),
                     backoff=Backoff(initial=0.05, maximum=0.1, jitter=0.0))
    link.open()
    parser = c10.Ch10UdpParser(MAP)
    with bridge:
        first = pump(link, parser, lambda out: len(out) >= 20)
        bridge.pause()
        deadline = time.monotonic() + 3.0
        while link.state is LinkState.OPEN and time.monotonic() < deadline:
            link.read()
            time.sleep(0.005)
        assert link.state is LinkState.WAITING and link.failures == 1
        assert "no datagram" in (link.last_error or "")
        bridge.resume()
        again = pump(link, parser, lambda out: len(out) >= 20)
    link.close()
    assert len(first) >= 20 and len(again) >= 20
    assert link.reopens >= 1 and link.state is LinkState.CLOSED


def test_a_bridge_not_started_yet_is_not_an_outage():
    """Silence counts only once the socket has had a datagram: before the bridge starts (or
    after a rebind, until it speaks again) reads are empty, with no error and no rebind."""
    now = [0.0]
    t = UdpTransport("udp://127.0.0.1:0?silence=0.5", clock=lambda: now[0])
    t.open()
    try:
        now[0] = 10.0
        assert t.read() == b""  # 10 s of nothing, never heard: no DriverError
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            tx.sendto(b"x", ("127.0.0.1", t.bound_port))
            for _ in range(100):
                if t.read():
                    break
                time.sleep(0.01)
        now[0] = 11.0
        with pytest.raises(DriverError, match="no datagram"):
            t.read()
    finally:
        t.close()
