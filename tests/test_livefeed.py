"""The live feed: samples in arrival order, each IMU sample stepped at once, late measurements
merged by rewinding to a checkpoint. After all of it the engine must be bit for bit the engine of
the time-ordered offline feed; a measurement behind the window is refused; a replay in the same
order gives the same solutions."""

import gc
import random

import numpy as np
import pytest

from surveynav.dataset import dataset_from_drive
from surveynav.livefeed import Kind, LiveFeed, feed_in_arrival_order
from surveynav.nav.engine import Engine
from surveynav.runner import feed_in_time_order
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario
from surveynav.types import Strategy


@pytest.fixture(scope="module")
def data():
    return dataset_from_drive(simulate(load_scenario("short"), 5, duration_s=150.0))


def _arrivals(ds, gnss_lag_s, wheel_lag_s, rng):
    """Every sample with an arrival time: IMU at once, fixes and wheel ticks late by the lags
    (plus jitter), as a receiver that outputs NMEA after its epoch does; a negative lag: ahead
    of the IMU (an IMU behind a slower link), so waiting in the feed across checkpoints."""
    ev = [(s.t, 1, None, s) for s in ds.imu]
    ev += [(f.t + gnss_lag_s + rng.uniform(0, 0.05), 0, Kind.GNSS, f) for f in ds.gnss]
    ev += [(w.t + wheel_lag_s + rng.uniform(0, 0.004), 0, Kind.WHEEL, w) for w in ds.wheel]
    ev.sort(key=lambda e: (e[0], e[1]))
    return [(k, r) for _, _, k, r in ev]


class RecordingEngine(Engine):
    """The engine, with the order of what it was given as part of its state (so that a rewind
    restores it too): the feed must end with exactly the offline sequence of calls. ``calls``
    chains a hash over (kind, time) of every call: the same value means the same sequence."""

    def __init__(self, config) -> None:
        super().__init__(config)
        self.calls = (0, 0)  # (number of calls, hash chain)

    def _called(self, kind: str, t: float) -> None:
        n, h = self.calls
        self.calls = (n + 1, hash((h, kind, t)))

    def add_gnss(self, f):
        self._called("gnss", f.t)
        super().add_gnss(f)

    def add_wheel(self, w):
        self._called("wheel", w.t)
        super().add_wheel(w)

    def add_imu(self, s):
        self._called("imu", s.t)
        return super().add_imu(s)


def _engine(ds):
    return RecordingEngine(ds.engine_config(record_history=True))


def test_late_measurements_give_the_offline_engine_bit_for_bit(data):
    offline = _engine(data)
    ref = feed_in_time_order(offline, data.imu, data.gnss, data.wheel)
    live = _engine(data)
    feed = LiveFeed(live, horizon_s=0.5, checkpoint_s=0.1)
    # wheel ticks both ahead of the IMU (queued across checkpoints) and behind it (rewinds)
    published = feed_in_arrival_order(feed, _arrivals(data, 0.08, -0.03, random.Random(1)))
    feed2 = LiveFeed(_engine(data), horizon_s=0.5, checkpoint_s=0.1)
    feed_in_arrival_order(feed2, _arrivals(data, 0.08, 0.003, random.Random(1)))
    assert feed2.engine.calls == offline.calls
    assert np.array_equal(feed2.engine._filter.P, offline._filter.P)
    assert feed.counters.rewinds > len(data.gnss) * 0.9  # every fix arrived after its epoch
    assert feed.counters.late == 0 and feed.counters.engine_errors == 0
    assert live.calls == offline.calls
    assert np.array_equal(live._filter.P, offline._filter.P)
    for name in ('t', 'h', '_c', '_p', '_v'):
        assert getattr(live.nav, name) == getattr(offline.nav, name), name
    assert live.stats == offline.stats
    assert len(live.history) == len(offline.history)
    for a, b in zip(live.history, offline.history):
        assert a.t == b.t and np.array_equal(a.p_post, b.p_post)
    # one solution per IMU sample, published when it arrived; the ones computed before a fix
    # arrived are predictions, all others are the offline ones exactly
    assert [s.t for s in published] == [s.t for s in ref]
    same = sum(p == r for p, r in zip(published, ref))
    assert 0.5 * len(ref) < same < len(ref)


