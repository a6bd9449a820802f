"""NMEA 0183 out of the fused solution, over a TCP server and/or a serial port.

Sentences (GGA, RMC, VTG, GST, HDT, ZDA) are formatted by :mod:`surveynav.protocols.nmea_build`
with 7 decimals of a minute (0.2 mm). While the filter dead-reckons (INS/VMS, free inertial)
GGA carries quality 6 and RMC/VTG the mode indicator ``E``, which gpsd and mapping software read
as "estimated"; otherwise GGA carries the receiver's own quality (2 for DGPS).

Interface for the daemon (asyncio)::

    out = NmeaOutput(NmeaConfig(enabled=True, port=10110, serial_device="/dev/ttyUSB1"))
    await out.start()
    out.publish(solution, fix)     # every IMU epoch; rate-limited inside, never blocks
    await out.close()

Writes never wait: a TCP client or serial port that cannot take a whole epoch's sentences loses
them (``stats.dropped``); a serial port never gets a cut sentence (the rest of one a short write
cut is written first the next time).
"""

from __future__ import annotations

import asyncio
import bisect
import logging
import math
import os
import time
from dataclasses import dataclass

from ..config import TomlSection
from ..protocols import nmea_build as nb
from ..transports.backoff import Backoff
from ..types import FixQuality, GnssFix, NavMode, Solution
from .gpstime import LEAP_SECONDS, gps_to_utc
from .live_common import GeoidSeparation, RateGate, is_dead_reckoning, is_finite, track_deg
from .reference_point import at_point, lever_arm_from_toml

log = logging.getLogger(__name__)

SENTENCES = ("GGA", "RMC", "VTG", "GST", "HDT", "ZDA")
# About a second of sentences at 20 Hz; beyond that the client is not reading.
MAX_CLIENT_BUFFER = 32 * 1024


@dataclass(frozen=True, slots=True)
class NmeaConfig:
    """``[outputs.nmea]`` of the daemon configuration."""

    enabled: bool = False
    rate_hz: float = 10.0  # epochs per second, 1-20 (mind the baud rate: ~450 bytes per epoch)
    bind: str = "127.0.0.1"  # TCP listen address
    port: int | None = 10110  # TCP port (10110: the registered NMEA-0183 port); None: no TCP
    serial_device: str | None = None  # e.g. /dev/ttyUSB1 or any pyserial URL; None: no serial
    baud: int = 115200  # serial bit rate, bit/s
    talker: str = "GN"  # talker ID of every sentence
    sentences: tuple[str, ...] = SENTENCES  # which sentences, in this order, each epoch
    # m, GGA field 11 until the receiver reports its own; None: unknown (see solution_sentences)
    geoid_separation_m: float | None = None
    gps_week: int = 0  # GPS week for data stamped in seconds of the week (replays)
    # m, body frame (x fwd, y right, z down), IMU -> the point this output reports
    # (reference_point.py); zero: the IMU
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # s, GPS - UTC of the sentences' times; not a key of [outputs.nmea]: the daemon sets it
    # from [gnss] leap_seconds, so that input and output agree on UTC
    leap_seconds: int = LEAP_SECONDS

    @classmethod
    def from_toml(cls, section: TomlSection) -> "NmeaConfig":
        """Read and validate ``[outputs.nmea]``; unknown keys are a ConfigError."""
        sentences = tuple(str(s).upper() for s in section.list("sentences", list(SENTENCES)))
        for name in sentences:
            if name not in SENTENCES:
                raise section.error("sentences", name, f"must be among {', '.join(SENTENCES)}")
        tcp = section.bool("tcp", True)  # false: serial only
        port = section.int("port", 10110, min=0, max=65535)
        cfg = cls(
            enabled=section.bool("enabled", False),
            rate_hz=section.float("rate_hz", 10.0, min=1.0, max=20.0),
            bind=section.str("bind", "127.0.0.1"),
            port=port if tcp else None,
            serial_device=section.str("serial_device", None),
            baud=section.int("baud", 115200, min=1200),
            talker=section.str("talker", "GN", choices=("GP", "GN", "GL", "GA", "II", "IN")),
            sentences=sentences,
            geoid_separation_m=section.float("geoid_separation_m", None, min=-200.0, max=200.0),
            gps_week=section.int("gps_week", 0, min=0),
            lever_arm_m=lever_arm_from_toml(section),
        )
        if cfg.enabled and cfg.serial_device is not None:
            import serial  # pyserial's own check of a URL (socket://, rfc2217://...), no open

            try:
                serial.serial_for_url(cfg.serial_device, do_not_open=True)
            except ValueError as exc:
                raise section.error("serial_device", cfg.serial_device, str(exc)) from None
        section.finish()
        return cfg


