"""Feed the engine in arrival order, never waiting, with the state of the time-ordered feed.

The engine wants each measurement added before the IMU sample whose time reaches it (the rule of
:func:`surveynav.runner.feed_in_time_order`). Live, a GNSS fix arrives 50-200 ms after its epoch,
when the IMU samples of that interval have already been integrated and their solutions published.
Holding every IMU sample back until no slower sensor can still deliver something earlier costs
that latency on every published solution; instead :class:`LiveFeed` steps the engine on each IMU
sample at once and, when a measurement turns out to be older than the engine's time, *rewinds*:

* every ``checkpoint_s`` of GPS time (after an IMU sample) it keeps a copy of the engine (pickled,
  its records, enums and arrays kept beside the bytes: ~60 us each way in a replay, half of a
  plain pickle; the config and the history are shared) and of the measurements waiting for
  their IMU sample, and a journal of what it was fed since;
* a measurement at time t <= the engine's time restores the newest checkpoint before t, inserts
  the measurement, and re-feeds the journal from there (checkpoints after it are taken again);
  the re-fed solutions are not returned: they were published already, as predictions;
* checkpoints older than ``horizon_s`` before the newest IMU sample are dropped; a measurement
  older than every checkpoint is *late* and refused.

So after every call the engine is exactly (to the bit) the engine the offline time-ordered feed
of the same accepted samples would have at that point; only the solutions published between a
measurement's time and its arrival were computed without it. The decisions depend on the order
of the calls alone, never on a clock: a replay of a log in its recorded order reproduces the
published solutions exactly (:func:`feed_in_arrival_order`).
"""

from __future__ import annotations

import bisect
import enum
import io
import itertools
import math
import pickle
import weakref
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .types import GnssFix, ImuSample, InnovationStats, OdometerSpeed, Solution, WheelTicks


class Kind(enum.IntEnum):
    """Measurement kinds, in the order they are added before one IMU sample (the offline rule)."""

    GNSS = 0
    WHEEL = 1
    ODOMETER = 2


_IMU = -1  # journal tag of an IMU sample
_SHARED = ("config", "history")  # engine attributes a checkpoint refers to instead of copying
_ADD = {Kind.GNSS: "add_gnss", Kind.WHEEL: "add_wheel", Kind.ODOMETER: "add_odometer"}


def _time(record) -> float:
    return record.t


@dataclass(slots=True)
class FeedCounters:
    rewinds: int = 0  # measurements that sent the engine back to a checkpoint
    refed: int = 0  # IMU samples integrated again after a rewind
    late: int = 0  # measurements older than every checkpoint: refused
    engine_errors: int = 0  # IMU samples the engine raised on (skipped)


@dataclass(slots=True)
class _Checkpoint:
    t: float  # GPS s of the IMU sample just fed
    journal_len: int
    engine: bytes  # the engine pickled (config and history by reference), see LiveFeed._copy
    kept: "_Kept"  # what the pickle refers to instead of holding it
    pending: tuple[list, list, list]
    history_len: int


