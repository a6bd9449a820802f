"""A serial IMU's sample clock fitted to host arrival times (``sample_clock_config``).

Synthetic arrivals, no real time: a 100 Hz sensor whose frames reach the host one wire time
(the configured latency) after their sample instant, plus a one-sided wake-up delay, since a
frame can arrive late but never early. The cases are those the serial IMU demo test
(tests/service/test_demo_serial_imu.py) met on a loaded 2-vCPU host.
"""

from __future__ import annotations

import random

from surveynav.timesync import (NS_PER_S, ClockModel, DeviceStamper, SyncState, TickCounter,
                                sample_clock_config)

PERIOD_NS = 10_000_000  # 100 Hz
LATENCY_NS = 390_000  # the frame's wire time, the configured latency_s
DEVICE0_NS = 40 * NS_PER_S  # device ticks of the first sample
HOST0_NS = 1_000 * NS_PER_S  # host ns of the first sample instant


def _device_clock() -> ClockModel:
    return ClockModel(sample_clock_config(100.0), name="imu")


def _arrivals(n: int, seed: int, late: dict[int, int], stall: tuple[int, int] | None = None):
    """(device ticks, arrival ns, observed) of samples 0..n-1: a 20 us mean exponential wake-up
    delay, ``late`` = {index: extra delay ns}, and ``stall = (first, count)``: those frames wait
    for one read with the frame after them, of which only the read's last frame is observed
    (Stamping feeds only a read's last record to the fit)."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        arrival = HOST0_NS + i * PERIOD_NS + LATENCY_NS + round(rng.expovariate(1 / 20_000))
        arrival += late.get(i, 0)
        out.append([DEVICE0_NS + i * PERIOD_NS, arrival, True])
    if stall is not None:
        first, count = stall
        read_at = out[first + count][1]
        for row in out[first:first + count]:
            row[1], row[2] = read_at, False
    return out


def _stamp_errors(model: ClockModel, arrivals) -> list[int]:
    """Each sample's stamp minus its true (host) instant, ns, stamped when it arrives."""
    stamper = DeviceStamper(model, latency_ns=LATENCY_NS)
    errors = []
    for i, (ticks, arrival, observed) in enumerate(arrivals):
        if observed:
            stamper.observe_arrival(ticks, arrival)
        errors.append(stamper.stamp(ticks).gps_ns - (HOST0_NS + i * PERIOD_NS))
    return errors


def test_late_first_arrivals_do_not_lock_the_fit_out():
    """A demo run that failed: the daemon's first reads came 3.6, 1.8 and 0.8 ms late (start-up
    work on the loop). A least-squares fit seeded with them saw every on-time arrival after
    them as 3.6 ms early, beyond its locking bound (200 us plus 1000 ppm of drift): rejected
    until one crept in as the bound grew, each new two-point line as wrong, and a second of
    rejects restarted it, for seconds on end. An arrival can only be late: the on-time ones
    must be believed at once. (The late samples' own stamps cannot be better than their
    arrivals, nothing earlier being known.)"""
    model = _device_clock()
    errors = _stamp_errors(model, _arrivals(300, seed=4, late={0: 3_600_000, 1: 1_800_000,
                                                               2: 800_000}))
    assert max(abs(e) for e in errors[3:]) < 200_000, max(errors[3:], key=abs)
    assert model.stats.restarts == 0 and model.state is SyncState.LOCKED


def test_a_stall_while_locking_after_a_late_arrival_neither_restarts_nor_mis_stamps():
    """The other failure: the second arrival after the fit (re)started came 150 us later than
    the first, and a least-squares line through two points 10 ms apart had a slope of 1.5 %,
    fifteen times the worst crystal; every later on-time arrival looked early beyond the
    locking bound, for a whole second (max_consecutive_rejects), while the stamps ran away
    along that line by 15 ms. Then 15 frames waited out a 150 ms loop stall and arrived in one
    read whose last frame, the only one observed, was 4 ms late."""
    late = {1: 150_000, 65: 4_000_000}
    model = _device_clock()
    errors = _stamp_errors(model, _arrivals(400, seed=4, late=late, stall=(50, 15)))
    assert max(abs(e) for e in errors) < 200_000, max(errors, key=abs)
    assert model.stats.restarts == 0 and model.state is SyncState.LOCKED


def test_stalled_arrivals_after_locking_leave_the_fit_where_it_was():
    """Once locked, late arrivals of any size (up to max_residual_ns) sit above the fitted
    line and do not move it: every sample of the run keeps its time to the wake-up delay."""
    late = {i: 3_000_000 + 100_000 * (i % 7) for i in range(300, 600, 3)}  # a loaded host
    model = _device_clock()
    errors = _stamp_errors(model, _arrivals(900, seed=2, late=late, stall=(700, 15)))
    assert max(abs(e) for e in errors) < 200_000, max(errors, key=abs)
    assert model.stats.restarts == 0


def test_wraps_of_a_7_bit_sequence_counted_from_elapsed_time():
    """A KVH frame carries a 7-bit sequence: 1.28 s at 100 Hz. After frames stop for longer
    than that (a USB adapter reset, a line dropout), the shortest step is short by whole
    counter periods; the elapsed host time says how many."""
    counter = TickCounter(7, PERIOD_NS)
    assert counter.unwrap(120) == 120 * PERIOD_NS
    # 150 frames (1.5 s) lost: sequence 120 -> 14, which the shortest step reads as 22 frames.
    assert counter.unwrap((120 + 150) % 128, elapsed_ns=150 * PERIOD_NS + 300_000) == 270 * PERIOD_NS
    # Ordinary steps, with arrival jitter well under half a counter period.
    assert counter.unwrap(15, elapsed_ns=PERIOD_NS - 400_000) == 271 * PERIOD_NS
    assert counter.unwrap(17, elapsed_ns=2 * PERIOD_NS + 5_000_000) == 273 * PERIOD_NS
    # Frames that waited in a buffer: host time runs short (the step stands) or long.
    assert counter.unwrap(40, elapsed_ns=0) == 296 * PERIOD_NS
    assert counter.unwrap(41, elapsed_ns=PERIOD_NS + 900_000_000) == 297 * PERIOD_NS
    # A dropout seen 100 ms short (drift over a long gap, a late previous frame): still 1 wrap.
    assert counter.unwrap(41 + 22, elapsed_ns=150 * PERIOD_NS - 100_000_000) == 447 * PERIOD_NS
