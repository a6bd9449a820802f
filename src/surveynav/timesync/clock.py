"""A clock model per time base: ticks (integer ns of some clock) -> GPS time (integer ns).

One :class:`ClockModel` is kept per time base: the host's ``CLOCK_MONOTONIC``, a 1553 bridge's
relative time counter, an IMU's own sample clock. It is fed *edges*: pairs of the time base's
ticks at an instant and the GPS time of that instant (a PPS edge labelled by
:class:`~surveynav.timesync.labeler.PpsLabeler`, or a device tick matched with a host time), and
fits ``gps_ns - ticks_ns = offset + drift * ticks_ns`` by least squares over a sliding window,
exactly, in integers (:mod:`surveynav.timesync.fit`).

State machine (:class:`SyncState`)::

    UNLOCKED --first edge--> LOCKING --lock_points edges, rms <= lock_max_rms_ns--> LOCKED
    LOCKED --no edge for holdover_after_ns (seen by advance())--> HOLDOVER
    HOLDOVER --an edge consistent with the prediction--> LOCKED
    HOLDOVER --uncertainty_ns(now) > max_holdover_uncertainty_ns--> UNLOCKED (fit forgotten)
    LOCKING --no edge for holdover_after_ns--> UNLOCKED (start again)
    any --max_consecutive_rejects outliers in a row--> LOCKING, restarted from the last edge
          (the clock stepped, or every earlier label was wrong)

An edge is an outlier when its residual from the prediction exceeds ``max_residual_ns`` (a wrong
label or a clock step, never jitter), or, once locked, ``outlier_k`` times the prediction sigma
(floored at ``min_threshold_ns``). While locking, where no sigma exists yet, the bound is the
jitter floor plus the largest rate error a crystal can have (``max_rate_error_ppb``).

That is for edges whose errors fall on both sides of the truth (PPS edges, latched time marks):
:attr:`FitMethod.LEAST_SQUARES`. Host arrival times of a device's samples are only ever late, by
anything from microseconds to a loop stall: :attr:`FitMethod.LOWER_ENVELOPE` fits the line under
them (:class:`~surveynav.timesync.fit.LowerEnvelopeFit`), which a late edge cannot move and an
early one corrects at once, so only ``max_residual_ns`` (a step) makes an outlier there. A
least-squares fit of arrivals cannot be gated safely while it locks: two arrivals 10 ms apart
whose delays differ by 150 us give a slope of 1.5 %, and the gate built around that line then
rejects every on-time arrival until ``max_consecutive_rejects`` restart it.

Pure: the model never reads a clock. The caller passes "now" (in the time base's ticks) to
:meth:`ClockModel.advance`, e.g. from the daemon's 1 Hz status tick.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field

from ..errors import SyncError
from ..types import PpsEdge
from .fit import LineFit, LowerEnvelopeFit
from .gpstime import NS_PER_S


class SyncState(enum.Enum):
    """How far a time base's mapping to GPS time can be trusted (transitions: module docstring)."""

    UNLOCKED = "UNLOCKED"  # no fit: to_gps_ns() raises SyncError
    LOCKING = "LOCKING"  # a fit from too few edges, or too noisy: usable, uncertainty large
    LOCKED = "LOCKED"  # enough consistent, recent edges
    HOLDOVER = "HOLDOVER"  # was locked, edges stopped: extrapolating, uncertainty growing


class FitMethod(enum.Enum):
    """How a clock model fits its line to the edges (module docstring)."""

    LEAST_SQUARES = "least_squares"  # errors either side: PPS edges, latched time marks
    LOWER_ENVELOPE = "lower_envelope"  # delays only: arrival times (a sample is never early)


@dataclass(frozen=True, slots=True)
class ClockConfig:
    """Tuning of one clock model. Defaults suit a host clock disciplined by a 1 Hz PPS."""

    window: int = 120  # edges in the fit; 2 min at 1 Hz averages 20 us jitter to ~3.7 us
    max_span_ns: int = 300 * NS_PER_S  # ns; older edges leave the fit even after dropouts
    lock_points: int = 5  # edges before LOCKED
    lock_max_rms_ns: int = 200_000  # ns; a noisier fit stays LOCKING (bad PPS wiring, USB)
    outlier_k: float = 5.0  # residual / prediction sigma beyond which an edge is rejected
    min_threshold_ns: int = 10_000  # ns; floor of the outlier bound (a fit can be too good)
    max_residual_ns: int = 2_000_000  # ns; larger is a mislabelled second or a clock step
    max_rate_error_ppb: int = 1_000_000  # 1000 ppm: worst crystal/oscillator we accept
    max_consecutive_rejects: int = 5  # then the clock is taken to have stepped: restart
    holdover_after_ns: int = 2_500_000_000  # ns; two missed 1 Hz edges before HOLDOVER
    # Unmodelled change of the rate (host crystal warming up): time error grows as
    # 0.5 * w * t^2; 1 ppb/s gives 1.8 us after a minute of holdover, 180 us after ten.
    frequency_wander_ppb_per_s: float = 1.0
    max_holdover_uncertainty_ns: int = 1_000_000  # ns; beyond this HOLDOVER -> UNLOCKED
    fit_drift: bool = True  # False fits an offset only (a deliberately wrong model, for tests)
    fit: FitMethod = FitMethod.LEAST_SQUARES

    def __post_init__(self) -> None:
        if self.window < 2 or self.lock_points < 2 or self.lock_points > self.window:
            raise ValueError("ClockConfig needs 2 <= lock_points <= window")
        if self.min_threshold_ns <= 0 or self.max_residual_ns < self.min_threshold_ns:
            raise ValueError("ClockConfig needs 0 < min_threshold_ns <= max_residual_ns")


