"""A gpsd-compatible server for the fused solution (gpsd client protocol: JSON lines over TCP).

Existing gpsd clients (``gpspipe -w``, ``cgps``, libgps programs, the PyPI ``gpsdclient``) connect
to it unchanged. Default port 2948 so that a real gpsd on 2947 can run beside it; loopback only
unless configured otherwise.

Interface for the daemon (asyncio)::

    server = GpsdServer(GpsdConfig(enabled=True))
    await server.start()
    server.publish(solution, fix)      # every IMU epoch; never blocks, rate-limited inside
    await server.close()

``publish`` writes to each watching client's transport buffer without awaiting; a client whose
buffer exceeds :data:`MAX_CLIENT_BUFFER` loses messages (counted in ``stats.dropped``), so a slow
client never slows the loop.
"""

from __future__ import annotations

import asyncio
import json
import logging
from dataclasses import dataclass, field

from ..config import TomlSection
from ..types import GnssFix, NavMode, Solution
from . import gpsd_json
from .gpstime import LEAP_SECONDS, iso_utc
from .live_common import GeoidSeparation, RateGate, is_finite
from .reference_point import at_point, lever_arm_from_toml

log = logging.getLogger(__name__)

# About a second of output at 20 Hz with NMEA echo; more than that means the client is not reading.
MAX_CLIENT_BUFFER = 64 * 1024
# gpsd refuses requests longer than this; so do we (a client sending garbage is disconnected).
MAX_REQUEST = 4096


@dataclass(frozen=True, slots=True)
class GpsdConfig:
    """``[outputs.gpsd]`` of the daemon configuration."""

    enabled: bool = False
    bind: str = "127.0.0.1"  # listen address; anything but loopback is an explicit choice
    port: int = 2948  # TCP; 2948 leaves gpsd's own 2947 free
    rate_hz: float = 5.0  # TPV/ATT messages per second, 1-20
    device: str = "surveynav"  # the ``device`` (path) clients see
    # m, used for altMSL until the receiver reports its own; None: unknown (no altMSL sent)
    geoid_separation_m: float | None = None
    gps_week: int = 0  # GPS week for data stamped in seconds of the week (replays)
    # m, body frame (x fwd, y right, z down), IMU -> the point this output reports
    # (reference_point.py); zero: the IMU
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # s, GPS - UTC for the times clients see; not a key of [outputs.gpsd]: the daemon sets it
    # from [gnss] leap_seconds, so that input and output agree on UTC
    leap_seconds: int = LEAP_SECONDS

    @classmethod
    def from_toml(cls, section: TomlSection) -> "GpsdConfig":
        """Read and validate ``[outputs.gpsd]``; unknown keys are a ConfigError."""
        cfg = cls(
            enabled=section.bool("enabled", False),
            bind=section.str("bind", "127.0.0.1"),
            port=section.int("port", 2948, min=0, max=65535),
            rate_hz=section.float("rate_hz", 5.0, min=1.0, max=20.0),
            device=section.str("device", "surveynav"),
            geoid_separation_m=section.float("geoid_separation_m", None, min=-200.0, max=200.0),
            gps_week=section.int("gps_week", 0, min=0),
            lever_arm_m=lever_arm_from_toml(section),
        )
        section.finish()
        return cfg


@dataclass(slots=True)
class ServerStats:
    clients: int = 0
    connections: int = 0
    sent: int = 0
    dropped: int = 0
    bad_requests: int = 0


@dataclass(slots=True, eq=False)  # identity hash: clients live in a set
class _Client:
    writer: asyncio.StreamWriter
    watch: bool = False
    json: bool = False
    nmea: bool = False
    chosen: bool = False  # a ?WATCH has named json or nmea on this connection

    def send(self, obj: dict | bytes, stats: ServerStats) -> None:
        """A JSON object as one line, or bytes (a line from :func:`json_line`, or an NMEA
        sentence, CR LF included) as they are."""
        if self.writer.is_closing():
            return
        if self.writer.transport.get_write_buffer_size() > MAX_CLIENT_BUFFER:
            stats.dropped += 1
            return
        self.writer.write(obj if isinstance(obj, bytes) else json_line(obj))
        stats.sent += 1


