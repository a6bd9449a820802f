"""Serial transport through the pty stand-in; a vanishing device is reopened with backoff."""

from __future__ import annotations

import math
import random
import time

import pytest

from surveynav.errors import DriverError
from surveynav.protocols.nmea import NmeaParser
from surveynav.sim.standin_serial import PtyStandin, file_schedule, nmea_schedule
from surveynav.transports.backoff import Backoff, LinkState, Reopening
from surveynav.transports.base import open_transport
from surveynav.transports.serial import SerialTransport
from surveynav.types import FixQuality, GnssFix

FIXES = [GnssFix(t=1_481_068_815.0 + 0.1 * i, lat=math.radians(35.68), lon=math.radians(139.77),
                 h=76.8, quality=FixQuality.RTK_FIXED, num_sats=20, hdop=0.7, pdop=1.4,
                 alt_msl=40.1) for i in range(10)]


def read_for(transport, seconds: float, parser: NmeaParser | None = None) -> tuple[bytes, list]:
    data, fixes = b"", []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        chunk = transport.read()
        data += chunk
        if parser is not None:
            fixes += [r for _, r in parser.feed(chunk) if isinstance(r, GnssFix)]
        time.sleep(0.005)
    return data, fixes


def test_url_options_are_parsed_and_unknown_ones_refused() -> None:
    t = open_transport("serial:///dev/ttyUSB0?baud=9600&parity=E&stopbits=2")
    assert isinstance(t, SerialTransport) and t.path == "/dev/ttyUSB0"
    assert (t.settings["baudrate"], t.settings["parity"], t.settings["stopbits"]) == (9600, "E", 2)
    with pytest.raises(DriverError, match="baudrate"):
        SerialTransport("serial:///dev/ttyUSB0?baudrate=9600")


def test_opening_a_missing_device_is_a_driver_error() -> None:
    with pytest.raises(DriverError, match="/dev/nonexistent"):
        SerialTransport("serial:///dev/nonexistent-gnss").open()


def test_nmea_from_the_pty_standin_reads_back_as_the_same_fixes() -> None:
    with PtyStandin(nmea_schedule(FIXES), speed=4.0) as pty:
        port = SerialTransport(f"serial://{pty.path}?baud=115200")
        port.open()
        pty.start()  # after open: pyserial flushes the input buffer when it opens a port
        try:
            assert port.fileno() is not None
            port.write(b"\xd3\x00\x00RTCM")  # corrections towards the receiver
            _, fixes = read_for(port, 0.6, NmeaParser(end_sentence="ZDA"))
        finally:
            port.close()
        assert b"\xd3\x00\x00RTCM" in bytes(pty.received)
    assert [f.t for f in fixes] == pytest.approx([f.t for f in FIXES])
    assert fixes[0].quality is FixQuality.RTK_FIXED and fixes[0].num_sats == 20


def test_recorded_capture_replayed_on_a_pty(tmp_path) -> None:
    schedule = file_schedule("tests/data/nmea/mixed_talkers.nmea", bps=200_000)
    with PtyStandin(schedule) as pty:
        port = SerialTransport(f"serial://{pty.path}")
        port.open()
        pty.start()
        parser = NmeaParser()
        read_for(port, 0.3, parser)
        port.close()
    assert parser.epochs == 5 and parser.stats.bad_frames == 3  # the 6th closes on flush


def test_device_vanishing_is_reported_and_reopened(tmp_path, caplog) -> None:
    link = tmp_path / "ttyGNSS"
    backoff = Backoff(initial=0.05, maximum=0.2, rng=random.Random(1))
    with PtyStandin(nmea_schedule(FIXES), speed=2.0, link=link, loop=True) as pty:
        port = Reopening(SerialTransport(f"serial://{link}"), backoff=backoff, name="gnss")
        port.open()
        pty.start()
        first, _ = read_for(port, 0.2)
        pty.vanish()
        read_for(port, 0.2)  # EIO / no data: reported, never raised
        assert port.state is LinkState.WAITING and port.failures == 1
        assert "gnss: device lost" in caplog.text
        pty.reappear()
        after, _ = read_for(port, 0.5)
        port.close()
    assert first and after and port.reopens == 1


def test_backoff_grows_to_its_cap_with_bounded_jitter() -> None:
    b = Backoff(initial=1.0, factor=2.0, maximum=8.0, jitter=0.25, rng=random.Random(3))
    delays = [b.next_delay() for _ in range(6)]
    for delay, base in zip(delays, [1, 2, 4, 8, 8, 8]):
        assert 0.75 * base <= delay <= 1.25 * base
    b.reset()
    assert b.next_delay() <= 1.25


class _Flaky:
    """A transport that opens every time and fails on its first read."""

    def __init__(self) -> None:
        self.opens = 0

    def open(self) -> None:
        self.opens += 1

    def read(self, max_bytes: int = 4096) -> bytes:
        raise OSError(5, "Input/output error")

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        pass

    def fileno(self):
        return None


def test_a_link_that_fails_as_soon_as_it_opens_keeps_backing_off() -> None:
    """Opening does not restart the backoff; only a link that stayed up STABLE_S does."""
    from surveynav.transports.backoff import STABLE_S

    now = [0.0]
    link = Reopening(_Flaky(), backoff=Backoff(initial=1.0, factor=2.0, maximum=64.0, jitter=0.0),
                     clock=lambda: now[0])
    link.open()
    gaps = []
    for _ in range(5):
        assert link.read() == b""  # (re)opens, and the read fails at once
        gaps.append(link._retry_at - now[0])
        now[0] = link._retry_at
    assert link.inner.opens == 5 and link.failures == 5
    assert gaps == [1.0, 2.0, 4.0, 8.0, 16.0]  # before: 1.0 each time, for ever
    # a link that stayed up longer than STABLE_S starts afresh
    link2 = Reopening(_Flaky(), backoff=Backoff(initial=1.0, factor=2.0, jitter=0.0),
                      clock=lambda: now[0])
    link2.open()
    link2.backoff.failures = 4
    now[0] += STABLE_S + 1.0
    link2.read()
    assert link2._retry_at - now[0] == 1.0