def solution_sentences(sol: Solution, fix: GnssFix | None, *, talker: str = "GN",
                       geoid_sep_m: float | None = None, sentences=SENTENCES, week: int = 0,
                       leap_seconds: int | None = LEAP_SECONDS) -> list[bytes]:
    """The NMEA sentences of one fused solution (none while aligning); ``leap_seconds`` None:
    the value in force at the solution's date (post-processing).

    GGA's HDOP, satellites, age and station are the receiver's (``fix``, its latest epoch); its
    altitude is ``h - geoid_sep_m`` with ``geoid_sep_m`` in field 11. With the separation unknown
    (None) GGA carries the ellipsoidal height and a separation of 0.000: gpsd reads an *empty*
    field 11 as "use my own geoid model" and would add that model's separation (tens of metres)
    to what it takes as MSL, putting its altHAE off by as much; 0.000 keeps gpsd's altHAE equal
    to our ``h`` (tests/outputs/test_nmea_out.py runs gpsd on it). docs/outputs.md says so.
    """
    if sol.mode is NavMode.ALIGNING:
        return []
    if geoid_sep_m is None:
        geoid_sep_m = 0.0  # the documented choice above: altitude = h, separation 0.000
    utc = gps_to_utc(sol.t, week=week, leap_seconds=leap_seconds)
    lat, lon = math.degrees(sol.lat), math.degrees(sol.lon)
    speed = math.hypot(sol.vel_ned[0], sol.vel_ned[1])
    course = track_deg(sol)
    quality = _quality(sol, fix)
    mode = "E" if quality is FixQuality.DEAD_RECKONING else _MODE.get(quality, "A")
    sn, se, sd = sol.sigma_pos_ned
    build = {
        "GGA": lambda: nb.build_gga(
            utc, lat, lon, sol.h - geoid_sep_m, geoid_sep=geoid_sep_m, quality=quality,
            num_sats=(fix.num_sats or 0) if fix else 0, hdop=fix.hdop if fix else None,
            age=fix.correction_age if fix and not is_dead_reckoning(sol) else None,
            station=fix.station_id if fix and not is_dead_reckoning(sol) else None,
            talker=talker),
        "RMC": lambda: nb.build_rmc(utc, lat, lon, speed=speed, course_deg=course, mode=mode,
                                    talker=talker),
        "VTG": lambda: nb.build_vtg(speed, course, mode=mode, talker=talker),
        "GST": lambda: nb.build_gst(utc, sn, se, sd, rms=math.sqrt(sn**2 + se**2 + sd**2),
                                    talker=talker),
        "HDT": lambda: nb.build_hdt(math.degrees(sol.heading), talker=talker),
        "ZDA": lambda: nb.build_zda(utc, talker=talker),
    }
    return [build[name]() for name in sentences]


def write_nmea_file(path, solutions, fixes=(), *, week: int = 0, talker: str = "GN",
                    sentences=SENTENCES) -> int:
    """Solutions as an NMEA 0183 log (``export --format nmea``: what photo geotaggers and
    trajectory viewers take), one epoch of ``sentences`` per solution, CR LF, UTC from the leap
    seconds in force at each date. ``fixes``: the receiver's, time-ordered; the latest at or
    before a solution (within 2 s) gives GGA's quality, satellites, HDOP, correction age and the
    geoid separation, as live; without one GGA says quality 1 while aided. Returns the epochs
    written."""
    fixes = list(fixes)
    times = [f.t for f in fixes]
    geoid = GeoidSeparation(None)
    count = 0
    with open(path, "wb") as fh:
        for sol in solutions:
            i = bisect.bisect_right(times, sol.t + 1e-6) - 1
            fix = fixes[i] if i >= 0 and sol.t - fixes[i].t <= 2.0 else None
            lines = solution_sentences(sol, fix, talker=talker, geoid_sep_m=geoid.update(fix),
                                       sentences=sentences, week=week, leap_seconds=None)
            if lines:
                fh.write(b"".join(lines))
                count += 1
    return count


_MODE = {FixQuality.GPS: "A", FixQuality.DGPS: "D", FixQuality.PPS: "P",
         FixQuality.RTK_FIXED: "R", FixQuality.RTK_FLOAT: "F"}