def json_line(obj: dict) -> bytes:
    """One gpsd JSON line: compact, ASCII, CR LF terminated."""
    return json.dumps(obj, separators=(",", ":")).encode("ascii") + b"\r\n"


@dataclass(slots=True)
class _Latest:
    tpv: dict | None = None
    att: dict | None = None
    sky: dict | None = None
    gst: dict | None = None
    fix_t: float | None = None
    nmea: list[bytes] = field(default_factory=list)


class GpsdServer:
    """asyncio TCP server speaking gpsd's client protocol; see the module docstring."""

    def __init__(self, config: GpsdConfig, nmea_sentences=None, nmea_no_fix=None) -> None:
        """``nmea_sentences(solution, fix) -> list[bytes]`` (e.g. ``NmeaOutput.sentences``), if
        given, answers ``?WATCH={"nmea":true}`` (``gpspipe -r``) with the fused solution as NMEA;
        ``nmea_no_fix(t) -> list[bytes]`` (``NmeaOutput.no_fix_sentences``) the same without one."""
        self._nmea_no_fix = nmea_no_fix
        self.config = config
        self.stats = ServerStats()
        self._gate = RateGate(config.rate_hz)
        self._geoid = GeoidSeparation(config.geoid_separation_m)
        self._nmea_sentences = nmea_sentences
        self._clients: set[_Client] = set()
        self._server: asyncio.AbstractServer | None = None
        self._latest = _Latest()
        self._activated: str | None = None

    @property
    def port(self) -> int:
        """The bound TCP port (useful with ``port = 0`` in tests)."""
        assert self._server is not None, "start() first"
        return self._server.sockets[0].getsockname()[1]

    async def start(self) -> None:
        self._server = await asyncio.start_server(
            self._serve, self.config.bind, self.config.port, reuse_address=True)
        log.info("gpsd-compatible server on %s:%d", self.config.bind, self.port)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for client in list(self._clients):
            client.writer.close()
        if self._server is not None:
            await self._server.wait_closed()
            self._server = None

    # -- publishing -------------------------------------------------------------------------
    def publish(self, solution: Solution, fix: GnssFix | None = None) -> None:
        """Offer one solution (and the receiver's latest fix); sends at ``rate_hz``. Never blocks."""
        if not self._gate.admit(solution.t):
            return
        if not is_finite(solution):
            self.stats.dropped += 1
            return
        cfg = self.config
        solution = at_point(solution, cfg.lever_arm_m)
        sep = self._geoid.update(fix)
        latest = self._latest
        when = {"week": cfg.gps_week, "leap_seconds": cfg.leap_seconds}
        latest.tpv = gpsd_json.tpv(solution, fix, device=cfg.device, geoid_sep_m=sep, **when)
        aligning = solution.mode is NavMode.ALIGNING
        latest.att = None if aligning else gpsd_json.att(solution, device=cfg.device, **when)
        latest.gst = None if aligning else gpsd_json.gst(solution, device=cfg.device, **when)
        new_fix = fix is not None and fix.t != latest.fix_t
        if new_fix:
            latest.sky = gpsd_json.sky(fix, device=cfg.device, **when)
            latest.fix_t = fix.t
        if self._activated is None:
            self._activated = iso_utc(solution.t, **when)
        if self._nmea_sentences is not None and any(c.watch and c.nmea for c in self._clients):
            latest.nmea = list(self._nmea_sentences(solution, fix))
        # Encoded once for every watcher: with many clients, encoding per client was most of
        # the loop's time in a status burst.
        lines: list[bytes] | None = None
        for client in list(self._clients):
            if not client.watch:
                continue
            if client.json:
                if lines is None:
                    lines = [json_line(m) for m in (latest.tpv, latest.att, latest.gst,
                                                    latest.sky if new_fix else None)
                             if m is not None]
                for line in lines:
                    client.send(line, self.stats)
            if client.nmea:
                for sentence in latest.nmea:
                    client.send(sentence, self.stats)

    def publish_no_fix(self, t: float | None) -> None:
        """No solution to give (aligning, or none for a while): ``TPV`` mode 1 to watching JSON
        clients, the no-fix NMEA to NMEA ones, as gpsd does for a receiver without a fix, so that
        a client can tell "no fix yet" from a broken link. ``t``: GPS s now, None if unknown.
        The daemon calls it at its status rate (1 Hz by default), not through ``rate_hz``."""
        cfg = self.config
        when = {"week": cfg.gps_week, "leap_seconds": cfg.leap_seconds}
        latest = self._latest
        latest.tpv = gpsd_json.no_fix_tpv(t, device=cfg.device, **when)
        latest.att = latest.gst = None
        nmea = (list(self._nmea_no_fix(t)) if self._nmea_no_fix is not None
                and any(c.watch and c.nmea for c in self._clients) else [])
        latest.nmea = nmea
        tpv = json_line(latest.tpv)
        for client in list(self._clients):
            if not client.watch:
                continue
            if client.json:
                client.send(tpv, self.stats)
            if client.nmea:
                for sentence in nmea:
                    client.send(sentence, self.stats)

    # -- one client ---------------------------------------------------------------------------
    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        client = _Client(writer)
        self._clients.add(client)
        self.stats.clients = len(self._clients)
        self.stats.connections += 1
        client.send(gpsd_json.version(), self.stats)
        try:
            while not reader.at_eof():
                line = await reader.readline()
                if not line:
                    break
                if len(line) > MAX_REQUEST:
                    self.stats.bad_requests += 1
                    break
                for request in split_requests(line.decode("ascii", "replace")):
                    self._answer(client, request)
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        except ValueError:  # a line beyond the stream's limit (64 KiB) without a newline
            self.stats.bad_requests += 1
        finally:
            self._clients.discard(client)
            self.stats.clients = len(self._clients)
            writer.close()

    def _answer(self, client: _Client, request: str) -> None:
        name, _, arg = request.partition("=")
        name = name.upper()
        if name == "?WATCH":
            if arg and not self._apply_watch(client, arg):
                client.send(gpsd_json.error(f"Invalid WATCH: {arg}"), self.stats)
                return
            client.send(self._devices(), self.stats)
            client.send(gpsd_json.watch(client.watch, client.json, client.nmea), self.stats)
        elif name == "?POLL":
            client.send(self._poll(), self.stats)
        elif name == "?VERSION":
            client.send(gpsd_json.version(), self.stats)
        elif name == "?DEVICES":
            client.send(self._devices(), self.stats)
        elif name == "?DEVICE":
            client.send(self._devices()["devices"][0], self.stats)
        else:
            self.stats.bad_requests += 1
            client.send(gpsd_json.error(f"Unrecognized request '{name.lstrip('?')}'"), self.stats)

    def _apply_watch(self, client: _Client, arg: str) -> bool:
        try:
            params = json.loads(arg)
        except json.JSONDecodeError:
            self.stats.bad_requests += 1
            return False
        if not isinstance(params, dict):
            return False
        client.watch = bool(params.get("enable", True))
        # As gpsd ("nodefault"): json and nmea keep their earlier values unless named, so a
        # second ?WATCH={"nmea":true} adds NMEA to JSON. A connection that has never named
        # either gets JSON from a bare enable (what libgps asks for anyway).
        if "json" in params:
            client.json = bool(params["json"])
        if "nmea" in params:
            client.nmea = bool(params["nmea"])
        if "json" in params or "nmea" in params:
            client.chosen = True
        elif client.watch and not client.chosen:
            client.json = True
        return True

    def _devices(self) -> dict:
        return gpsd_json.devices(self.config.device, self._activated)

    def _poll(self) -> dict:
        latest = self._latest
        time = latest.tpv.get("time") if latest.tpv else None  # none yet: no GPS time known
        msg: dict = {"class": "POLL", "active": 1 if latest.tpv else 0,
                     "tpv": [latest.tpv] if latest.tpv else [],
                     "gst": [latest.gst] if latest.gst else [],
                     "sky": [latest.sky] if latest.sky else []}
        if time is not None:
            msg["time"] = time
        return msg


def split_requests(text: str) -> list[str]:
    """Split a client line into requests (``?NAME[=JSON]``, ``;`` or end of line terminated)."""
    out = []
    for part in text.replace("\r", "").replace("\n", ";").split(";"):
        part = part.strip()
        if part.startswith("?"):
            out.append(part)
    return out