@dataclass(slots=True)
class ClockStats:
    """Counters since the model was created."""

    accepted: int = 0
    rejected: int = 0
    restarts: int = 0  # fits thrown away after consecutive outliers
    holdovers: int = 0  # entries into HOLDOVER
    unlocks: int = 0  # fits forgotten (holdover too long, locking abandoned)
    last_residual_ns: int = 0  # residual of the last edge against the prediction


@dataclass(frozen=True, slots=True)
class ClockStatus:
    """A snapshot for the status topic and the log."""

    name: str
    state: SyncState
    points: int
    residual_rms_ns: float
    drift_ppb: float
    last_edge_ticks_ns: int | None
    stats: ClockStats = field(default_factory=ClockStats)


class ClockModel:
    """Maps one time base's ticks (integer ns) to GPS time (integer ns).

    Parameters
    ----------
    config : ClockConfig
        Window, lock and outlier settings.
    name : str
        The time base, for messages and status ("host", "bridge", "imu").

    Notes
    -----
    "GPS" is whatever reference the edges carry: a device clock can also be fitted against host
    time (ticks = device ns, reference = host monotonic ns) and chained through the host model
    (:class:`~surveynav.timesync.stamper.DeviceStamper`).
    """

    def __init__(self, config: ClockConfig | None = None, name: str = "host") -> None:
        self.config = config or ClockConfig()
        self.name = name
        self.stats = ClockStats()
        cfg = self.config
        self._fit = (LowerEnvelopeFit(cfg.fit_drift, cfg.max_rate_error_ppb)
                     if cfg.fit is FitMethod.LOWER_ENVELOPE else LineFit(cfg.fit_drift))
        self._state = SyncState.UNLOCKED
        self._consecutive_rejects = 0

    # -- feeding -----------------------------------------------------------------------------
    def add_edge(self, ticks_ns: int, gps_ns: int) -> bool:
        """Add one (ticks, GPS time) pair, in ns. Returns False if it was rejected as an outlier.

        Edges must come in increasing ticks; an edge not later than the last one is rejected.
        """
        ticks_ns, gps_ns = int(ticks_ns), int(gps_ns)
        fit = self._fit
        offset = gps_ns - ticks_ns
        if len(fit):
            if ticks_ns <= fit.last_x:
                self.stats.rejected += 1
                return False
            residual = offset - fit.predict(ticks_ns)
            self.stats.last_residual_ns = residual
            if abs(residual) > self._outlier_bound_ns(ticks_ns):
                return self._reject(ticks_ns, offset)
        else:
            self.stats.last_residual_ns = 0
        self._accept(ticks_ns, offset)
        return True

    def add_pps(self, edge: PpsEdge) -> bool:
        """Add a labelled PPS edge (its ``gps_second`` marks the instant ``ticks_ns``)."""
        if edge.gps_second is None:
            raise SyncError(f"clock '{self.name}': PPS edge at {edge.ticks_ns} ns is unlabelled")
        return self.add_edge(edge.ticks_ns, edge.gps_second * NS_PER_S)

    def advance(self, now_ticks_ns: int) -> SyncState:
        """Let time pass to ``now_ticks_ns`` (no edge seen): LOCKED may become HOLDOVER, etc."""
        fit, cfg = self._fit, self.config
        if not len(fit):
            return self._state
        elapsed = int(now_ticks_ns) - fit.last_x
        if self._state is SyncState.LOCKED and elapsed > cfg.holdover_after_ns:
            self._state = SyncState.HOLDOVER
            self.stats.holdovers += 1
        if self._state is SyncState.LOCKING and elapsed > cfg.holdover_after_ns:
            self._forget()
        elif (self._state is SyncState.HOLDOVER
              and self.uncertainty_ns(now_ticks_ns) > cfg.max_holdover_uncertainty_ns):
            self._forget()
        return self._state

    def reset(self) -> None:
        """Forget the fit (e.g. the device was reopened and its counter restarted)."""
        self._fit.clear()
        self._state = SyncState.UNLOCKED
        self._consecutive_rejects = 0

    # -- mapping -----------------------------------------------------------------------------
    def to_gps_ns(self, ticks_ns: int) -> int:
        """GPS time (ns) of the instant at ``ticks_ns``. Raises SyncError while UNLOCKED."""
        if not len(self._fit):
            raise SyncError(f"clock '{self.name}' is UNLOCKED: no PPS edge to map ticks with")
        ticks_ns = int(ticks_ns)
        return ticks_ns + self._fit.predict(ticks_ns)

    def uncertainty_ns(self, ticks_ns: int) -> int:
        """1-sigma uncertainty (ns) of :meth:`to_gps_ns` at ``ticks_ns``.

        From the fit's residual sigma and the leverage of ``ticks_ns`` (regression prediction
        variance), plus ``0.5 * w * t^2`` for frequency wander since the last edge. While too
        few edges give a sigma, the jitter floor plus the worst rate error since the last edge.
        Statistics, not time stamps, so computed in float.
        """
        fit, cfg = self._fit, self.config
        if not len(fit):
            return cfg.max_residual_ns
        since_s = max(0, int(ticks_ns) - fit.last_x) / NS_PER_S
        if len(fit) < cfg.lock_points or fit.dof() < 1:
            return cfg.min_threshold_ns + round(cfg.max_rate_error_ppb * since_s)
        sigma2 = fit.ssr() / fit.dof()
        wander = 0.5 * cfg.frequency_wander_ppb_per_s * since_s * since_s
        return round(math.sqrt(sigma2 * fit.leverage(int(ticks_ns)) + wander * wander))

    # -- reporting ---------------------------------------------------------------------------
    @property
    def state(self) -> SyncState:
        return self._state

    @property
    def points(self) -> int:
        """Edges in the current fit."""
        return len(self._fit)

    @property
    def residual_rms_ns(self) -> float:
        """RMS (ns) of the fit's residuals; 0.0 while the fit has no degrees of freedom left."""
        fit = self._fit
        if fit.dof() < 1:
            return 0.0
        return math.sqrt(fit.ssr() / len(fit))

    @property
    def drift_ppb(self) -> float:
        """Rate of GPS time relative to the ticks, minus one, in ppb (positive: ticks run slow)."""
        return self._fit.slope() * 1e9 if len(self._fit) >= 2 else 0.0

    @property
    def last_edge_ticks_ns(self) -> int | None:
        return self._fit.last_x if len(self._fit) else None

    def status(self) -> ClockStatus:
        """A snapshot of state, fit quality and counters."""
        stats = dataclasses.replace(self.stats)
        return ClockStatus(self.name, self._state, self.points, self.residual_rms_ns,
                           self.drift_ppb, self.last_edge_ticks_ns, stats)

    # -- internals ---------------------------------------------------------------------------
    def _outlier_bound_ns(self, ticks_ns: int) -> float:
        fit, cfg = self._fit, self.config
        if cfg.fit is FitMethod.LOWER_ENVELOPE:
            return cfg.max_residual_ns  # late edges cannot move the envelope; early ones correct it
        if len(fit) < cfg.lock_points or fit.dof() < 1:
            # No sigma yet: anything a real oscillator could drift to since the last edge.
            since_s = (ticks_ns - fit.last_x) / NS_PER_S
            bound = cfg.min_threshold_ns + cfg.max_rate_error_ppb * since_s
        else:
            sigma2 = fit.ssr() / fit.dof()
            model_u = self.uncertainty_ns(ticks_ns)
            # A new edge carries its own jitter on top of the prediction's uncertainty.
            bound = max(cfg.outlier_k * math.sqrt(sigma2 + model_u * model_u), cfg.min_threshold_ns)
        return min(bound, cfg.max_residual_ns)

    def _accept(self, ticks_ns: int, offset_ns: int) -> None:
        fit, cfg = self._fit, self.config
        fit.add(ticks_ns, offset_ns)
        while len(fit) > 2 and (len(fit) > cfg.window or fit.last_x - fit.first_x > cfg.max_span_ns):
            fit.drop_oldest()
        self._consecutive_rejects = 0
        self.stats.accepted += 1
        locked = len(fit) >= cfg.lock_points and self.residual_rms_ns <= cfg.lock_max_rms_ns
        self._state = SyncState.LOCKED if locked else SyncState.LOCKING

    def _reject(self, ticks_ns: int, offset_ns: int) -> bool:
        self.stats.rejected += 1
        self._consecutive_rejects += 1
        if self._consecutive_rejects < self.config.max_consecutive_rejects:
            return False
        # Several edges in a row disagree with the fit: the fit, not the edges, is wrong.
        self._fit.clear()
        self.stats.restarts += 1
        self.stats.last_residual_ns = 0
        self._accept(ticks_ns, offset_ns)
        return True

    def _forget(self) -> None:
        self._fit.clear()
        self._state = SyncState.UNLOCKED
        self.stats.unlocks += 1
