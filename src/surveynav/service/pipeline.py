"""The data path of the daemon, without I/O: bytes -> records -> GPS stamps -> merge -> engine.

:class:`Pipeline` is driven by the daemon's callbacks (and directly by tests and benchmarks):
``on_bytes(sensor, raw, host_ns)`` for every read, ``on_idle(sensor)`` when a line goes quiet,
``on_pps(edge)`` for every PPS edge. Each sample goes to the engine as soon as it is parsed and
stamped (:class:`~surveynav.livefeed.LiveFeed`: no waiting; a measurement older than the engine's
time rewinds it, so the engine's state is that of the time-ordered feed). It logs each
read with the stamps of the records parsed from it (see :mod:`.rawlog`) before anything else, so
that the log is complete even when the engine rejects a sample. Nothing here raises on bad
input: bad frames are counted by the parsers, late and duplicate samples by the merge.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Callable

from ..livefeed import Kind as FeedKind
from ..livefeed import LiveFeed
from ..types import GnssFix, NavMode, OdometerSpeed, PpsEdge, Solution
from .health import LatencyWindow, SensorHealth
from .merge import ArrivalCheck, Outcome
from .rawlog import ChunkFlag, RawFlag, RawLog
from .recipe import FEED_CHECKPOINT_S
from .sensors import Channel, Kind, Sample, Stamping
from .timing import TimeKeeper

log = logging.getLogger(__name__)

_FLAG = {Outcome.ACCEPTED: RawFlag.NONE, Outcome.LATE: RawFlag.LATE,
         Outcome.DUPLICATE: RawFlag.DUPLICATE}


class Pipeline:
    """Parse, stamp, merge and feed the engine.

    Parameters
    ----------
    channels : sensor name -> its :class:`~.sensors.Channel`.
    stampings : sensor name -> its live :class:`~.sensors.Stamping`.
    timekeeper : the host clock (fed from GNSS fixes and PPS edges).
    engine : a :class:`surveynav.nav.engine.Engine` (or anything with its methods).
    window_s : the reordering window, s of GPS time: a measurement up to this much older than
        the newest IMU sample is still merged in time order (by a rewind), an older one is late.
    on_solution : called with every Solution the engine returns.
    rawlog : where reads, PPS edges and clock updates are logged (None: not logged).
    initial : ``(lat, lon, h, vel_ned, roll, pitch, heading)`` to start from instead of aligning.
    """

    def __init__(self, channels: dict[str, Channel], stampings: dict[str, Stamping],
                 timekeeper: TimeKeeper, engine, window_s: float,
                 on_solution: Callable[[Solution], None], rawlog: RawLog | None = None,
                 initial: tuple | None = None, nominal_hz: dict[str, float] | None = None) -> None:
        self.channels = channels
        self.stampings = stampings
        self.timekeeper = timekeeper
        self.engine = engine
        self.on_solution = on_solution
        self.rawlog = rawlog
        self.initial = initial
        rates = nominal_hz or {}
        self.merge = ArrivalCheck(primary=next(n for n, c in channels.items() if c.kind is Kind.IMU))
        self.feed = LiveFeed(engine, window_s, FEED_CHECKPOINT_S)
        self.health = {n: SensorHealth(n, rates.get(n, 0.0)) for n in channels}
        self.latency = LatencyWindow()  # read -> solution published, per IMU sample
        self.last_fix: GnssFix | None = None
        self.last_solution_ns: int | None = None  # host monotonic ns of the newest solution
        self.last_solution: Solution | None = None
        self.fed = 0
        self.engine_errors = 0
        self.init_t: float | None = None
        self.ever_synced = False

    # -- input -------------------------------------------------------------------------------
    def on_bytes(self, name: str, raw: bytes, host_ns: int) -> None:
        """One read of sensor ``name`` at host monotonic ``host_ns``."""
        channel = self.channels[name]
        try:
            records = channel.parse(raw)
        except Exception:  # a parser bug must not take the loop down; the bytes are still logged
            log.exception("%s: parser failed", name)
            records = []
        self._accept(name, channel, records, raw, host_ns, ChunkFlag.NONE)

    def on_idle(self, name: str, host_ns: int) -> None:
        """Sensor ``name`` has been quiet: close what its parser holds (an NMEA epoch)."""
        channel = self.channels[name]
        self._accept(name, channel, channel.flush(), b"", host_ns, ChunkFlag.IDLE_FLUSH)

    def on_pps(self, edge: PpsEdge) -> None:
        labelled = self.timekeeper.on_pps(edge)
        self._log_pps(edge, labelled)

    def _accept(self, name: str, channel: Channel, records: list, raw: bytes, host_ns: int,
                flags: ChunkFlag) -> None:
        stamps: list[tuple[float, RawFlag]] = []
        now = time.monotonic()
        health = self.health[name]
        marks = getattr(channel, "time_marks", None)
        if marks:
            for mark in marks:
                self.stampings[name].observe_time_mark(mark)
            marks.clear()
        for i, rec in enumerate(records):
            if isinstance(rec, GnssFix):
                self._log_pps(None, self.timekeeper.on_fix(rec, host_ns))
            t = self.stampings[name].stamp(rec, host_ns, len(records) - 1 - i)
            if t is None or not math.isfinite(t):
                health.unstamped += 1
                stamps.append((math.nan, RawFlag.UNSTAMPED))
                continue
            self.ever_synced = True
            if not channel.usable(rec):
                health.invalid += 1
                stamps.append((t, RawFlag.INVALID))
                continue
            outcome = self.merge.push(name, t)
            if outcome is Outcome.ACCEPTED and not self._feed(channel.sample(rec, t), host_ns):
                self.merge.refused()
                outcome = Outcome.LATE
            if outcome is Outcome.LATE:
                health.late += 1
            elif outcome is Outcome.DUPLICATE:
                health.duplicate += 1
            else:
                health.arrived(now)
            stamps.append((t, _FLAG[outcome]))
        missed = getattr(channel, "missed", None)
        if missed is not None:
            health.missed = missed
        if self.rawlog is not None and (raw or records or flags):
            self.rawlog.write_raw(name, host_ns, stamps, raw, flags)

    # -- output ------------------------------------------------------------------------------
    def _feed(self, sample: Sample, read_ns: int) -> bool:
        """Into the live feed; False if a measurement is behind the window (late). ``read_ns``:
        host monotonic ns of the read that brought the sample (for ``status.latency``)."""
        if sample.kind is Kind.GNSS:
            self.last_fix = sample.record
            return self.feed.measurement(FeedKind.GNSS, sample.record)
        if sample.kind is Kind.WHEEL:
            kind = FeedKind.ODOMETER if isinstance(sample.record, OdometerSpeed) else FeedKind.WHEEL
            return self.feed.measurement(kind, sample.record)
        if self.initial is not None and self.init_t is None:
            self._initialize(sample.t)
            return True
        errors = self.feed.counters.engine_errors
        sol = self.feed.imu(sample.record)
        if self.feed.counters.engine_errors != errors:  # an engine error is counted, never fatal
            self.engine_errors += 1
            if self.engine_errors <= 10:
                log.error("engine failed at IMU t=%.3f: %r", sample.t, self.feed.last_error)
            return True
        self.fed += 1
        if sol is not None:
            self.last_solution = sol
            self.on_solution(sol)
            now_ns = time.monotonic_ns()
            self.latency.add(now_ns - read_ns)
            self.last_solution_ns = now_ns
        return True

    def _initialize(self, t: float) -> None:
        """Configured initial state: the engine starts at the first IMU epoch instead of aligning."""
        lat, lon, h, vel, roll, pitch, heading = self.initial
        self.engine.initialize(t, lat, lon, h, vel, roll, pitch, heading)
        self.feed.start_at(t)
        self.init_t = t
        if self.rawlog is not None:
            self.rawlog.write_json("init", {"t_gps_s": t}, t)

    @property
    def engine_mode(self) -> NavMode | None:
        """The engine's mode once it produces solutions, None before."""
        return None if self.last_solution is None else self.engine.mode

    # -- log ---------------------------------------------------------------------------------
    def _log_pps(self, edge: PpsEdge | None, labelled: PpsEdge | None) -> None:
        if self.rawlog is None or (edge is None and labelled is None):
            return
        e = labelled or edge
        host = self.timekeeper.host
        self.rawlog.write_json("pps", {"ticks_ns": e.ticks_ns, "gps_second": e.gps_second,
                                       "source": e.source, "labelled": labelled is not None})
        if labelled is not None:
            self.rawlog.write_json("clock", {
                "name": host.name, "state": host.state.value, "points": host.points,
                "residual_rms_ns": host.residual_rms_ns, "drift_ppb": host.drift_ppb,
                "last_residual_ns": host.stats.last_residual_ns}, float(labelled.gps_second))
