"""The demo's simulated hardware: the ``paper`` drive played through the stand-ins in real time.

IMU increments go out as the config's ``[imu] protocol`` says: Chapter 10 1553 packets on UDP
(the bridge stand-in), or Xsens MTData2 / KVH 1750 frames on a pseudo-terminal behind the
config's ``device`` link (each frame due when its last byte would have crossed a line at the
configured baud). The receiver's NMEA goes on another pseudo-terminal, corrections come from the
loopback NTRIP caster, the encoder's frames go on a python-can virtual bus, and PPS edges come from
the seeded PPS model. Everything is scheduled from one anchor: GPS time ``t_ref`` (the first IMU epoch played)
happens at host monotonic ``host0``, so the PPS edges, the fixes and the IMU packets agree as
they would on a vehicle. The drive starts ``start_offset_s`` into the scenario, so that a short
demo has a short static alignment and then drives.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from ..errors import ConfigError
from ..protocols.ch10_1553 import load_ins_map
from ..protocols.imu_frames import Mounting
from ..protocols.nmea_build import fix_to_nmea
from ..settings import ImuProtocol, Settings
from ..sim.drive import SimDrive, simulate
from ..sim.scenario import load_scenario
from ..sim.standin_pps import PpsSimConfig, SimulatedPps
from ..timesync.gpstime import NS_PER_S
from ..types import PpsEdge

# The receiver's NMEA leaves about this long after its epoch (typical of survey receivers).
NMEA_LATENCY_S = 0.05
# Playback begins this long after start(): every stand-in is running by then.
LEAD_S = 0.5
# An MTi counts SampleTimeFine (10 kHz) from power-on: the demo's has been on for about an hour,
# so that nothing can mistake the counter for the time since the first sample.
XSENS_SAMPLE_TIME_FINE0 = 36_000_000


@dataclass(frozen=True, slots=True)
class DemoPlan:
    scenario: str = "paper"
    seed: int = 1
    duration_s: float = 60.0
    start_offset_s: float = 160.0  # s into the scenario: 20 s of the static alignment are left


def simulate_plan(plan: DemoPlan) -> SimDrive:
    """The drive a :class:`DemoRig` plays for ``plan`` (tests simulate it once for several rigs)."""
    # Live receivers give GPS seconds since 1980, not seconds of the week: play the drive in
    # those, so that NMEA dates, published GPS weeks and gpsd times are the scenario's own.
    return simulate(load_scenario(plan.scenario), plan.seed,
                    duration_s=plan.start_offset_s + plan.duration_s + 5.0, since_gps_epoch=True)


class PpsPlayer:
    """PPS edges of a :class:`SimulatedPps` in real time (``start(on_edge)``/``stop()``)."""

    def __init__(self, sim: SimulatedPps, seconds: int) -> None:
        self.sim, self.seconds = sim, seconds
        self.edges = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, on_edge) -> None:
        events = [e for e in self.sim.events(self.seconds) if isinstance(e, PpsEdge)]
        self._thread = threading.Thread(target=self._run, args=(events, on_edge), daemon=True,
                                        name="surveynav-demo-pps")
        self._thread.start()

    def _run(self, events, on_edge) -> None:
        for edge in events:
            if self._stop.wait(max(0, edge.ticks_ns - time.monotonic_ns()) / NS_PER_S):
                return
            self.edges += 1
            on_edge(edge)

    def stop(self, timeout_s: float = 1.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)


class DemoRig:
    """Builds the drive and the stand-ins for a daemon configured by ``settings``."""

    def __init__(self, settings: Settings, plan: DemoPlan, drive: SimDrive | None = None) -> None:
        self.settings, self.plan = settings, plan
        self.drive: SimDrive = drive if drive is not None else simulate_plan(plan)
        t0 = self.drive.start_t + plan.start_offset_s
        t1 = t0 + plan.duration_s + 2.0
        self.imu = [s for s in self.drive.imu if t0 < s.t <= t1]
        self.gnss = [f for f in self.drive.gnss if t0 < f.t <= t1]
        self.wheel = [w for w in self.drive.wheel if t0 < w.t <= t1]
        self.t_ref = self.imu[0].t
        self.host0 = 0
        self.standins: list = []
        self.pps: PpsPlayer | None = None

    # -- stand-ins that must exist before the daemon opens its devices ------------------------
    def open(self) -> None:
        from ..sim.standin_caster import LoopbackCaster
        from ..sim.standin_serial import PtyStandin

        s = self.settings
        self.host0 = time.monotonic_ns() + round(LEAD_S * NS_PER_S) + NS_PER_S  # after start-up
        self.imu_pty: PtyStandin | None = None
        if s.imu.protocol is not ImuProtocol.CH10:
            self.imu_pty = PtyStandin((), link=_serial_link(s, "imu"))
            self.standins.append(self.imu_pty)
        if s.gnss is not None:
            self.gnss_pty = PtyStandin((), link=_serial_link(s, "gnss"))
            self.standins.append(self.gnss_pty)
        self.caster = None
        if s.corrections.enabled:
            port = urlsplit(s.corrections.caster).port
            self.caster = LoopbackCaster(port=port, interval=1.0)
            self.standins.append(self.caster)
        self.pps = PpsPlayer(self._pps_sim(), int(self.plan.duration_s) + 3)

    def _imu_schedule(self) -> list[tuple[float, bytes]]:
        """The serial IMU's frames, relative to ``t_ref`` at ``host0``."""
        from ..sim.imu_encode import serial_schedule

        imu = self.settings.imu
        mounting = (Mounting.from_euler_deg(*imu.mounting_rpy_deg) if imu.mounting_rpy_deg
                    else Mounting())
        return serial_schedule(self.imu, imu.protocol.value, mounting=mounting,
                               baud=_serial_baud(imu.source.url),
                               sample_time_fine0=XSENS_SAMPLE_TIME_FINE0)

    def _nmea_schedule(self) -> list[tuple[float, bytes]]:
        """The receiver's NMEA, relative to ``t_ref`` at ``host0``."""
        leap = self.settings.gnss.leap_seconds  # the UTC a receiver would print: the config's
        return [(f.t - self.t_ref + NMEA_LATENCY_S, fix_to_nmea(f, leap_seconds=leap))
                for f in self.gnss]

    def _pps_sim(self) -> SimulatedPps:
        first = math.ceil(self.t_ref)
        cfg = PpsSimConfig(host_drift_ppb=0, drift_walk_ppb_per_sqrt_s=0.0, dropout_prob=0.02,
                           fix_dropout_prob=0.0, start_gps_ns=first * NS_PER_S,
                           host_start_ns=self.host0 + round((first - self.t_ref) * NS_PER_S),
                           seed=self.plan.seed)
        return SimulatedPps(cfg)

    # -- playback ------------------------------------------------------------------------------
    def start(self) -> None:
        """Start every stand-in so that ``t_ref`` plays at ``host0``."""
        from ..sim.standin_bridge import BridgeStandin
        from ..sim.standin_can import EncoderStandin, encoder_frames

        s = self.settings
        if self.caster is not None:
            self.caster.start()
        # the ptys play against host0 itself: a serial sample is stamped by its arrival
        if s.gnss is not None:
            self.gnss_pty.schedule = self._nmea_schedule()
            self.gnss_pty.start(at_ns=self.host0)
        if self.imu_pty is not None:
            self.imu_pty.schedule = self._imu_schedule()
            self.imu_pty.start(at_ns=self.host0)
        delay = max(0.0, (self.host0 - time.monotonic_ns()) / NS_PER_S)
        if self.imu_pty is None:
            imu_url = urlsplit(s.imu.source.url)
            bridge = BridgeStandin(self.imu, load_ins_map(str(s.imu.message_map)), imu_url.port,
                                   host=imu_url.hostname or "127.0.0.1")
            self.standins.append(bridge)
            threading.Timer(delay, bridge.start).start()
        if s.wheel is not None and s.wheel.enabled:
            encoder = EncoderStandin(encoder_frames(self.wheel), channel=s.wheel.channel,
                                     interface=s.wheel.interface)
            self.standins.append(encoder)
            wheel_lag = (self.wheel[0].t - self.t_ref) if self.wheel else 0.0
            threading.Timer(delay + max(0.0, wheel_lag), encoder.start).start()

    def stop(self) -> None:
        for st in reversed(self.standins):
            try:
                (getattr(st, "stop", None) or st.close)()
            except Exception:  # a stand-in that never started
                pass

    def truth_messages(self, chunk_s: float = 1.0) -> list[dict]:
        """The simulator's truth over the played span, in 1 s batches for the ``truth`` channel."""
        tr = self.drive.truth
        sel = [i for i in range(tr.t.size) if self.t_ref - 0.02 <= tr.t[i] <= self.imu[-1].t]
        out = []
        step = max(1, round(chunk_s * self.settings.imu.rate_hz))
        for k in range(0, len(sel), step):
            idx = sel[k:k + step]
            out.append({"t": tr.t[idx].tolist(), "lat": tr.lat[idx].tolist(),
                        "lon": tr.lon[idx].tolist(), "h": tr.h[idx].tolist(),
                        "vel_ned": tr.vel_ned[idx].tolist(), "roll": tr.roll[idx].tolist(),
                        "pitch": tr.pitch[idx].tolist(), "heading": tr.heading[idx].tolist(),
                        "motion_start_t": self.drive.motion_start_t})
        return out


def _serial_link(settings: Settings, sensor: str) -> Path:
    """Where the stand-in puts its pty's link: the ``device`` of the sensor's serial source."""
    parts = urlsplit(getattr(settings, sensor).source.url)
    if parts.scheme != "serial":
        raise ConfigError(settings.file, f"{sensor}.transport", parts.scheme,
                          "the demo's stand-in for this sensor is a pseudo-terminal: "
                          "use transport = \"serial\"")
    link = Path(parts.path)
    link.parent.mkdir(parents=True, exist_ok=True)
    return link


def _serial_baud(url: str) -> int:
    """The ``baud`` of a ``serial://`` source URL (bit/s)."""
    return int(parse_qs(urlsplit(url).query)["baud"][-1])
