"""The navigation daemon: an asyncio loop around :class:`~.pipeline.Pipeline`.

One task (reader) per driver, a status tick (1 Hz by default: status topic,
sd_notify STATUS and WATCHDOG, clock holdover), the publisher and the live outputs. Start-up:
sources are opened; samples flow as soon as time sync can stamp them; the engine aligns (or
starts from the configured state); mode changes are logged and published. SIGTERM/SIGINT stop
the loop, the MCAP log is finished and :meth:`Daemon.run` returns 0 well within 2 s.
"""

from __future__ import annotations

import asyncio
import errno
import gc
import logging
import math
import signal
import sys
import time
from dataclasses import replace
from typing import Callable

from ..errors import ConfigError, DriverError, SyncError
from ..nav.engine import Engine
from ..settings import InitMode, PpsSource, Settings
from ..timesync.gpstime import gps_ns_to_s
from ..types import NavMode, PpsEdge, Solution
from .health import ModeTracker, daemon_mode
from .messages import solution_message
from .pipeline import Pipeline
from .publisher import Publisher
from .rawlog import LogSettings, LogState, RawLog
from .recipe import build_channels, recipe_metadata
from .sd_notify import Notifier
from .sensors import Stamping
from ..transports.backoff import Backoff
from .sources import CanSource, StreamSource
from .status import status_message
from .timing import TimeKeeper

log = logging.getLogger(__name__)

_DEG = math.pi / 180.0
_SHUTDOWN_S = 1.7  # s, the whole stop after SIGTERM (the issue allows 2 s)
_THREAD_STOP_S = 0.5  # s, for the PPS and NTRIP threads, joined side by side
_OUTPUT_CLOSE_S = 0.3  # s, for the gpsd and NMEA servers, closed together
_LOG_CLOSE_MIN_S = 0.5  # s, the least the log gets to write its summary and index
LOG_RETRY_S = 30.0  # s between attempts to start a stopped raw log again (disk freed, remounted)
#: s; the interpreter's default of 5 ms would be the latency a solution can wait behind the log
#: writer thread; shorter costs more switches between the two (measured: no CPU change at 200 Hz)
GIL_SWITCH_S = 0.0005
#: s without a solution after which the gpsd and NMEA outputs send "no fix" (at the status rate)
NO_FIX_AFTER_S = 1.5


class RateGate:
    """Admits one solution per 1/rate_hz of GPS time (0: every one)."""

    def __init__(self, rate_hz: float) -> None:
        self.period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self.next_t = -math.inf

    def admit(self, t: float) -> bool:
        if self.period == 0.0:
            return True
        if t + 1e-9 < self.next_t:
            return False
        self.next_t = (math.floor(t / self.period + 1e-9) + 1) * self.period
        return True


