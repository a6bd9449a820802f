"""``surveynav report``: plots a person would rather look at than read, and a one-page summary.

Figures (matplotlib, Agg backend, PNG):

* ``track.png``     the track in metres east/north of its start, coloured by navigation mode;
* ``error.png``     horizontal error against truth (or the filter's 1-sigma when there is no truth)
                    against time, the spans not DGPS-aided shaded (from the modes, whatever
                    the cause) and the requested outage and INS/VMS windows hatched;
* ``sensors.png``   estimated VMS scale factor and boresight, accelerometer and gyro biases
                    against time (with the simulator's true VMS errors when known);
* ``summary.html``  one page: the figures (embedded) and a table of the run's numbers.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Sequence

import numpy as np

from ..errors import DatasetError
from ..nav.earth import radii
from ..types import NavMode, Solution

# How each mode is drawn: colours a colour-blind reader can tell apart (Okabe-Ito).
MODE_STYLE = {
    NavMode.ALIGNING: ("#999999", "aligning"),
    NavMode.DGPS_INS: ("#0072B2", "DGPS/INS"),
    NavMode.INS_VMS: ("#E69F00", "INS/VMS"),
    NavMode.INS_ONLY: ("#D55E00", "INS only"),
    NavMode.DEGRADED: ("#CC79A7", "degraded"),
}
MAX_PLOT_POINTS = 6000  # decimate above this: the eye cannot tell, the PNG stays small


@dataclass(frozen=True)
class ReportInput:
    """What a report is drawn from. Times GPS s; truth arrays as :class:`surveynav.sim.drive.Truth`."""

    solutions: Sequence[Solution]
    truth: object | None = None  # .t, .lat, .lon (rad), .h
    vms_truth: object | None = None  # .t, .scale_factor, .boresight_azimuth, .boresight_pitch
    outages: Sequence[tuple[float, float]] = ()  # GPS s, GNSS removed or forced off
    metrics: dict = field(default_factory=dict)  # the `process` / `smooth` JSON
    title: str = "surveynav run"
    forward: Sequence[Solution] | None = None  # the real-time filter, drawn for comparison
    label: str = "solution"  # what ``solutions`` are (e.g. "RTS smoothed")
    # GPS s of the time axes' zero: the first IMU sample, from which `process` and the
    # --gnss-outages / --ins-vms-windows options count (None: the first solution)
    t0: float | None = None


@dataclass(frozen=True)
class Series:
    """The solutions as arrays (decimated for plotting), time from the report's origin."""

    t0: float  # GPS s of the time axis' zero (ReportInput.t0, or the first solution)
    t: np.ndarray  # s since t0
    north: np.ndarray  # m from the first point
    east: np.ndarray
    modes: list[NavMode]
    sigma_h: np.ndarray  # m, horizontal 1-sigma (root sum of squares of north and east)
    h_error: np.ndarray | None  # m, horizontal error against truth
    sols: list[Solution]  # the decimated solutions themselves


def series(inp: ReportInput, solutions: Sequence[Solution] | None = None) -> Series:
    """Arrays of ``solutions`` (default: the report's own), errors against the report's truth."""
    sols = list(inp.solutions if solutions is None else solutions)
    step = max(1, math.ceil(len(sols) / MAX_PLOT_POINTS))
    sols = sols[::step]
    t = np.array([s.t for s in sols])
    lat = np.array([s.lat for s in sols])
    lon = np.array([s.lon for s in sols])
    r_n, r_e = radii(float(lat[0]))
    north = (lat - lat[0]) * r_n
    east = (lon - lon[0]) * r_e * math.cos(lat[0])
    sigma = np.array([math.hypot(s.sigma_pos_ned[0], s.sigma_pos_ned[1]) for s in sols])
    err = None
    if inp.truth is not None:
        tt = np.asarray(inp.truth.t)
        lat_t = np.interp(t, tt, np.asarray(inp.truth.lat))
        lon_t = np.interp(t, tt, np.asarray(inp.truth.lon))
        err = np.hypot((lat - lat_t) * r_n, (lon - lon_t) * r_e * math.cos(lat[0]))
    t0 = float(t[0]) if inp.t0 is None else float(inp.t0)
    return Series(t0=t0, t=t - t0, north=north, east=east,
                  modes=[s.mode for s in sols], sigma_h=sigma, h_error=err, sols=sols)