def test_a_measurement_behind_the_window_is_refused(data):
    feed = LiveFeed(_engine(data), horizon_s=0.3, checkpoint_s=0.1)
    feed_in_arrival_order(feed, [(None, s) for s in data.imu[:3000]])
    t_now = data.imu[2999].t
    old = next(f for f in reversed(data.gnss) if f.t < t_now - 0.5)
    assert feed.measurement(Kind.GNSS, old) is False
    assert feed.counters.late == 1 and feed.counters.rewinds == 0
    recent = next(f for f in reversed(data.gnss) if f.t < t_now - 0.05)
    if recent.t > t_now - 0.3:
        assert feed.measurement(Kind.GNSS, recent) is True and feed.counters.rewinds == 1


def test_the_same_order_replays_to_the_same_solutions(data):
    arrivals = _arrivals(data, 0.12, 0.0, random.Random(2))
    a = feed_in_arrival_order(LiveFeed(_engine(data), 0.5), arrivals)
    b = feed_in_arrival_order(LiveFeed(_engine(data), 0.5), arrivals)
    assert a == b and len(a) > 1000


def test_a_replay_copies_only_the_checkpoints_it_rewinds_to(data):
    """feed_in_arrival_order plans its checkpoints (just before each late measurement); the
    solutions are those of the daemon's feed, with far fewer copies and less re-fed (the fixes
    are late, the wheel ticks mostly on time: -4 ms lag plus up to 4 ms jitter)."""
    arrivals = _arrivals(data, 0.08, -0.004, random.Random(3))
    full = LiveFeed(_engine(data), 0.5)
    every = []
    for kind, rec in arrivals:  # the daemon's way: every checkpoint copied
        if kind is not None:
            full.measurement(kind, rec)
        else:
            sol = full.imu(rec)
            if sol is not None:
                every.append(sol)
    planned = LiveFeed(_engine(data), 0.5)
    copies = []
    real_copy = planned._copy
    planned._copy = lambda e: copies.append(1) or real_copy(e)
    assert feed_in_arrival_order(planned, arrivals) == every
    p, f = planned.counters, full.counters
    assert (p.rewinds, p.late) == (f.rewinds, f.late) and p.rewinds > 0.9 * len(data.gnss)
    assert p.refed < 0.7 * f.refed
    assert len(copies) == len(planned.plan) <= p.rewinds
    due = (data.imu[-1].t - data.imu[0].t) / 0.1  # checkpoints the daemon copies
    assert len(copies) < 0.3 * due


def test_the_feeds_and_the_engine_make_no_reference_cycles(data):
    """run_engine turns the garbage collector off on this promise (surveynav.runner)."""
    arrivals = _arrivals(data, 0.08, -0.004, random.Random(4))
    Engine(data.engine_config())  # the first engine imports what it needs
    was_on = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        feed_in_arrival_order(LiveFeed(Engine(data.engine_config()), 0.5), arrivals)
        feed_in_time_order(Engine(data.engine_config(), Strategy.PREVIOUS), data.imu, data.gnss,
                           data.wheel)
        assert gc.collect() == 0
    finally:
        if was_on:
            gc.enable()


def test_a_checkpoint_outlives_changes_to_the_engines_restored_from_it(data):
    """Arrays are kept as copies beside a checkpoint's pickle and copied again at each restore;
    the frozen records are kept as they are."""
    feed = LiveFeed(Engine(data.engine_config()), 0.5)
    feed_in_arrival_order(feed, _arrivals(data, 0.08, 0.0, random.Random(5))[:12000])
    cp = feed._checkpoints[-1]
    feed._restore(cp)
    engine = feed.engine
    p0, sensors0, fix = engine._filter.P.copy(), list(engine._sensors), engine._last_fix
    engine._filter.P[:] = 0.0
    engine._sensors[0] = 1.0
    feed._restore(cp)
    assert np.array_equal(engine._filter.P, p0) and engine._sensors == sensors0
    assert fix is not None and engine._last_fix is fix