class LiveFeed:
    """An engine fed in arrival order (see the module docstring).

    Parameters
    ----------
    engine : a :class:`surveynav.nav.engine.Engine` (anything with ``add_imu``, ``add_gnss``,
        ``add_wheel``, ``add_odometer`` and an optional ``history`` list).
    horizon_s : s of GPS time behind the newest IMU sample within which measurements are still
        merged in time order.
    checkpoint_s : s of GPS time between checkpoints (a rewind re-feeds up to this much more).
    plan : IMU times after which to take checkpoints, instead of every ``checkpoint_s``: a replay
        knows where its late measurements will rewind to (:func:`planned_checkpoints`). Which
        checkpoint a rewind restores changes only how much is re-fed, never a result.
    """

    def __init__(self, engine, horizon_s: float, checkpoint_s: float = 0.1,
                 plan: set[float] | None = None) -> None:
        if not (horizon_s > 0.0 and checkpoint_s > 0.0):
            raise ValueError(f"horizon_s and checkpoint_s must be positive, not {horizon_s}, "
                             f"{checkpoint_s}")
        self.engine = engine
        self.horizon_s = horizon_s
        self.checkpoint_s = checkpoint_s
        self.plan = plan
        self.counters = FeedCounters()
        self.last_error: BaseException | None = None
        self.t = -math.inf  # GPS s of the newest IMU sample fed
        self._pending: tuple[list, list, list] = ([], [], [])
        self._journal: list[tuple[int, object]] = []
        self._checkpoints: list[_Checkpoint] = []

    def __len__(self) -> int:
        """Measurements waiting for the IMU sample that reaches them."""
        return sum(len(q) for q in self._pending)

    def start_at(self, t: float) -> None:
        """The engine was initialized at GPS time ``t`` (no IMU sample fed): measurements at or
        before ``t`` are late from now on."""
        self.t = t

    # -- input -------------------------------------------------------------------------------
    def measurement(self, kind: Kind, record) -> bool:
        """Add a fix, wheel ticks or an odometer speed; False if it is late (refused)."""
        if record.t > self.t:
            self._queue(kind, record)
            return True
        cps = self._checkpoints
        i = bisect.bisect_left([c.t for c in cps], record.t) - 1  # newest with c.t < record.t
        if i < 0:
            self.counters.late += 1
            return False
        self._rewind(i, kind, record)
        return True

    def imu(self, sample) -> Solution | None:
        """Step the engine on one IMU sample (after ``self.t``); its Solution, None while the
        engine aligns or if it raised (counted, ``last_error``)."""
        t = sample.t
        self._journal.append((_IMU, sample))
        gnss, wheel, odo = self._pending
        # one test per queue and sample: the usual case (nothing due yet) costs no loop
        if (gnss and gnss[0].t <= t) or (wheel and wheel[0].t <= t) or (odo and odo[0].t <= t):
            self._add_due(t)
        self.t = t
        try:
            sol = self.engine.add_imu(sample)
        except Exception as exc:  # one bad sample must not stop the feed (counted)
            self.counters.engine_errors += 1
            self.last_error = exc
            sol = None
        plan = self.plan
        if (t in plan) if plan is not None else (
                not self._checkpoints or t >= self._checkpoints[-1].t + self.checkpoint_s):
            self._checkpoint(t)
        return sol

    # -- machinery ---------------------------------------------------------------------------
    def _queue(self, kind: Kind, record) -> None:
        queue = self._pending[kind]
        if queue and queue[-1].t > record.t:
            bisect.insort(queue, record, key=_time)
        else:  # where insort puts it (after equal times), without its key calls: the usual case
            queue.append(record)
        self._journal.append((kind, record))

    def _add_due(self, t: float) -> None:
        """Add the queued measurements at or before ``t`` to the engine, kinds in Kind order."""
        engine = self.engine
        for kind, queue in enumerate(self._pending):
            if queue and queue[0].t <= t:
                n = 1
                while n < len(queue) and queue[n].t <= t:
                    n += 1
                add = getattr(engine, _ADD[kind])
                for rec in queue[:n]:
                    add(rec)
                del queue[:n]

    def _checkpoint(self, t: float) -> None:
        cps = self._checkpoints
        cps.append(_Checkpoint(t, len(self._journal), *self._copy(self.engine),
                               tuple(list(q) for q in self._pending), self._history_len()))
        # keep the newest checkpoint at or before the horizon, so that the horizon is covered
        # (a planned one may serve a measurement up to a checkpoint spacing older than that)
        old = t - self.horizon_s - (0.0 if self.plan is None else 2.0 * self.checkpoint_s)
        k = 0
        while k + 1 < len(cps) and cps[k + 1].t <= old:
            k += 1
        if k:
            cut = cps[k].journal_len
            del cps[:k]
            del self._journal[:cut]
            for c in cps:
                c.journal_len -= cut

    def _rewind(self, i: int, kind: Kind, record) -> None:
        self.counters.rewinds += 1
        cp = self._checkpoints[i]
        tail = self._journal[cp.journal_len:]
        del self._journal[cp.journal_len:]
        del self._checkpoints[i + 1:]
        self._restore(cp)
        self._queue(kind, record)
        for tag, item in tail:
            if tag == _IMU:
                self.imu(item)
                self.counters.refed += 1
            else:
                self._queue(tag, item)

    def _copy(self, engine) -> tuple[bytes, "_Kept"]:
        """The engine pickled without its config (frozen) and history (only grows; cut back on
        restore: copying it would cost O(run)), which stay shared; its records, enums and
        arrays beside the bytes (:class:`_EnginePickler`)."""
        own = vars(engine)
        shared = {k: own.pop(k) for k in _SHARED if k in own}
        kept = _Kept()
        buf = io.BytesIO()
        try:
            _EnginePickler(buf, kept).dump(engine)
        finally:
            own.update(shared)
        return buf.getvalue(), kept

    def _restore(self, cp: _Checkpoint) -> None:
        own = vars(self.engine)
        shared = {k: own[k] for k in _SHARED if k in own}
        fresh = pickle.loads(cp.engine)  # the checkpoint stays for a later rewind
        own.clear()
        own.update(vars(fresh))
        own.update(shared)
        hist = shared.get("history")
        if hist is not None:
            del hist[cp.history_len:]
        self._pending = tuple(list(q) for q in cp.pending)
        self.t = cp.t

    def _history_len(self) -> int:
        hist = getattr(self.engine, "history", None)
        return 0 if hist is None else len(hist)


