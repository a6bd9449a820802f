"""Run the navigation engine over a whole data set, offline (what `surveynav process` does).

Samples are fed in time order, each measurement before the IMU sample whose time reaches it
(docs/interfaces.md: measurements first on ties). GNSS fixes inside ``gnss_outages`` (s from the
first IMU sample) are removed; ``ins_vms_windows`` (same time origin) force the INS/VMS mode through
the engine's own option while the fixes keep flowing, as in the paper's experiment.
"""

from __future__ import annotations

import contextlib
import gc
import math
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .types import InnovationStats, Solution, Strategy

if TYPE_CHECKING:  # pragma: no cover
    from .dataset import Dataset

PROGRESS_CHUNK = 2000  # IMU samples between progress-bar updates (tqdm costs ~1 us per update)


@dataclass(frozen=True, slots=True)
class RunResult:
    """What one pass of the engine over a data set gave."""

    solutions: list[Solution]
    stats: InnovationStats
    imu_samples: int
    duration_s: float  # s, last minus first IMU time
    t0: float  # GPS s of the first IMU sample
    engine_s: float  # s of wall time spent inside the engine loop
    strategy: Strategy
    history: list | None = None  # the engine's FilterStep records, when record_history was set


@contextlib.contextmanager
def collector_paused():
    """The garbage collector off for a block that makes no reference cycles (the engine, the
    feeds, the replay's parsers: tests/test_livefeed.py, tests/service/test_replay_rotation.py),
    whose objects then go to the oldest generation in one step.

    Its passes during the block found nothing (5 % of a replay); the first one after it would
    walk everything the block made (30k Solutions per 300 s, ~25 ms), so freeze + unfreeze
    moves it all out of the young generation instead, unwalked. Left alone if the caller
    turned the collector off itself; with objects frozen by the caller (the daemon's start-up)
    the block's objects stay young, for unfreeze would thaw the caller's too."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        if not gc.get_freeze_count():
            gc.freeze()  # every tracked object to the permanent generation, young count reset
            gc.unfreeze()  # and from there into the oldest generation
        gc.enable()


def _in_windows(t: float, windows) -> bool:
    return any(a <= t < b for a, b in windows)


def run_engine(dataset: "Dataset", strategy: Strategy = Strategy.PROPOSED, *,
               gnss_outages: tuple[tuple[float, float], ...] = (), use_odometer: bool = True,
               ins_vms_windows: tuple[tuple[float, float], ...] = (), progress: bool | None = None,
               **config_overrides) -> RunResult:
    """Process ``dataset`` with the engine; returns every solution.

    Parameters
    ----------
    dataset : a loaded data set.
    strategy : Kumagai 2002 ``proposed`` or ``previous``.
    gnss_outages : windows (s from the first IMU sample) whose GNSS fixes are dropped.
    use_odometer : False ignores the wheel/odometer data (``--no-odometer``).
    ins_vms_windows : windows (s from the first IMU sample) with the mode forced to INS/VMS.
    progress : show a tqdm bar on stderr (None: only when stderr is a terminal).
    config_overrides : further :class:`~surveynav.nav.engine.EngineConfig` fields.
    """
    from .nav.engine import Engine
    imu = dataset.imu
    t0 = imu[0].t
    windows = tuple((t0 + a, t0 + b) for a, b in ins_vms_windows)
    overrides = dict(config_overrides)
    if windows:
        overrides["ins_vms_windows"] = windows
    if not use_odometer:
        overrides["use_vms"] = False
    engine = Engine(dataset.engine_config(**overrides), strategy)
    arrivals = getattr(dataset, "arrivals", None)  # a daemon's log: fed as the daemon fed it
    t_init = -math.inf
    start = 0  # the first IMU sample fed (after a given initial state's t)
    if arrivals is None:
        init = dataset.config.initial
        if init is not None:
            engine.initialize(init.t, init.lat, init.lon, init.h, init.vel_ned, init.roll,
                              init.pitch, init.heading)
            t_init = init.t
            while start < len(imu) and imu[start].t <= init.t:
                start += 1
        # Started from a given state at t_init: what was measured before it is history, as live
        # (the daemon refuses it as late); fed, it would be extrapolated over seconds, rejected
        # by the gate and counted, or worse accepted.
        gnss = [f for f in dataset.gnss if f.t > t_init and not _in_windows(f.t - t0, gnss_outages)]
        wheel = [w for w in dataset.wheel or [] if w.t > t_init] if use_odometer else []
        odo = [o for o in dataset.odometer or [] if o.t > t_init] if use_odometer else []
    began = time.perf_counter()
    with collector_paused():
        if arrivals is not None:
            solutions = _arrival_loop(engine, dataset, arrivals, t0, gnss_outages, use_odometer)
        else:
            solutions = _loop(engine, imu, start, gnss, wheel, odo, progress)
    return RunResult(solutions=solutions, stats=engine.stats, imu_samples=len(imu) - start,
                     # the span processed: from a given initial state's t, if there is one
                     duration_s=imu[-1].t - max(t0, t_init), t0=t0,
                     engine_s=time.perf_counter() - began,
                     strategy=strategy, history=engine.history)


def feed_in_time_order(engine, imu, gnss=(), wheel=(), odometer=(), *, start: int = 0,
                       on_progress=None) -> list[Solution]:
    """Feed sorted streams to ``engine`` merged by time; return the solutions (none while aligning).

    The merge rule of docs/interfaces.md: a measurement goes in before the IMU sample whose time
    reaches it, so on equal times measurements come first. ``imu[start:]`` is fed;
    ``on_progress(n)`` is called every PROGRESS_CHUNK IMU samples.
    """
    ig = iw = io = 0
    ng, nw, no = len(gnss), len(wheel), len(odometer)
    add_imu, add_gnss, add_wheel, add_odo = engine.add_imu, engine.add_gnss, engine.add_wheel, engine.add_odometer
    out: list[Solution] = []
    append = out.append
    for k in range(start, len(imu)):
        s = imu[k]
        t = s.t
        while ig < ng and gnss[ig].t <= t:
            add_gnss(gnss[ig])
            ig += 1
        while iw < nw and wheel[iw].t <= t:
            add_wheel(wheel[iw])
            iw += 1
        while io < no and odometer[io].t <= t:
            add_odo(odometer[io])
            io += 1
        sol = add_imu(s)
        if sol is not None:
            append(sol)
        if on_progress is not None and (k - start) % PROGRESS_CHUNK == PROGRESS_CHUNK - 1:
            on_progress(PROGRESS_CHUNK)
    return out


def _arrival_loop(engine, dataset, arrivals, t0, gnss_outages, use_odometer) -> list[Solution]:
    from .livefeed import Kind, LiveFeed, feed_in_arrival_order

    keep = arrivals
    if gnss_outages or not use_odometer:
        keep = [(k, r) for k, r in arrivals
                if k is None or (k is Kind.GNSS and not _in_windows(r.t - t0, gnss_outages))
                or (k is not Kind.GNSS and use_odometer)]
    init = dataset.config.initial
    initial = None if init is None else (init.lat, init.lon, init.h, init.vel_ned, init.roll,
                                         init.pitch, init.heading)
    feed = LiveFeed(engine, dataset.feed_window_s, dataset.feed_checkpoint_s)
    return feed_in_arrival_order(feed, keep, initial)


def _loop(engine, imu, start, gnss, wheel, odo, progress) -> list[Solution]:
    """:func:`feed_in_time_order` with a tqdm bar on stderr."""
    from tqdm import tqdm
    bar = tqdm(total=len(imu) - start, unit="imu", file=sys.stderr, mininterval=0.5,
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    out = feed_in_time_order(engine, imu, gnss, wheel, odo, start=start, on_progress=bar.update)
    bar.update((len(imu) - start) - bar.n)
    bar.close()
    return out
