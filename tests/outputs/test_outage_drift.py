"""The outage drift figures of `process` and `smooth` (evaluate.outage_drift): known error
histories in, known figures out.

Two shapes matter (docs/outputs.md, "Outage drift"): a smoother joins the DGPS errors at both ends
of an outage, so its error ramps from one to the other; a forward filter keeps the start's error,
drifts, and jumps to the new DGPS error when the fixes come back.
"""

import math

import numpy as np
import pytest

from surveynav.evaluate import ANCHOR_S, SETTLE_S, outage_drift

T0 = 1000.0
DT = 0.01  # the IMU-rate solutions
T = T0 + np.arange(0.0, 300.0, DT)


def _rows(*windows):
    return [{"start_s": a, "end_s": b, "max_horizontal_error_m": None} for a, b in windows]


def _err(north, east):
    return np.column_stack([north, east, np.zeros_like(north)])


def test_a_ramp_between_the_anchors_is_not_drift_but_a_bump_is():
    """Smoother-like: the DGPS error goes from (0.5, -0.2) to (-0.4, 0.6) m, linearly in time
    (the chord removes exactly that), plus a 0.3 m bump in the middle of the outage 100-160 s."""
    s = T - T0
    frac = np.clip((s - 80.0) / 110.0, 0.0, 1.0)
    north = 0.5 - 0.9 * frac
    east = -0.2 + 0.8 * frac
    bump = 0.3 * np.exp(-0.5 * ((s - 130.0) / 5.0) ** 2)
    rows = _rows((100.0, 160.0))
    figures = outage_drift(T, _err(north + bump, east), rows, T0)
    assert rows[0]["chord_departure_m"] == pytest.approx(0.3, abs=1e-3)
    # the growth over the start value counts the ramp: about 0.6 m of it by the window's end
    assert rows[0]["error_growth_m"] > 0.6
    assert figures["outage_max_chord_departure_m"] == pytest.approx(rows[0]["chord_departure_m"])
    assert figures["outage_max_error_growth_m"] == pytest.approx(rows[0]["error_growth_m"])
    assert rows[0]["drift_m"] == rows[0]["chord_departure_m"]  # the smaller one


def test_a_forward_filters_drift_is_kept():
    """Forward-like: error (0.5, 0) before, drifting 2 m east by the end of the outage, then the
    DGPS error again. With the same DGPS error at both ends the chord is flat and the drift is
    counted whole; with a different one the drift is still there, give or take that change."""
    s = T - T0
    drift = np.where((s >= 100.0) & (s < 160.0), 2.0 * (s - 100.0) / 60.0, 0.0)
    north = np.full_like(s, 0.5)
    rows = _rows((100.0, 160.0))
    outage_drift(T, _err(north, drift), rows, T0)
    assert rows[0]["chord_departure_m"] == pytest.approx(2.0, abs=1e-3)
    assert rows[0]["error_growth_m"] == pytest.approx(2.0, abs=1e-3)
    # the DGPS error after the outage is 0.7 m further north
    north_after = np.where(s >= 160.0, 1.2, 0.5)
    outage_drift(T, _err(north_after, drift), rows, T0)
    change = 0.7
    assert rows[0]["error_growth_m"] == pytest.approx(2.0, abs=1e-3)
    assert 2.0 <= rows[0]["chord_departure_m"] <= math.hypot(2.0, change) + 1e-3
    assert rows[0]["drift_m"] == pytest.approx(2.0, abs=1e-3)  # the drift, not the change


def test_anchors_need_dgps_on_both_sides():
    """A window whose settled anchor would fall in the next window, or past the end of the
    record, has no chord figure; the rms is over the windows that have one."""
    s = T - T0
    east = np.where(s >= 50.0, 0.01 * (s - 50.0), 0.0)
    gap = SETTLE_S + ANCHOR_S - 5.0  # the next window starts before the anchor span ends
    rows = _rows((50.0, 80.0), (80.0 + gap, 120.0), (200.0, 290.0))
    figures = outage_drift(T, _err(np.zeros_like(s), east), rows, T0)
    assert rows[0]["chord_departure_m"] is None
    assert rows[1]["chord_departure_m"] is not None
    assert rows[2]["chord_departure_m"] is None  # the record ends 10 s after it
    assert all(r["error_growth_m"] is not None for r in rows)
    assert figures["outage_max_chord_departure_m"] == pytest.approx(rows[1]["chord_departure_m"])
    assert rows[0]["drift_m"] == rows[0]["error_growth_m"]  # growth alone without a chord
    assert outage_drift(T, _err(np.zeros_like(s), east), [], T0) == {
        "outage_max_error_growth_m": None, "outage_max_chord_departure_m": None,
        "outage_max_drift_m": None}
