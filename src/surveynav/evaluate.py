"""Errors of a navigation solution against a reference trajectory, and the figures of `process`.

Errors are solution minus truth in local north/east/down metres at the solution epochs (truth
interpolated in time with its velocities, :func:`truth_at`; both are at the IMU rate in simulated
data sets). Only the *moving
part* counts: epochs from ``motion_start_t`` on (the end of the static alignment; when not given,
the first truth epoch with a speed above :data:`MOVING_SPEED_M_S`). Figures:

``horizontal_rms_m``  sqrt(mean(dn^2 + de^2))
``vertical_rms_m``    sqrt(mean(dd^2))
``cep50_m``           median of the horizontal error (circular error probable, 50 %)
``outages``           per GNSS outage window [start_s, end_s) (s from the first IMU sample): the
                      maximum horizontal error inside the window
``outage_max_horizontal_rms_m``  the KF-GINS / OB-GINS evaluation metric (i2Nav, Wuhan University:
                      GNSS outages simulated on an otherwise good data set, error judged by the
                      largest drift inside each outage): sqrt(mean_i(max_i^2)), the RMS over the
                      outages of their maximum horizontal errors; 0.0 without outages (no maxima).
``outage_max_error_growth_m``  rms over the windows of the largest growth of the horizontal error
                      vector over its value at the last epoch before the window (per window:
                      ``error_growth_m``); None without windows.
``outage_max_chord_departure_m``  rms over the windows of the largest departure of the horizontal
                      error vector from the straight line (in time) between its mean over the
                      :data:`ANCHOR_S` before the window and its mean over :data:`ANCHOR_S` from
                      :data:`SETTLE_S` after the window ends, once DGPS is back (per window:
                      ``chord_departure_m``, None where an anchor is missing or overlaps another
                      window); None without such windows.
``outage_max_drift_m``  rms over the windows of the smaller of the two per window (per window:
                      ``drift_m``, the growth alone where the chord has no anchor); None without
                      windows.
``unaided_spans``     the spans the solution was not DGPS-aided after the alignment, whatever the
                      cause (a gap in the data, fixes the gates or the quality check refused, or a
                      requested window), from the solutions' own modes: ``start_s`` (s from the
                      first IMU sample, its first epoch in a non-DGPS mode), ``end_s`` (the next
                      DGPS-aided epoch, or the last solution), ``duration_s`` and ``modes``.

Why three drift figures (docs/outputs.md, "Outage drift"): the DGPS error is time-correlated and
neither filter models it, so the solution's error at either end of an outage is the DGPS error
there. ``error_growth`` counts the change of that error between the two ends as drift for a
smoother (which must join both ends); ``chord_departure`` removes it for a smoother, and for a
forward filter, whose error inside the window still carries the start's DGPS error, it keeps the
drift and adds the part of that change that the line has reached by then. ``drift`` judges each
estimator by the reference that favours it (the same rule for both): a forward filter by its
growth, which is its drift, a smoother by its chord.
"""

from __future__ import annotations

import math

import numpy as np

from .sim.drive import Truth
from .sim.trajectory import radii_np
from .solution_io import SolutionArrays, to_arrays
from .types import NavMode, Solution

MOVING_SPEED_M_S = 0.5  # a vehicle moving slower than this is taken as standing
# After an outage the forward filter's position needs a few DGPS fixes to come back (its P grew,
# so the first fixes have a large gain). 10 s is enough: on the paper drive (seeds 1-3, 60 s
# free-inertial outages, 4-11 m of drift) the forward chord figure with the anchor 10 s or 30 s
# after the end agrees within 3 %, so none of the drift is left in the anchor; longer would let
# the DGPS error move further from the straight line
SETTLE_S = 10.0
# Each anchor is a mean over this span (ten 1 Hz fixes), so that it is not one fix's white noise
ANCHOR_S = 10.0


def motion_start(truth: Truth) -> float:
    """GPS s of the first truth epoch faster than MOVING_SPEED_M_S (end of the truth if never)."""
    speed = np.linalg.norm(truth.vel_ned, axis=1)
    idx = np.flatnonzero(speed > MOVING_SPEED_M_S)
    return float(truth.t[idx[0]]) if idx.size else float(truth.t[-1])