class Daemon:
    """Everything ``surveynav run`` runs.

    Parameters
    ----------
    settings : the validated config.
    pps_source : an object with ``start(on_edge)``/``stop()`` (the simulator's PPS, a DCD or
        kernel PPS source); None with ``[pps] source = "none"``.
    extra_metadata : more MCAP metadata (the demo records the scenario).
    on_solution : observer called with ``(Solution, message)`` for every published solution.
    on_status : observer called with every status message (the demo's status line, tests).
    on_started : called once the sources are open (the demo then starts its playback).
    engine : the engine to drive (default ``Engine(settings.engine)``).
    """

    def __init__(self, settings: Settings, *, pps_source=None,
                 extra_metadata: dict[str, dict[str, str]] | None = None,
                 on_solution: Callable[[Solution, dict], None] | None = None,
                 on_status: Callable[[dict], None] | None = None,
                 on_started: Callable[["Daemon"], None] | None = None,
                 engine=None) -> None:
        self.settings = settings
        self.pps_source = pps_source
        self.observers = (on_solution, on_status)
        self.on_started = on_started
        self.started_mono = time.monotonic()
        self.mode = ModeTracker()
        self.notifier = Notifier.from_environ()
        self.publisher = Publisher(settings.publish.endpoint, settings.publish.sndhwm,
                                   settings.publish.curve_key_dir)
        self.rawlog = self._make_log(extra_metadata or {})
        self.timekeeper = TimeKeeper(
            settings.pps.source is not PpsSource.NONE,
            gnss_latency_ns=round(settings.gnss.nmea_latency_s * 1e9) if settings.gnss else 0,
            message_late_ns=round(settings.pps.message_late_s * 1e9))
        channels = build_channels(settings)
        stampings = {n: Stamping(c.kind, self.timekeeper.host, _rate(settings, n),
                                 _latency(settings, n)) for n, c in channels.items()}
        engine = engine if engine is not None else Engine(settings.engine)
        self.pipeline = Pipeline(channels, stampings, self.timekeeper, engine,
                                 settings.daemon.reorder_window_s, self._on_solution, self.rawlog,
                                 _initial(settings), {n: _rate(settings, n) for n in channels})
        self.solution_gate = RateGate(settings.publish.solution_rate_hz)
        self.sources: dict[str, object] = {}
        self.outputs: list = []
        self.ntrip = None
        self.rtcm_stream = None  # TransportCorrections, with [corrections] source
        self._stop: asyncio.Event | None = None
        self.shutdown_s: float | None = None  # s, how long the last stop took
        # () -> True if SIGTERM/SIGINT came before the loop's own handlers were in place
        self.stop_requested: Callable[[], bool] | None = None
        self.pps_error: str | None = None  # the PPS source's last failure
        self.pps_restarts = 0  # PPS threads that died at run time and were started again
        self._pps_retry: asyncio.TimerHandle | None = None
        self._pps_backoff: Backoff | None = None
        self._pps_started = 0.0  # monotonic s of the last successful PPS start
        self._log_failed = False  # the raw log is in ERROR or DISK_FULL (journal told)
        self._log_retry_at = 0.0  # monotonic s of the next attempt to start it again
        self._loop: asyncio.AbstractEventLoop | None = None
        self._idle: dict[str, asyncio.TimerHandle] = {}
        self.last_status: dict | None = None
        self._engine_mode: NavMode | None = None
        self._startup_reported = False
        self._output_mono = -math.inf  # monotonic s of the last solution given to the outputs
        self._leap_checked = False  # [gnss] leap_seconds compared with the table once

    def _make_log(self, extra: dict) -> RawLog | None:
        ls = self.settings.log
        if not ls.enabled:
            return None
        meta = recipe_metadata(self.settings)
        meta.update(extra)
        return RawLog(LogSettings(ls.directory, rotate_bytes=int(ls.rotate_mb * 1e6),
                                  rotate_s=ls.rotate_min * 60.0, chunk_bytes=int(ls.chunk_kb * 1e3),
                                  flush_s=ls.flush_s), metadata=meta)

    # -- lifecycle ---------------------------------------------------------------------------
    async def run(self, duration_s: float | None = None) -> int:
        """Run until SIGTERM/SIGINT, :meth:`stop` or ``duration_s``; returns the exit status 0."""
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            try:
                self._loop.add_signal_handler(sig, self.stop)
            except (NotImplementedError, RuntimeError, ValueError):
                pass  # not the main thread (tests run the daemon in a thread)
        if self.stop_requested is not None and self.stop_requested():
            self.stop()  # a signal came while the daemon was being built: start and stop at once
        try:
            await self._start_outputs()  # first: a port taken stops start-up before a log is begun
        except ConfigError:
            for out in self.outputs:  # those that did start, and the ZeroMQ socket: let go
                await out.close()
            self.publisher.close()
            raise
        if self.rawlog is not None:
            self.rawlog.start()
        self._start_sources()
        if self.on_started is not None:
            self.on_started(self)
        self.notifier.ready(f"{self.mode.mode.value}: waiting for "
                            f"{', '.join(self.missing_sensors()) or 'the filter'}")
        log.info("surveynav running; publishing on %s", self.publisher.bound)
        status = asyncio.ensure_future(self._status_loop())
        try:
            if duration_s is None:
                await self._stop.wait()
            else:
                await asyncio.wait_for(self._stop.wait(), timeout=duration_s)
        except asyncio.TimeoutError:
            pass
        finally:
            status.cancel()
            await self._shutdown()
        return 0

    def stop(self) -> None:
        """Ask the loop to finish (signal handler, or from the loop's own thread)."""
        if self._stop is not None:
            self._stop.set()

    def stop_threadsafe(self) -> None:
        if self._loop is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self.stop)

    async def _shutdown(self) -> None:
        """Stop within :data:`_SHUTDOWN_S`: the PPS and NTRIP threads are joined side by side,
        the outputs closed together, and the log gets what is left of the budget (at least
        :data:`_LOG_CLOSE_MIN_S`). ``shutdown_s`` is how long it took."""
        begin = time.monotonic()
        deadline = begin + _SHUTDOWN_S
        loop = asyncio.get_running_loop()
        self.notifier.stopping("stopping")
        for source in self.sources.values():
            source.close()
        for h in self._idle.values():
            h.cancel()
        joins = [loop.run_in_executor(None, worker.stop, _THREAD_STOP_S)
                 for worker in (self.pps_source, self.ntrip) if worker is not None]
        if joins:
            await asyncio.wait(joins, timeout=_THREAD_STOP_S + 0.1)
        self._publish_status()
        if self.outputs:
            closing = [asyncio.ensure_future(out.close()) for out in self.outputs]
            done, pending = await asyncio.wait(closing, timeout=_OUTPUT_CLOSE_S)
            for task in pending:
                task.cancel()
            for task in done:
                if task.exception() is not None:
                    log.warning("closing an output: %s", task.exception())
        if self.rawlog is not None:
            budget = max(_LOG_CLOSE_MIN_S, deadline - time.monotonic())
            await loop.run_in_executor(None, self.rawlog.close, budget)
        self.publisher.close()
        self.notifier.close()
        self.shutdown_s = time.monotonic() - begin
        log.info("surveynav stopped (%.2f s)", self.shutdown_s)

    # -- sources -----------------------------------------------------------------------------
    def _start_sources(self) -> None:
        s, loop = self.settings, self._loop
        self._add_stream("imu", s.imu.source.url)
        if s.gnss is not None:
            self._add_stream("gnss", s.gnss.source.url)
        if s.wheel is not None and s.wheel.enabled:
            src = CanSource("wheel", s.wheel.interface, s.wheel.channel,
                            lambda raw, ns: self._on_bytes("wheel", raw, ns),
                            backoff=self._backoff())
            self.sources["wheel"] = src
            src.start(loop)
        if self.pps_source is not None:
            self._start_pps(self._backoff())
        if s.corrections.enabled and s.gnss is not None:
            if s.corrections.source:
                self._start_rtcm_stream()
            else:
                self._start_ntrip()

    def _start_pps(self, backoff: Backoff) -> None:
        """Start the PPS source; a missing device is retried with backoff, never fatal."""
        loop = self._loop
        if self._stop is not None and self._stop.is_set():
            return
        try:
            self.pps_source.start(lambda edge: loop.call_soon_threadsafe(self._on_pps, edge))
        except (DriverError, OSError) as exc:
            self.pps_error = str(exc)
            delay = backoff.next_delay()
            log.warning("PPS: %s; retrying in %.1f s", exc, delay)
            self._pps_retry = loop.call_later(delay, self._start_pps, backoff)
            return
        self._pps_retry = None
        self._pps_backoff = backoff
        self._pps_started = time.monotonic()

    def _supervise_pps(self) -> None:
        """From the status loop: a PPS thread that died at run time (the device unplugged: EIO)
        is started again with backoff, as a vanished serial device is reopened."""
        src = self.pps_source
        if src is None or self._pps_retry is not None or getattr(src, "alive", True):
            return
        error = getattr(src, "error", None)
        if error is None:
            return
        self.pps_error = str(error)
        self.pps_restarts += 1
        backoff = self._pps_backoff or self._backoff()
        delay = backoff.delay_after(time.monotonic() - self._pps_started)  # afresh if it ran long
        log.warning("PPS: %s; restarting in %.1f s", error, delay)
        self._pps_retry = self._loop.call_later(delay, self._start_pps, backoff)

    def _supervise_log(self) -> None:
        """From the status loop: say in the journal when the raw log stops (the status topic
        already does), and try a new part every LOG_RETRY_S until it records again."""
        log_ = self.rawlog
        if log_ is None:
            return
        failed = log_.state in (LogState.ERROR, LogState.DISK_FULL)
        if failed and not self._log_failed:
            log.error("raw log stopped (%s: %s); navigation goes on, retrying every %.0f s",
                      log_.state.value, log_.error, LOG_RETRY_S)
            self._log_retry_at = time.monotonic() + LOG_RETRY_S
        elif not failed and self._log_failed:
            log.warning("raw log recording again in %s", log_.path)
        self._log_failed = failed
        if failed and time.monotonic() >= self._log_retry_at:
            self._log_retry_at = time.monotonic() + LOG_RETRY_S
            log_.retry()

    def _backoff(self) -> Backoff:
        d = self.settings.daemon
        return Backoff(initial=d.reopen_min_s, maximum=d.reopen_max_s)

    def _add_stream(self, name: str, url: str) -> None:
        self._add_stream_to(name, url, lambda raw, ns: self._on_bytes(name, raw, ns))

    def _add_stream_to(self, name: str, url: str, on_bytes) -> None:
        src = StreamSource(name, url, on_bytes, backoff=self._backoff())
        self.sources[name] = src
        src.start(self._loop)

    def _start_ntrip(self) -> None:
        from ..transports.ntrip import NtripClient, load_credentials, parse_ntrip_url

        c = self.settings.corrections
        gnss = self.pipeline.channels["gnss"]
        self.ntrip = NtripClient(parse_ntrip_url(c.caster), load_credentials(c.credentials_file),
                                 lambda frame: self._loop.call_soon_threadsafe(self._on_rtcm, frame),
                                 gga=lambda: gnss.last_gga)
        self.ntrip.start()

    def _start_rtcm_stream(self) -> None:
        """RTCM 3 from a raw stream (a base radio on a serial port, a TCP server, a capture):
        read by a source task like the sensors, reopened with backoff, each frame CRC-checked
        and forwarded to the receiver as from a caster."""
        from ..transports.ntrip import TransportCorrections

        self.rtcm_stream = TransportCorrections(None, self._on_rtcm)
        self._add_stream_to("rtcm", self.settings.corrections.source,
                            lambda raw, ns: self.rtcm_stream.feed(raw))

    # -- callbacks (all on the loop) -----------------------------------------------------------
    def _on_bytes(self, name: str, raw: bytes, host_ns: int) -> None:
        self.pipeline.on_bytes(name, raw, host_ns)
        if name == "gnss":
            self._arm_idle(name)

    def _arm_idle(self, name: str) -> None:
        old = self._idle.pop(name, None)
        if old is not None:
            old.cancel()
        delay = self.settings.gnss.idle_flush_s
        self._idle[name] = self._loop.call_later(delay, self._on_idle, name)

    def _on_idle(self, name: str) -> None:
        self._idle.pop(name, None)
        self.pipeline.on_idle(name, time.monotonic_ns())

    def _on_pps(self, edge: PpsEdge) -> None:
        self.pipeline.on_pps(edge)

    def _on_rtcm(self, frame: bytes) -> None:
        gnss = self.sources.get("gnss")
        if gnss is not None:
            gnss.write(frame)
        if self.rawlog is not None:
            self.rawlog.write_raw("rtcm", time.monotonic_ns(), [], frame)

    # -- solutions and status ------------------------------------------------------------------
    def _current_mode(self) -> NavMode:
        now = time.monotonic()
        timeout = self.settings.daemon.sensor_timeout_s
        imu_silent = self.pipeline.health["imu"].silent(now, timeout)
        last = self.pipeline.last_solution_ns
        # (ALIGNING after a restart of the engine is a mode of its own, not a failure)
        stalled = (last is not None and self.pipeline.engine.mode is not NavMode.ALIGNING
                   and time.monotonic_ns() - last > timeout * 1e9)
        return daemon_mode(self.pipeline.engine_mode, imu_silent, self.timekeeper.state,
                           self.pipeline.ever_synced, stalled)

    def _check_mode(self) -> NavMode:
        mode = self._current_mode()
        old = self.mode.update(mode)
        if old is not None:
            log.info("mode %s -> %s", old.value, mode.value)
            if self.rawlog is not None:
                self.rawlog.write_json("mode", {"from": old.value, "to": mode.value})
            self.notifier.status(self._status_line())
            self._publish_status()
        return mode

    def _on_solution(self, sol: Solution) -> None:
        if sol.mode is not self._engine_mode:
            self._engine_mode = sol.mode
            self._check_mode()
        mode = self.mode.mode
        if self.solution_gate.admit(sol.t):
            msg = solution_message(sol, mode)
            body = self.publisher.publish("solution", msg)
            if self.rawlog is not None:
                self.rawlog.write_json("solution", body, sol.t)  # exactly what was published
            if self.observers[0] is not None:
                self.observers[0](sol, msg)
        if self.outputs:
            self._output_mono = time.monotonic()
            # A DEGRADED daemon (IMU silent, time sync lost) must not be reported as DGPS-aided
            # to mapping software: the outputs get the daemon's mode then, not the filter's.
            shown = replace(sol, mode=mode) if mode is NavMode.DEGRADED else sol
            for out in self.outputs:
                out.publish(shown, self.pipeline.last_fix)

    def missing_sensors(self) -> list[str]:
        """Sensors not heard from yet (start-up waits up to ``daemon.sensor_wait_s`` for them)."""
        return [n for n, h in self.pipeline.health.items() if h.last_arrival is None]

    def _check_startup(self) -> None:
        if self._startup_reported:
            return
        missing = self.missing_sensors()
        waited = time.monotonic() - self.started_mono
        if not missing:
            log.info("all sensors delivering after %.1f s", waited)
            self._startup_reported = True
        elif waited > self.settings.daemon.sensor_wait_s:
            log.warning("no data from %s after %.0f s; navigating with the others",
                        ", ".join(missing), waited)
            self._startup_reported = True

    async def _status_loop(self) -> None:
        """Status at ``publish.status_rate_hz``, and the watchdog ping at its own interval
        (half of WatchdogSec), each on its own schedule: a short watchdog does not publish more
        status than configured, nor a slow status rate starve the watchdog."""
        period = 1.0 / self.settings.publish.status_rate_hz
        watchdog = self.notifier.watchdog_interval_s()
        next_status = time.monotonic() + period
        next_dog = time.monotonic() if watchdog is not None else math.inf
        while True:
            await asyncio.sleep(max(0.0, min(next_status, next_dog) - time.monotonic()))
            now = time.monotonic()
            if now >= next_dog:
                self.notifier.watchdog()
                next_dog = now + watchdog
            if now < next_status:
                continue
            next_status = max(next_status + period, now)
            self.timekeeper.advance(time.monotonic_ns())
            self._supervise_pps()
            self._supervise_log()
            self._check_startup()
            self._check_mode()
            self._publish_status()
            self._outputs_without_solution()
            self._check_leap_seconds()
            self.notifier.status(self._status_line())

    def _check_leap_seconds(self) -> None:
        """Once, at the first fix with a date: warn if ``[gnss] leap_seconds`` is not GPS - UTC
        for that date. The receiver's UTC is read, and the live outputs' UTC written, with the
        configured value; a wrong one shifts both by the difference, and ``export`` (which takes
        UTC from the table for the date) would then disagree with the live outputs."""
        fix, g = self.pipeline.last_fix, self.settings.gnss
        if self._leap_checked or fix is None or g is None:
            return
        self._leap_checked = True
        from ..outputs.gpstime import is_seconds_of_week, leap_seconds_at

        if is_seconds_of_week(fix.t):
            return  # no date to look the value up for
        expected = leap_seconds_at(fix.t)
        if expected != g.leap_seconds:
            log.warning("[gnss] leap_seconds = %d, but GPS - UTC was %d s at this fix's date "
                        "(%s): the receiver's times are read and the gpsd/NMEA outputs' UTC "
                        "written %+d s off; set leap_seconds = %d (%s)", g.leap_seconds,
                        expected, fix.utc.date() if fix.utc else "GPS s %.0f" % fix.t,
                        g.leap_seconds - expected, expected, self.settings.file)

    def _outputs_without_solution(self) -> None:
        """With no solution for :data:`NO_FIX_AFTER_S` (aligning, the IMU silent), the live
        outputs say "no fix" (gpsd TPV mode 1, GGA quality 0 / RMC V) at the status rate
        instead of going quiet, as a receiver does: clients tell no fix from a dead link."""
        if not self.outputs or time.monotonic() - self._output_mono < NO_FIX_AFTER_S:
            return
        try:
            t = gps_ns_to_s(self.timekeeper.host.to_gps_ns(time.monotonic_ns()))
        except SyncError:
            t = None  # no GPS time yet: the sentences' time fields stay empty
        for out in self.outputs:
            out.publish_no_fix(t)

    def _publish_status(self) -> None:
        msg = status_message(self)
        self.last_status = msg
        body = self.publisher.publish("status", msg)
        if self.rawlog is not None and self.rawlog.state is LogState.RECORDING:
            self.rawlog.write_json("status", body, msg.get("t_gps_s"))
        if self.observers[1] is not None:
            self.observers[1](msg)

    def _status_line(self) -> str:
        sol = self.pipeline.last_solution
        if sol is None:
            missing = self.missing_sensors()
            return (f"{self.mode.mode.value}: waiting for {', '.join(missing)}" if missing
                    else f"{self.mode.mode.value}: aligning")
        return (f"{self.mode.mode.value} lat {math.degrees(sol.lat):.7f} lon "
                f"{math.degrees(sol.lon):.7f} h {sol.h:.2f} m sigma_h "
                f"{math.hypot(*sol.sigma_pos_ned[:2]):.2f} m")

    async def _start_outputs(self) -> None:
        s = self.settings
        if not (s.gpsd.enabled or s.nmea.enabled):
            return
        from ..outputs.nmea_out import NmeaOutput

        # One GPS - UTC for input and output: the receiver's NMEA is read with [gnss] leap_seconds.
        leap = {"leap_seconds": s.gnss.leap_seconds} if s.gnss is not None else {}
        # The NMEA sentences also answer the gpsd server's ?WATCH={"nmea":true} (gpspipe -r),
        # whether or not the NMEA output itself is on (then only as a formatter, never started).
        nmea = NmeaOutput(replace(s.nmea, **leap))
        if s.gpsd.enabled:
            from ..outputs.gpsd_server import GpsdServer

            self.outputs.append(GpsdServer(replace(s.gpsd, **leap), nmea_sentences=nmea.sentences,
                                           nmea_no_fix=nmea.no_fix_sentences))
        if s.nmea.enabled:
            self.outputs.append(nmea)
        for out in self.outputs:
            try:
                await out.start()
            except OSError as exc:  # the port is taken (another gpsd, a second daemon) or not ours
                section = "gpsd" if out is not nmea else "nmea"
                cfg = s.gpsd if section == "gpsd" else s.nmea
                # an address this host does not have is the bind key's fault, not the port's
                key, value = (("bind", cfg.bind) if exc.errno == errno.EADDRNOTAVAIL
                              else ("port", cfg.port))
                raise ConfigError(str(s.file), f"outputs.{section}.{key}", value,
                                  f"cannot listen on {cfg.bind}:{cfg.port}: "
                                  f"{exc.strerror or exc}") from None