def _mode_runs(modes: Sequence[NavMode]) -> list[tuple[int, int, NavMode]]:
    """Runs of equal mode as (first index, last index + 1, mode)."""
    runs, start = [], 0
    for i in range(1, len(modes) + 1):
        if i == len(modes) or modes[i] is not modes[start]:
            runs.append((start, i, modes[start]))
            start = i
    return runs


def plot_track(s: Series, path: Path, title: str) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    seen = set()
    # DGPS/INS underneath: later laps must not hide the (shorter) dead-reckoned stretches
    runs = sorted(_mode_runs(s.modes), key=lambda r: r[2] is not NavMode.DGPS_INS)
    for a, b, mode in runs:
        colour, label = MODE_STYLE[mode]
        dgps = mode is NavMode.DGPS_INS
        end = min(b + 1, len(s.t))
        ax.plot(s.east[a:end], s.north[a:end], color=colour, lw=1.4 if dgps else 3.0,
                zorder=2 if dgps else 3, label=None if mode in seen else label)
        seen.add(mode)
    ax.plot(s.east[0], s.north[0], "k^", ms=8, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east of start (m)")
    ax.set_ylabel("north of start (m)")
    ax.set_title(f"{title}: track by navigation mode")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _time_label(s: Series) -> str:
    return f"time since GPS {s.t0:.1f} s (s)"


def _shade(ax, s: Series, outages, unaided=()) -> None:
    """Shade where DGPS was not used (``unaided``: (start, end) GPS s, from the modes) and
    outline the requested windows (``outages``, GPS s), at their place on the axis."""
    for i, (a, b) in enumerate(unaided):
        ax.axvspan(a - s.t0, b - s.t0, color="#E69F00", alpha=0.18, lw=0,
                   label="not DGPS-aided (navigation mode)" if i == 0 else None)
    for i, (a, b) in enumerate(outages):
        ax.axvspan(a - s.t0, b - s.t0, fill=False, hatch="//", edgecolor="#E69F00", lw=0.8,
                   label="requested outage or INS/VMS window" if i == 0 else None)


def plot_error(s: Series, outages, path: Path, title: str, label: str = "solution",
               forward: Series | None = None, unaided=()):
    """Draw and save the error figure; returns the (closed) matplotlib Figure. ``outages``:
    the requested windows, ``unaided``: the spans not DGPS-aided (both (start, end) GPS s)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.2))
    _shade(ax, s, outages, unaided)
    if s.h_error is not None:
        if forward is not None and forward.h_error is not None:
            ax.plot(forward.t + forward.t0 - s.t0, forward.h_error, color="#D55E00", lw=1.0,
                    alpha=0.8, label="forward filter error")
        ax.plot(s.t, s.h_error, color="#0072B2", lw=1.2, label=f"{label} error vs truth")
        ax.plot(s.t, s.sigma_h, color="#555555", lw=0.9, ls="--", label=f"{label} 1-sigma")
        ax.set_ylabel("horizontal error (m)")
    else:
        if forward is not None:
            ax.plot(forward.t + forward.t0 - s.t0, forward.sigma_h, color="#D55E00", lw=1.0,
                    label="forward filter 1-sigma")
        ax.plot(s.t, s.sigma_h, color="#0072B2", lw=1.2, label=f"{label} horizontal 1-sigma")
        ax.set_ylabel("horizontal 1-sigma (m)")
    ax.set_xlabel(_time_label(s))
    ax.set_ylim(bottom=0.0)
    ax.set_title(f"{title}: horizontal position")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return fig


def _clip_truth(vms_truth, s: Series):
    """The true VMS errors over the span of the solutions only (the data start before them)."""
    t = np.asarray(vms_truth.t)
    keep = (t >= s.t0 + s.t[0]) & (t <= s.t0 + s.t[-1])
    return SimpleNamespace(**{name: np.asarray(getattr(vms_truth, name))[keep] for name in (
        "t", "scale_factor", "boresight_azimuth", "boresight_pitch")})


def _vms_panels(axes, s: Series, vms_truth) -> None:
    """Scale factor (ppm) and boresight (deg), estimated and, when known, true."""
    if vms_truth is not None:
        vms_truth = _clip_truth(vms_truth, s)
    ax = axes[0]
    ax.plot(s.t, [x.vms_scale_factor * 1e6 for x in s.sols], color="#0072B2", label="estimated")
    if vms_truth is not None:
        ax.plot(np.asarray(vms_truth.t) - s.t0, np.asarray(vms_truth.scale_factor) * 1e6,
                color="k", ls="--", lw=1, label="true")
    ax.set_ylabel("VMS scale factor error (ppm)")
    ax = axes[1]
    for attr, colour, name in (("boresight_azimuth", "#0072B2", "azimuth"),
                               ("boresight_pitch", "#E69F00", "pitch")):
        ax.plot(s.t, [math.degrees(getattr(x, f"vms_{attr}")) for x in s.sols], color=colour,
                label=name)
        if vms_truth is not None:
            ax.plot(np.asarray(vms_truth.t) - s.t0, np.degrees(getattr(vms_truth, attr)),
                    color=colour, ls="--", lw=1, label=f"true {name}")
    ax.set_ylabel("VMS boresight (deg)")


def _bias_panels(axes, s: Series) -> None:
    """Accelerometer (micro-g) and gyro (deg/h) bias estimates, body x, y, z."""
    colours = ("#0072B2", "#E69F00", "#009E73")
    for axis, (name, attr, scale, unit) in zip(axes, (
            ("accelerometer bias", "accel_bias", 1e6 / 9.80665, "ug"),
            ("gyro bias", "gyro_bias", math.degrees(1.0) * 3600.0, "deg/h"))):
        values = np.array([getattr(x, attr) for x in s.sols]) * scale
        for j, colour in enumerate(colours):
            axis.plot(s.t, values[:, j], color=colour, label="xyz"[j])
        axis.set_ylabel(f"{name} ({unit})")
        axis.set_xlabel(_time_label(s))


def plot_sensors(s: Series, vms_truth, path: Path, title: str) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    _vms_panels(axes[0], s, vms_truth)
    _bias_panels(axes[1], s)
    for axis in axes.flat:
        axis.grid(alpha=0.3)
        axis.legend(loc="best", fontsize=8)
    fig.suptitle(f"{title}: estimated sensor errors")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# The `process` / `smooth` JSON keys shown on the summary page: label with unit, format
METRIC_ROWS = {
    "imu_samples": ("IMU samples", "{:d}"),
    "duration_s": ("IMU record (s)", "{:.1f}"),
    "motion_start_t": ("vehicle starts moving (GPS s)", "{:.3f}"),
    "evaluated_epochs": ("epochs evaluated against truth", "{:d}"),
    "horizontal_rms_m": ("horizontal rms, moving (m)", "{:.3f}"),
    "vertical_rms_m": ("vertical rms, moving (m)", "{:.3f}"),
    "cep50_m": ("CEP50, moving (m)", "{:.3f}"),
    "outage_max_horizontal_rms_m": ("windows: rms of max horizontal error (m)", "{:.3f}"),
    "outage_max_error_growth_m": ("windows: error growth rms (m)", "{:.3f}"),
    "outage_max_chord_departure_m": ("windows: chord departure rms (m)", "{:.3f}"),
    "outage_max_drift_m": ("windows: drift rms (m)", "{:.3f}"),
    "wall_s": ("processing time (s)", "{:.2f}"),
    "engine_s": ("of it in the engine (s)", "{:.2f}"),
    "realtime_factor": ("real-time factor (x)", "{:.0f}"),
}


def unaided_windows(inp: ReportInput) -> list[tuple[float, float]]:
    """(start, end) GPS s of the spans the solutions were not DGPS-aided (evaluate.unaided_spans)."""
    from ..evaluate import unaided_spans

    return [(sp["start_s"], sp["end_s"]) for sp in unaided_spans(inp.solutions, 0.0)]


def summary_rows(inp: ReportInput, s: Series,
                 spans: list[tuple[float, float]] | None = None) -> list[tuple[str, str]]:
    """The table of the summary page: (quantity with unit, value). ``spans``: the
    :func:`unaided_windows` of ``inp``, if the caller has them already."""
    sols = inp.solutions
    rows = [("solutions", f"{len(sols)}"),
            ("first solution (GPS s)", f"{sols[0].t:.3f}"),
            ("solutions span (s)", f"{sols[-1].t - sols[0].t:.1f}")]
    counts: dict[NavMode, int] = {}
    for x in sols:
        counts[x.mode] = counts.get(x.mode, 0) + 1
    for mode, n in counts.items():
        rows.append((f"time in {MODE_STYLE[mode][1]} (%)", f"{100.0 * n / len(sols):.1f}"))
    spans = unaided_windows(inp) if spans is None else spans
    longest = max((b - a for a, b in spans), default=0.0)
    rows.append(("spans not DGPS-aided", f"{len(spans)}"))
    if spans:
        rows.append(("longest span not DGPS-aided (s)", f"{longest:.1f}"))
    if inp.outages:
        rows.append(("requested outage / INS/VMS windows", f"{len(inp.outages)}"))
    rows.append(("largest horizontal 1-sigma (m)", f"{float(np.max(s.sigma_h)):.2f}"))
    if s.h_error is not None:
        rows.append(("horizontal error rms (m)", f"{float(np.sqrt(np.mean(s.h_error**2))):.3f}"))
        rows.append(("horizontal error max (m)", f"{float(np.max(s.h_error)):.3f}"))
    windows = bool(inp.metrics.get("outages"))
    for key, (label, fmt) in METRIC_ROWS.items():
        if key.startswith("outage_") and not windows:  # 0.0 there means no window, not no error
            continue
        value = inp.metrics.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            rows.append((label, fmt.format(int(value) if "d" in fmt else float(value))))
    last = sols[-1]
    rows.append(("final VMS scale factor error (ppm)", f"{last.vms_scale_factor * 1e6:.0f}"))
    rows.append(("final VMS boresight azimuth (deg)",
                 f"{math.degrees(last.vms_boresight_azimuth):.3f}"))
    return rows


def write_summary(path: Path, inp: ReportInput, s: Series, figures: Sequence[Path],
                  spans: list[tuple[float, float]] | None = None) -> None:
    cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                    for k, v in summary_rows(inp, s, spans))
    images = "".join(
        f'<figure><img alt="{f.stem}" src="data:image/png;base64,'
        f'{base64.b64encode(f.read_bytes()).decode()}"></figure>' for f in figures)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(inp.title)}</title>
<style>body{{font-family:sans-serif;margin:1.5em;max-width:1100px}}
table{{border-collapse:collapse;float:right;margin:0 0 1em 1.5em}}
th,td{{border-bottom:1px solid #ccc;padding:2px 8px;text-align:left}}
td{{text-align:right}} img{{max-width:100%}} figure{{margin:0.5em 0}}</style></head>
<body><h1>{html.escape(inp.title)}</h1><table>{cells}</table>{images}</body></html>
"""
    path.write_text(page)


def write_report(inp: ReportInput, out_dir: str | Path) -> list[Path]:
    """Draw every figure and the summary into ``out_dir``; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")  # files only: no display, same output on a server and a laptop
    if len(inp.solutions) < 2:
        raise DatasetError(f"{len(inp.solutions)} solution(s): a report needs at least two")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = series(inp)
    figures = [out / "track.png", out / "error.png", out / "sensors.png"]
    plot_track(s, figures[0], inp.title)
    fwd = series(inp, inp.forward) if inp.forward else None
    spans = unaided_windows(inp)  # one pass over the whole record, for the plot and the table
    plot_error(s, inp.outages, figures[1], inp.title, inp.label, fwd, spans)
    plot_sensors(s, inp.vms_truth, figures[2], inp.title)
    summary = out / "summary.html"
    write_summary(summary, inp, s, figures, spans)
    return [*figures, summary]