def truth_at(truth: Truth, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Truth position (lat, lon rad, h m) at times ``t`` inside its span.

    Cubic Hermite interpolation with the truth's NED velocities, so that a truth sampled at 1 Hz
    still gives centimetres in a 40 m curve (linear interpolation would cut the chord: 0.3 m).
    At the truth's own epochs it returns the truth exactly.
    """
    n = truth.t.size
    if n == 1:
        return truth.lat[:1].repeat(t.size), truth.lon[:1].repeat(t.size), truth.h[:1].repeat(t.size)
    i = np.clip(np.searchsorted(truth.t, t, side="right") - 1, 0, n - 2)
    dt = truth.t[i + 1] - truth.t[i]
    s = (t - truth.t[i]) / dt
    if np.any(truth.vel_ned):
        h10, h01, h11 = s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    else:  # a reference without velocities: linear interpolation
        h10, h01, h11 = np.zeros_like(s), s, np.zeros_like(s)
    lat0, h0 = truth.lat[i], truth.h[i]
    r_n, r_e = radii_np(lat0)
    rn, re = r_n + h0, (r_e + h0) * np.cos(lat0)
    v0, v1 = truth.vel_ned[i], truth.vel_ned[i + 1]
    north = h10 * dt * v0[:, 0] + h01 * (truth.lat[i + 1] - lat0) * rn + h11 * dt * v1[:, 0]
    east = h10 * dt * v0[:, 1] + h01 * (truth.lon[i + 1] - truth.lon[i]) * re + h11 * dt * v1[:, 1]
    down = h10 * dt * v0[:, 2] - h01 * (truth.h[i + 1] - h0) + h11 * dt * v1[:, 2]
    return lat0 + north / rn, truth.lon[i] + east / re, h0 - down


def errors_ned(sol: SolutionArrays, truth: Truth) -> tuple[np.ndarray, np.ndarray]:
    """Solution-minus-truth NED errors (K, 3) m at the solution epochs inside the truth's span.

    Returns ``(mask, err)``: ``mask`` (N,) selects the solutions that have truth; ``err`` is (K, 3).
    The metric conversion uses the radii of curvature at the truth point (exact to 1e-6 relative
    for errors of metres).
    """
    mask = (sol.t >= truth.t[0]) & (sol.t <= truth.t[-1])
    lat, lon, h = truth_at(truth, sol.t[mask])
    r_n, r_e = radii_np(lat)
    dn = (sol.lat[mask] - lat) * (r_n + h)
    de = (sol.lon[mask] - lon) * (r_e + h) * np.cos(lat)
    dd = -(sol.h[mask] - h)
    return mask, np.stack([dn, de, dd], axis=1)


def _rms(x: np.ndarray) -> float | None:
    return float(math.sqrt(np.mean(x))) if x.size else None


def horizontal_stats(err: np.ndarray) -> dict:
    """rms, vertical rms and CEP50 of NED errors (K, 3); None values when empty."""
    hor2 = err[:, 0] ** 2 + err[:, 1] ** 2
    return {"horizontal_rms_m": _rms(hor2), "vertical_rms_m": _rms(err[:, 2] ** 2),
            "cep50_m": float(np.median(np.sqrt(hor2))) if hor2.size else None}


def evaluate(solutions: list[Solution] | SolutionArrays, truth: Truth, *,
             outages: tuple[tuple[float, float], ...] = (), motion_start_t: float | None = None,
             t0: float | None = None) -> dict:
    """The accuracy figures of `surveynav process` (keys in the module docstring).

    Parameters
    ----------
    solutions : the engine's solutions (or their arrays).
    truth : reference trajectory.
    outages : GNSS outage windows, s from ``t0``.
    motion_start_t : GPS s where the moving part starts (None: from the truth's speed).
    t0 : GPS s the outage windows count from (None: the first truth epoch).
    """
    sol = solutions if isinstance(solutions, SolutionArrays) else to_arrays(list(solutions))
    start = motion_start(truth) if motion_start_t is None else motion_start_t
    t0 = float(truth.t[0]) if t0 is None else t0
    mask, err = errors_ned(sol, truth)
    t = sol.t[mask]
    moving = t >= start
    out = horizontal_stats(err[moving])
    out["evaluated_epochs"] = int(moving.sum())
    out["motion_start_t"] = start
    hor = np.hypot(err[:, 0], err[:, 1])
    rows = []
    for a, b in outages:
        inside = (t >= t0 + a) & (t < t0 + b)
        worst = float(hor[inside].max()) if inside.any() else None
        rows.append({"start_s": float(a), "end_s": float(b), "max_horizontal_error_m": worst})
    out["outages"] = rows
    maxima = np.array([r["max_horizontal_error_m"] for r in rows if r["max_horizontal_error_m"] is not None])
    out["outage_max_horizontal_rms_m"] = _rms(maxima ** 2) if rows else 0.0
    out.update(outage_drift(t, err, rows, t0))
    return out


def run_figures(result, solutions: list[Solution], truth: Truth | None, *,
                windows: tuple[tuple[float, float], ...], motion_start_t: float | None,
                t0: float, wall_s: float) -> dict:
    """The figures of a run under the JSON keys of `surveynav process` (README), one builder for
    `process` and `smooth` (whose smoothed solutions keep the forward run's modes and counts).

    ``result`` is the forward :class:`surveynav.runner.RunResult` (None for a solution CSV: no
    sample counts, innovations or engine time); accuracy keys are None without ``truth``.
    """
    duration = result.duration_s if result is not None else (
        solutions[-1].t - solutions[0].t if solutions else 0.0)
    out = {"imu_samples": result.imu_samples if result is not None else 0,
           "solutions": len(solutions), "duration_s": duration, "wall_s": wall_s,
           "engine_s": result.engine_s if result is not None else None,
           "realtime_factor": duration / wall_s if wall_s > 0 else None,
           "horizontal_rms_m": None, "vertical_rms_m": None, "cep50_m": None,
           "outages": [{"start_s": a, "end_s": b, "max_horizontal_error_m": None,
                        "error_growth_m": None, "chord_departure_m": None, "drift_m": None}
                       for a, b in windows],
           "outage_max_horizontal_rms_m": None, "outage_max_error_growth_m": None,
           "outage_max_chord_departure_m": None, "outage_max_drift_m": None}
    if truth is not None and solutions:
        out.update(evaluate(solutions, truth, outages=windows, motion_start_t=motion_start_t,
                            t0=t0))
    modes = [sol.mode.value for sol in solutions]
    out["mode_fraction"] = ({m: modes.count(m) / len(modes) for m in sorted(set(modes))}
                            if modes else {})
    out["unaided_spans"] = unaided_spans(solutions, t0)
    st = result.stats if result is not None else None
    out["innovations"] = ({"gnss_accepted": st.gnss_accepted, "gnss_rejected": st.gnss_rejected,
                           "vms_accepted": st.vms_accepted, "vms_rejected": st.vms_rejected}
                          if st is not None else None)
    return out


def unaided_spans(solutions, t0: float) -> list[dict]:
    """Spans of ``solutions`` (anything with ``.t`` GPS s and ``.mode``) in a mode other than
    DGPS/INS once aligned: [{start_s, end_s, duration_s, modes}], times in s from ``t0``."""
    spans: list[dict] = []
    open_: dict | None = None
    for sol in solutions:
        mode = sol.mode
        if mode is NavMode.ALIGNING:
            continue
        if mode is NavMode.DGPS_INS:
            if open_ is not None:
                open_["end_s"] = sol.t - t0
                spans.append(open_)
                open_ = None
            continue
        if open_ is None:
            open_ = {"start_s": sol.t - t0, "end_s": None, "modes": set()}
        open_["modes"].add(mode.value)
        open_["end_s"] = sol.t - t0
    if open_ is not None:
        spans.append(open_)
    return [{"start_s": sp["start_s"], "end_s": sp["end_s"],
             "duration_s": sp["end_s"] - sp["start_s"], "modes": sorted(sp["modes"])}
            for sp in spans]


def window_warnings(windows, solutions, t0: float) -> list[str]:
    """What is wrong with requested windows ((start, end) s from ``t0``) against the navigating
    (not ALIGNING) span of ``solutions``: one message per window not wholly inside it."""
    nav = [sol.t - t0 for sol in solutions if sol.mode is not NavMode.ALIGNING]
    out = []
    for a, b in windows:
        name = f"window {a:g}:{b:g} s"
        if not nav:
            out.append(f"{name}: there is no navigating solution at all")
        elif b <= nav[0]:
            out.append(f"{name} ends before the navigation starts (at {nav[0]:.1f} s from the "
                       f"first IMU sample, after the alignment): it has no figures")
        elif a > nav[-1]:
            out.append(f"{name} starts after the last solution (at {nav[-1]:.1f} s from the "
                       f"first IMU sample): it has no figures")
        else:
            cut = ([f"starts before the navigation does (at {nav[0]:.1f} s, after the "
                    f"alignment)"] if a < nav[0] else []) + (
                [f"ends after the last solution (at {nav[-1]:.1f} s)"] if b > nav[-1] else [])
            if cut:
                out.append(f"{name} {' and '.join(cut)}: its figures cover the part inside")
    return out


def truth_warnings(truth, solutions, figures: dict) -> list[str]:
    """Why a run given a truth has no accuracy figures (``figures["evaluated_epochs"]`` 0):
    the truth's time span misses the solutions' (another run's truth, or times on another
    base), or it covers none of the moving part. [] when figures were computed, or no truth."""
    if truth is None or not solutions or figures.get("evaluated_epochs"):
        return []
    t = np.asarray(truth.t, dtype=float)  # never empty: read_truth refuses an empty file
    a, b = solutions[0].t, solutions[-1].t
    if t[-1] < a or t[0] > b:
        return [f"the truth (GPS s {t[0]:.3f} to {t[-1]:.3f}) does not overlap the solutions "
                f"({a:.3f} to {b:.3f}) in time: no accuracy figures (another run's truth, or "
                "its times on another base?)"]
    return [f"the truth overlaps the solutions only before the vehicle moves (motion from GPS s "
            f"{figures.get('motion_start_t', float('nan')):.3f}): no accuracy figures"]


def _rms_of(values: list) -> float | None:
    kept = np.array([v for v in values if v is not None], dtype=float)
    return _rms(kept ** 2) if kept.size else None


def outage_drift(t: np.ndarray, err: np.ndarray, rows: list[dict], t0: float) -> dict:
    """Add ``error_growth_m``, ``chord_departure_m`` and ``drift_m`` to each outage row (in
    place) and return their rms over the windows (keys in the module docstring).

    Parameters
    ----------
    t : (K,) GPS s of the evaluated epochs, increasing.
    err : (K, 3) NED errors at ``t`` (m).
    rows : the ``outages`` rows, ``start_s``/``end_s`` in s from ``t0``.
    """
    windows = [(t0 + r["start_s"], t0 + r["end_s"]) for r in rows]
    hor = err[:, :2]
    for row, (a, b) in zip(rows, windows):
        inside = np.flatnonzero((t >= a) & (t < b))
        row["error_growth_m"] = row["chord_departure_m"] = row["drift_m"] = None
        if inside.size == 0:
            continue
        start = hor[max(inside[0] - 1, 0)]
        row["error_growth_m"] = row["drift_m"] = float(
            np.max(np.linalg.norm(hor[inside] - start, axis=1)))
        before = _anchor(t, hor, a - ANCHOR_S, a, windows)
        after = _anchor(t, hor, b + SETTLE_S, b + SETTLE_S + ANCHOR_S, windows)
        if before is None or after is None:
            continue
        (ta, ea), (tb, eb) = before, after
        line = ea + ((t[inside] - ta) / (tb - ta))[:, None] * (eb - ea)
        row["chord_departure_m"] = float(np.max(np.linalg.norm(hor[inside] - line, axis=1)))
        row["drift_m"] = min(row["error_growth_m"], row["chord_departure_m"])
    return {key: _rms_of([r[per] for r in rows]) for key, per in (
        ("outage_max_error_growth_m", "error_growth_m"),
        ("outage_max_chord_departure_m", "chord_departure_m"),
        ("outage_max_drift_m", "drift_m"))}


def _anchor(t: np.ndarray, hor: np.ndarray, lo: float, hi: float, windows) -> tuple | None:
    """Mean time and mean horizontal error over [lo, hi); None if the span has no epoch, is cut
    by the end of the record, or overlaps an outage window (the error there is not DGPS-aided)."""
    if any(a < hi and lo < b for a, b in windows):
        return None
    span = (t >= lo) & (t < hi)
    if not span.any() or t[0] > lo or t[-1] < hi - 1.0:
        return None
    return float(t[span].mean()), hor[span].mean(axis=0)