class _Kept(list):
    """What a checkpoint keeps beside its pickle. The pickle can only name it, by ``key``: the
    checkpoint holds the list, ``_KEPT`` finds it (weakly: a dropped checkpoint frees it)."""

    __slots__ = ("key", "__weakref__")

    def __init__(self) -> None:
        super().__init__()
        self.key = next(_kept_keys)
        _KEPT[self.key] = self


_KEPT: "weakref.WeakValueDictionary[int, _Kept]" = weakref.WeakValueDictionary()
_kept_keys = itertools.count()


def _kept(key: int, i: int):
    return _KEPT[key][i]


def _kept_copy(key: int, i: int):
    return _KEPT[key][i].copy()


class _EnginePickler(pickle.Pickler):
    """Pickles an engine with its immutable records and its enums kept as they are (beside the
    bytes, in ``kept``) and its arrays as copies kept there, copied again at each restore:
    pickling them made half of a checkpoint's cost (the frozen records go through Python-level
    ``__getstate__``/``__setstate__``, each array through ``__reduce__`` and ``frombuffer``)."""

    def __init__(self, file, kept: _Kept) -> None:
        super().__init__(file, pickle.HIGHEST_PROTOCOL)
        self.kept = kept

    def reducer_override(self, obj):
        cls = type(obj)
        if cls is np.ndarray and not obj.dtype.hasobject:
            self.kept.append(obj.copy())
            return _kept_copy, (self.kept.key, len(self.kept) - 1)
        if cls in _RECORDS or isinstance(obj, enum.Enum):
            self.kept.append(obj)
            return _kept, (self.kept.key, len(self.kept) - 1)
        return NotImplemented


# frozen records whose fields are all immutable (numbers, tuples, enums, datetimes)
_RECORDS = frozenset({GnssFix, ImuSample, WheelTicks, OdometerSpeed, InnovationStats, Solution})


def planned_checkpoints(arrivals: Sequence[tuple[Kind | None, object]],
                        initial: bool = False) -> set[float]:
    """For a replay: the IMU times to checkpoint after, one per late measurement of
    ``arrivals``: the newest IMU sample before its time, so that its rewind re-feeds only what
    arrived after that (the daemon, not knowing the future, keeps one every 0.1 s)."""
    plan: set[float] = set()
    stepped: list[float] = []
    started = not initial
    for kind, rec in arrivals:
        if kind is None:
            if not started:
                started = True
                stepped.append(rec.t)  # the initial epoch, not a checkpoint (none before it)
                continue
            if not stepped or rec.t > stepped[-1]:
                stepped.append(rec.t)
        elif stepped and rec.t <= stepped[-1]:
            i = bisect.bisect_left(stepped, rec.t) - 1
            if i >= (0 if not initial else 1):
                plan.add(stepped[i])
    return plan


def feed_in_arrival_order(feed: LiveFeed, arrivals: Iterable[tuple[Kind | None, object]],
                          initial: tuple | None = None) -> list[Solution]:
    """Feed ``(kind, record)`` pairs (kind None: an IMU sample) in the given order, as the daemon
    does; the solutions it would have published. ``initial`` ``(lat, lon, h, vel_ned, roll, pitch,
    heading)``: the engine is started from it at the first IMU sample's time instead of aligning.
    Checkpoints are taken only where a later measurement will rewind to (the list is known in
    advance: :func:`planned_checkpoints`); the results are those of the daemon's feed."""
    arrivals = list(arrivals)
    feed.plan = planned_checkpoints(arrivals, initial is not None)
    out: list[Solution] = []
    started = initial is None
    for kind, rec in arrivals:
        if kind is not None:
            feed.measurement(kind, rec)
        elif not started:
            feed.engine.initialize(rec.t, *initial)
            feed.start_at(rec.t)
            started = True
        elif rec.t > feed.t:
            sol = feed.imu(rec)
            if sol is not None:
                out.append(sol)
    return out
