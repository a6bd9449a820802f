"""What is decided about a sample when it arrives: accepted, late or a duplicate.

Nothing is held back any more: the engine steps on each IMU sample as it arrives, and a
measurement older than the engine's time is merged in time order by rewinding the engine
(:class:`surveynav.livefeed.LiveFeed`, whose horizon is the reordering window). Here:

* an IMU sample at or before the previous accepted IMU sample is *late* (the engine cannot step
  backwards; the IMU comes from one device, in order, so this is a fault, counted);
* a sample repeating its sensor's previous time stamp is a *duplicate*;
* a measurement older than its sensor's newest sample is counted *out of order* (and still
  accepted: the live feed puts it in its place if it is within the window, or calls it late).

The outcome is logged with each sample (:mod:`.rawlog`), so a replay feeds exactly the accepted
samples in their arrival order.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class Outcome(enum.Enum):
    ACCEPTED = "accepted"
    LATE = "late"  # behind the engine by more than the window (or an IMU sample going back)
    DUPLICATE = "duplicate"  # same sensor and time stamp as its previous sample: dropped


@dataclass(slots=True)
class MergeCounters:
    accepted: int = 0
    late: int = 0
    duplicate: int = 0
    out_of_order: int = 0  # arrived after a sample of the same sensor with a later time


class ArrivalCheck:
    """Per-sensor duplicate and order checks; ``primary`` (the IMU) must advance."""

    def __init__(self, primary: str = "imu") -> None:
        self.primary = primary
        self._last: dict[str, float] = {}  # sensor -> its newest time stamp
        self.counters = MergeCounters()

    def push(self, sensor: str, t: float) -> Outcome:
        """Judge one sample of ``sensor`` at GPS time ``t``."""
        last = self._last.get(sensor, -math.inf)
        if t == last:
            self.counters.duplicate += 1
            return Outcome.DUPLICATE
        if t < last:
            if sensor == self.primary:
                self.counters.late += 1
                return Outcome.LATE
            self.counters.out_of_order += 1
        else:
            self._last[sensor] = t
        self.counters.accepted += 1
        return Outcome.ACCEPTED

    def refused(self) -> None:
        """An accepted measurement turned out to be behind the window: count it late instead."""
        self.counters.accepted -= 1
        self.counters.late += 1