def _quality(sol: Solution, fix: GnssFix | None) -> FixQuality:
    """GGA quality of the fused solution: 6 while dead reckoning, else the receiver's."""
    if is_dead_reckoning(sol):
        return FixQuality.DEAD_RECKONING
    if fix is None or fix.quality in (FixQuality.INVALID, FixQuality.DEAD_RECKONING):
        return FixQuality.GPS
    return fix.quality


class FdSink:
    """Writes to a non-blocking file descriptor (a pty master in tests, a FIFO...)."""

    def __init__(self, fd: int) -> None:
        os.set_blocking(fd, False)
        self.fd = fd

    def write(self, data: bytes) -> int:
        try:
            return os.write(self.fd, data)
        except BlockingIOError:
            return 0

    def close(self) -> None:
        """The fd belongs to the caller; nothing to release."""


class SerialSink:
    """A serial port (pyserial, any URL it accepts) written without blocking, reopened with
    backoff: a port that is not there at start-up, or an adapter pulled out while running, costs
    the epochs written meanwhile (``stats.dropped``), never the daemon or its navigation."""

    RETRY_MIN_S = 0.5  # s, first reopen attempt after a failure
    RETRY_MAX_S = 10.0  # s, backoff ceiling

    def __init__(self, device: str, baud: int, clock=time.monotonic) -> None:
        self.device, self.baud = device, baud
        self._clock = clock
        self._port = None
        self._retry_at = 0.0
        # the drivers' own delay sequence; no jitter, a single port has no herd to spread
        self._backoff = Backoff(initial=self.RETRY_MIN_S, maximum=self.RETRY_MAX_S, jitter=0.0)
        self.error: str | None = None  # the last failure, while the port is not open
        self.opened = 0  # times the port was opened: a rest of a sentence is not for a new one
        self._open()

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def _open(self) -> None:
        import serial  # pyserial; imported here so TCP-only use does not need a port

        try:
            self._port = serial.serial_for_url(self.device, baudrate=self.baud, timeout=0,
                                               write_timeout=0)
        except (OSError, ValueError, serial.SerialException) as exc:
            self._failed(exc)
            return
        self.opened += 1
        if self.error is not None:
            log.info("NMEA serial output %s: open again", self.device)
        self.error = None
        self._backoff.reset()

    def _failed(self, exc: Exception) -> None:
        message = str(exc)
        if message != self.error:  # once per cause, not on every retry
            log.warning("NMEA serial output %s: %s; retrying with backoff (up to %g s)",
                        self.device, message, self.RETRY_MAX_S)
        self.error = message
        if self._port is not None:
            try:
                self._port.close()
            except (OSError, ValueError):
                pass
        self._port = None
        self._retry_at = self._clock() + self._backoff.next_delay()

    def ensure_open(self) -> None:
        """Open the port again if it is closed and its retry is due. The writer calls it before
        an epoch, not :meth:`write` itself: a rest of a sentence cut on the old port must be
        dropped before anything goes to the new one (``opened`` tells)."""
        if self._port is None and self._clock() >= self._retry_at:
            self._open()

    def write(self, data: bytes) -> int:
        # write_timeout=0 makes pyserial write what the driver takes and return that count.
        import serial

        if self._port is None:
            return 0
        try:
            return self._port.write(data) or 0
        except (OSError, serial.SerialException) as exc:
            # A vanished adapter must not stop navigation: the epoch is counted as dropped.
            self._failed(exc)
            return 0

    def close(self) -> None:
        if self._port is not None:
            self._port.close()
            self._port = None


@dataclass(slots=True)
class NmeaStats:
    epochs: int = 0
    bytes_sent: int = 0
    dropped: int = 0  # epochs (or parts of them) a client or the serial port could not take
    clients: int = 0


