"""LowerEnvelopeFit against the linear program it solves, by brute force over exact fractions."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from surveynav.timesync.fit import LowerEnvelopeFit


def _best_objective(points, max_slope_ppb):
    """min sum(y - a - b x) over lines under every point (|b| <= bound): the LP's optimum lies
    on two of its constraints, a line through two points or one at a bounding slope."""
    slopes = []
    for i, (xi, yi) in enumerate(points):
        for xj, yj in points[i + 1:]:
            slopes.append(Fraction(yj - yi, xj - xi))
    if max_slope_ppb is not None:
        bound = Fraction(max_slope_ppb, 10**9)
        slopes = [s for s in slopes if abs(s) <= bound] + [bound, -bound]
    if not slopes:
        slopes = [Fraction(0)]
    best = None
    for b in slopes:
        a = min(y - b * x for x, y in points)  # the highest line of slope b under every point
        objective = sum(y - a - b * x for x, y in points)
        best = objective if best is None else min(best, objective)
    return best


@settings(max_examples=100, deadline=None)
@given(steps=st.lists(st.integers(1, 50), min_size=1, max_size=40),
       delays=st.lists(st.integers(0, 5_000), min_size=40, max_size=40),
       slope_ppb=st.integers(-2_000_000, 2_000_000), window=st.integers(2, 25),
       bounded=st.booleans())
def test_the_envelope_solves_the_linear_program(steps, delays, slope_ppb, window, bounded):
    """At every step of a sliding window (the hull kept through adds, drops and rebases)."""
    bound = 1_000_000 if bounded else None
    fit = LowerEnvelopeFit(max_slope_ppb=bound)
    x, points = 10**12, []
    for step, delay in zip(steps, delays):
        x += step * 1_000
        y = 7 * 10**11 + x * slope_ppb // 10**9 + delay
        fit.add(x, y)
        points.append((x, y))
        if len(points) > window:
            fit.drop_oldest()
            points.pop(0)
        residuals = fit.residuals()
        assert min(residuals) >= 0  # under every point
        # optimal: predict() rounds to the ns, so the sum is exact to half a ns per point
        assert abs(sum(residuals) - _best_objective(points, bound)) <= len(points) / 2
        if bounded and len(points) > 1:
            assert abs(fit.slope()) <= 1e-3 * (1 + 1e-12)


def test_a_late_point_moves_nothing_and_an_early_one_takes_over():
    fit = LowerEnvelopeFit()
    for k in range(10):
        fit.add(k * 10_000_000, 500)
    before = [fit.predict(k * 10_000_000) for k in range(12)]
    fit.add(10 * 10_000_000, 500 + 150_000_000)  # a frame that waited out a 150 ms stall
    assert [fit.predict(k * 10_000_000) for k in range(12)] == before
    fit.add(11 * 10_000_000, 400)  # earlier than any: the envelope was 100 ns too late there
    assert fit.predict(11 * 10_000_000) == 400
