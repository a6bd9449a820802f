"""Sensor health: rates, drops and silence per sensor, and the mode the daemon reports.

The engine decides between DGPS_INS, INS_VMS and INS_ONLY from the measurements it gets; the
daemon adds what only it can see: ALIGNING while the clocks or the IMU are not there yet, and
DEGRADED when the IMU has gone silent or time synchronization is lost after having been had.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

from ..timesync.clock import SyncState
from ..types import NavMode

# Rates are counted over a sliding window of this length: long enough to be steady at 1 Hz GNSS.
_RATE_WINDOW_S = 5.0


@dataclass(slots=True)
class SensorHealth:
    """Counters of one sensor, updated by the loop."""

    name: str
    nominal_hz: float
    samples: int = 0  # records fed to the merge
    late: int = 0
    duplicate: int = 0
    unstamped: int = 0  # decoded before time sync could stamp them
    invalid: int = 0  # records the sensor itself flagged invalid (not fed)
    missed: int = 0  # gaps in the sensor's own counter
    last_arrival: float | None = None  # time.monotonic()
    _arrivals: deque = field(default_factory=deque)

    def arrived(self, now: float) -> None:
        self.samples += 1
        self.last_arrival = now
        self._arrivals.append(now)

    def rate_hz(self, now: float) -> float:
        """Arrivals per second over the last few seconds."""
        q = self._arrivals
        while q and q[0] < now - _RATE_WINDOW_S:
            q.popleft()
        if len(q) < 2 or q[-1] <= q[0]:
            return 0.0
        return (len(q) - 1) / (q[-1] - q[0])

    def silent(self, now: float, timeout_s: float) -> bool:
        return self.last_arrival is None or now - self.last_arrival > timeout_s

    @property
    def drops(self) -> int:
        """Samples lost or thrown away: counter gaps, late, duplicate and invalid samples."""
        return self.missed + self.late + self.duplicate + self.invalid


def daemon_mode(engine_mode: NavMode | None, imu_silent: bool, sync: SyncState,
                ever_synced: bool, no_solutions: bool = False) -> NavMode:
    """The mode to publish, given the engine's and what the daemon sees of its inputs.
    ``no_solutions``: the engine navigated, the IMU still delivers, but no solution has come
    for the sensor timeout (the engine fails on every sample)."""
    if engine_mode is None:
        return NavMode.DEGRADED if ever_synced and imu_silent else NavMode.ALIGNING
    if imu_silent or no_solutions:
        return NavMode.DEGRADED
    if ever_synced and sync is SyncState.UNLOCKED:
        return NavMode.DEGRADED
    return engine_mode


class ModeTracker:
    """Remembers the published mode and reports changes once."""

    def __init__(self) -> None:
        self.mode = NavMode.ALIGNING
        self.changes: list[tuple[float, NavMode, NavMode]] = []  # (monotonic, old, new)

    def update(self, mode: NavMode) -> NavMode | None:
        """The previous mode if ``mode`` is a change, else None."""
        if mode is self.mode:
            return None
        old, self.mode = self.mode, mode
        self.changes.append((time.monotonic(), old, mode))
        return old


class LatencyWindow:
    """How long the daemon takes from a read to the solution it yields: each IMU sample's
    host read time to the moment its solution has been handed to the publisher, collected
    between two status messages (``status.latency``, docs/protocol.md).

    This is the daemon's own share of the latency an integrator sees; the time a datagram waits
    in the socket before the read, and the subscriber's side, are outside it.
    """

    __slots__ = ("_ns",)

    def __init__(self) -> None:
        self._ns: list[int] = []

    def add(self, ns: int) -> None:
        self._ns.append(ns)

    def take(self) -> dict:
        """``n``, ``p50_ms``, ``p99_ms`` and ``max_ms`` since the last call (nearest-rank
        percentiles; None without samples); then starts a new window."""
        ns, self._ns = sorted(self._ns), []
        n = len(ns)
        if not n:
            return {"n": 0, "p50_ms": None, "p99_ms": None, "max_ms": None}
        rank = lambda q: ns[max(0, -(-n * q // 100) - 1)]  # ceil(n q / 100) - 1, in integers
        return {"n": n, "p50_ms": rank(50) / 1e6, "p99_ms": rank(99) / 1e6, "max_ms": ns[-1] / 1e6}