class NmeaOutput:
    """Sends the fused solution as NMEA to TCP clients and/or serial sinks; see the module doc."""

    def __init__(self, config: NmeaConfig, sinks=()) -> None:
        """``sinks``: extra objects with ``write(bytes) -> int`` and ``close()`` (e.g. FdSink)."""
        self.config = config
        self.stats = NmeaStats()
        self._gate = RateGate(config.rate_hz)
        self._geoid = GeoidSeparation(config.geoid_separation_m)
        self._sinks = list(sinks)
        self._tails: dict[int, bytes] = {}  # sink index -> rest of a sentence a short write cut
        self._opened: dict[int, int | None] = {}  # sink index -> its ``opened`` at that cut
        self._writers: set[asyncio.StreamWriter] = set()
        self._server: asyncio.AbstractServer | None = None

    @property
    def port(self) -> int | None:
        """The bound TCP port (useful with ``port = 0`` in tests), None without TCP."""
        if self._server is None:
            return None
        return self._server.sockets[0].getsockname()[1]

    async def start(self) -> None:
        cfg = self.config
        if cfg.serial_device is not None:
            self._sinks.append(SerialSink(cfg.serial_device, cfg.baud))
        if cfg.port is not None:
            self._server = await asyncio.start_server(self._serve, cfg.bind, cfg.port,
                                                      reuse_address=True)
            log.info("NMEA out on tcp %s:%d", cfg.bind, self.port)

    async def close(self) -> None:
        for sink in self._sinks:
            sink.close()
        self._sinks.clear()
        for writer in list(self._writers):
            writer.close()
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
            self._server = None

    def sentences(self, solution: Solution, fix: GnssFix | None) -> list[bytes]:
        """This output's sentences for one solution as given (no rate limit, no lever arm: the
        caller moves it; also feeds gpsd's nmea watch, with the gpsd output's point)."""
        cfg = self.config
        return solution_sentences(solution, fix, talker=cfg.talker,
                                  geoid_sep_m=self._geoid.update(fix),
                                  sentences=cfg.sentences, week=cfg.gps_week,
                                  leap_seconds=cfg.leap_seconds)

    def no_fix_sentences(self, t: float | None) -> list[bytes]:
        """GGA quality 0 and RMC status V (those of them configured) for "no solution": the
        filter aligning or nothing from it for a while. ``t``: GPS s now, None if unknown."""
        cfg = self.config
        utc = None if t is None else gps_to_utc(t, week=cfg.gps_week, leap_seconds=cfg.leap_seconds)
        gga, rmc = nb.build_no_fix(utc, talker=cfg.talker)
        return [x for name, x in (("GGA", gga), ("RMC", rmc)) if name in cfg.sentences]

    def publish_no_fix(self, t: float | None) -> None:
        """Send :meth:`no_fix_sentences` to every sink and client (the daemon, at its status
        rate)."""
        data = b"".join(self.no_fix_sentences(t))
        if data:
            self._send(data)

    def publish(self, solution: Solution, fix: GnssFix | None = None) -> None:
        """Offer one solution and the receiver's latest fix; sends at ``rate_hz``. Never blocks."""
        if not self._gate.admit(solution.t):
            return
        if not is_finite(solution):
            self.stats.dropped += 1
            return
        data = b"".join(self.sentences(at_point(solution, self.config.lever_arm_m), fix))
        if not data:
            return
        self.stats.epochs += 1
        self._send(data)

    def _send(self, data: bytes) -> None:
        for i, sink in enumerate(self._sinks):
            self._write_sink(i, sink, data)
        for writer in list(self._writers):
            if writer.is_closing():
                continue
            if writer.transport.get_write_buffer_size() > MAX_CLIENT_BUFFER:
                self.stats.dropped += 1
                continue
            writer.write(data)
            self.stats.bytes_sent += len(data)

    def _write_sink(self, i: int, sink, data: bytes) -> None:
        """Write one epoch to a sink that may take only part of it (a serial port at its baud
        rate) without ever cutting a sentence: the rest of a sentence cut by a short write is
        kept and written first next time; the whole sentences after it are dropped (stale by
        then), and so is a new epoch while such a rest is still waiting (``stats.dropped``)."""
        ensure_open = getattr(sink, "ensure_open", None)  # a SerialSink: reopen, if due, first
        if ensure_open is not None:
            ensure_open()
        tail = self._tails.get(i, b"")
        opened = getattr(sink, "opened", None)  # a reopened port: the rest is not its sentence
        if opened is not None and self._opened.get(i, opened) != opened:
            tail = b""
        self._opened[i] = opened
        if tail:
            written = sink.write(tail)
            self.stats.bytes_sent += written
            tail = tail[written:]
            self._tails[i] = tail
            if tail:
                self.stats.dropped += 1
                return
        written = sink.write(data)
        self.stats.bytes_sent += written
        if written < len(data):
            rest = data[written:]
            cut = written > 0 and data[written - 1] != 0x0A  # stopped inside a sentence
            self._tails[i] = rest[:rest.find(b"\n") + 1] if cut else b""
            self.stats.dropped += 1

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writers.add(writer)
        self.stats.clients = len(self._writers)
        try:
            # Clients only listen; read (and discard) so that their disconnect is noticed.
            while await reader.read(1024):
                pass
        except ConnectionError:
            pass
        finally:
            self._writers.discard(writer)
            self.stats.clients = len(self._writers)
            writer.close()