def run_daemon(daemon: Daemon, duration_s: float | None = None,
               stop_requested: Callable[[], bool] | None = None) -> int:
    """Run ``daemon`` on a fresh event loop until it stops; returns its exit status.

    The process is tuned for latency first (this is the daemon's own process, unlike the tests,
    which run a Daemon in a thread): everything built at start-up (modules, config, drivers) is
    moved out of the garbage collector's sight, so that a full collection scans the few objects
    the loop keeps instead of ~30 ms of start-up objects while a sample waits; and the thread
    switch interval is cut from 5 ms to ``GIL_SWITCH_S``, the longest the loop then waits for
    the log writer thread to hand over the interpreter.
    """
    gc.collect()
    gc.freeze()
    sys.setswitchinterval(GIL_SWITCH_S)
    daemon.stop_requested = stop_requested
    return asyncio.run(daemon.run(duration_s))


def _rate(settings: Settings, name: str) -> float:
    return {"imu": settings.imu.rate_hz,
            "gnss": settings.gnss.rate_hz if settings.gnss else 1.0,
            "wheel": settings.wheel.rate_hz if settings.wheel else 10.0}[name]


def _latency(settings: Settings, name: str) -> float:
    return {"imu": settings.imu.latency_s, "gnss": 0.0,
            "wheel": settings.wheel.latency_s if settings.wheel else 0.0}[name]


def _initial(settings: Settings) -> tuple | None:
    i = settings.initial
    if i.mode is not InitMode.GIVEN:
        return None
    return (i.lat_deg * _DEG, i.lon_deg * _DEG, i.h_m, i.vel_ned_m_s, i.roll_deg * _DEG,
            i.pitch_deg * _DEG, i.heading_deg * _DEG)
