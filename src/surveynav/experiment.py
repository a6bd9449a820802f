"""The paper's experiment (Kumagai et al. 2002, section 4, Figs. 7-9), on simulated drives.

For each seed: simulate the scenario once, then run both strategies on the identical data with the
mode forced to INS/VMS in the windows (s after the drive starts; paper: 180-360 s and 540-720 s,
the DGPS fixes withheld from the filter by the engine's ``ins_vms_windows``). Metrics per strategy:

``dgps_ins.horizontal_rms_m``          moving part outside the windows
``ins_vms.horizontal_rms_m``           inside the windows
``overall.cep50_m``                    whole moving part (median horizontal error)
``after_switch_60s.horizontal_rms_m``  the 60 s after every mode switch (both directions), pooled
``scale_factor_error_ppm_at_first_switch``  |estimated - true eps_s| x 1e6 at the first switch

With several seeds, each leaf holds the *mean* over seeds and ``strategies.<name>.worst`` holds a
tree of the same shape with the worst value (the largest error) over seeds; ``per_seed`` lists
every seed's own tree. See docs/experiment.md.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from .dataset import dataset_from_drive
from .errors import DatasetError
from .evaluate import errors_ned, horizontal_stats
from .runner import run_engine
from .sim.drive import SimDrive, simulate
from .sim.scenario import Scenario
from .solution_io import SolutionArrays, to_arrays
from .types import NavMode, Strategy

PAPER_WINDOWS_S = ((180.0, 360.0), (540.0, 720.0))  # s after the drive starts (paper, sect. 4)
AFTER_SWITCH_S = 60.0
TARGETS = {  # issue 3, proposed strategy, 10 seeds; metric path -> (limit, meaning)
    "dgps_ins.horizontal_rms_m": 1.0,
    "ins_vms.horizontal_rms_m": 2.0,
    "overall.cep50_m": 1.5,
    "scale_factor_error_ppm_at_first_switch": 1000.0,
}
METRIC_PATHS = ("dgps_ins.horizontal_rms_m", "ins_vms.horizontal_rms_m", "overall.horizontal_rms_m",
                "overall.cep50_m", "after_switch_60s.horizontal_rms_m", "ins_vms.max_horizontal_error_m",
                "scale_factor_error_ppm_at_first_switch")


@dataclass(frozen=True, slots=True)
class StrategyRun:
    """One strategy on one seed: its metrics and the series the figures need."""

    strategy: Strategy
    metrics: dict
    t_s: np.ndarray  # s after the drive starts
    err_ned: np.ndarray  # (N, 3) m
    mode: np.ndarray  # NavMode per epoch
    scale_ppm: np.ndarray  # estimated eps_s x 1e6
    sigma_ned: np.ndarray  # (N, 3) m, the filter's 1-sigma position uncertainty


@dataclass(frozen=True, slots=True)
class SeedRun:
    seed: int
    drive_start_t: float
    runs: dict[str, StrategyRun]
    vms_t_s: np.ndarray  # s after the drive starts
    vms_scale_ppm: np.ndarray  # true eps_s x 1e6


def _rms(x: np.ndarray) -> float | None:
    return float(math.sqrt(np.mean(x))) if x.size else None


def _in(t: np.ndarray, windows) -> np.ndarray:
    m = np.zeros(t.size, dtype=bool)
    for a, b in windows:
        m |= (t >= a) & (t < b)
    return m


def strategy_metrics(sol: SolutionArrays, drive: SimDrive, windows):
    """The metrics of one run (module docstring).

    Returns ``(metrics, idx, t, err)``: the indices of the evaluated solutions, their times
    (s after the drive starts) and their NED errors (m).
    """
    mask, err = errors_ned(sol, drive.truth)
    idx = np.flatnonzero(mask)
    t = sol.t[idx] - drive.motion_start_t
    moving = t >= 0.0
    idx, t, err = idx[moving], t[moving], err[moving]
    hor2 = err[:, 0] ** 2 + err[:, 1] ** 2
    inside = _in(t, windows)
    switches = [x for w in windows for x in w]
    after = _in(t, [(s, s + AFTER_SWITCH_S) for s in switches])
    overall = horizontal_stats(err)
    sf_err = None
    if windows:
        t_switch = drive.motion_start_t + windows[0][0]
        i = max(0, int(np.searchsorted(sol.t, t_switch, side="right")) - 1)
        true_sf = float(np.interp(sol.t[i], drive.vms_truth.t, drive.vms_truth.scale_factor))
        sf_err = abs(float(sol.vms_scale_factor[i]) - true_sf) * 1e6
    metrics = {
        "dgps_ins": {"horizontal_rms_m": _rms(hor2[~inside])},
        "ins_vms": {"horizontal_rms_m": _rms(hor2[inside]),
                    "max_horizontal_error_m": float(np.sqrt(hor2[inside].max())) if inside.any() else None},
        "overall": {"horizontal_rms_m": overall["horizontal_rms_m"], "cep50_m": overall["cep50_m"],
                    "vertical_rms_m": overall["vertical_rms_m"]},
        "after_switch_60s": {"horizontal_rms_m": _rms(hor2[after])},
        "scale_factor_error_ppm_at_first_switch": sf_err,
    }
    return metrics, idx, t, err


def run_seed(scenario: Scenario, seed: int, windows=PAPER_WINDOWS_S, duration_s: float | None = None,
             progress: bool = False) -> SeedRun:
    """Simulate one seed and run both strategies on the identical data."""
    drive = simulate(scenario, seed, duration_s=duration_s)
    _check_windows_fit(drive, windows, seed)
    ds = dataset_from_drive(drive)
    offset = drive.motion_start_t - drive.imu[0].t  # drive-relative -> first-IMU-relative
    runs = {}
    for strategy in (Strategy.PROPOSED, Strategy.PREVIOUS):
        res = run_engine(ds, strategy, ins_vms_windows=tuple((a + offset, b + offset) for a, b in windows),
                         progress=progress)
        sol = to_arrays(res.solutions)
        metrics, idx, t, err = strategy_metrics(sol, drive, windows)
        runs[strategy.value] = StrategyRun(strategy, metrics, t, err, sol.mode[idx],
                                           sol.vms_scale_factor[idx] * 1e6, sol.sigma_pos_ned[idx])
    vt = drive.vms_truth
    return SeedRun(seed, drive.motion_start_t, runs, vt.t - drive.motion_start_t, vt.scale_factor * 1e6)


def _check_windows_fit(drive: SimDrive, windows, seed: int) -> None:
    """The windows (s after the drive starts moving) must lie in the drive, or there is nothing to
    measure (the error names the flags to change)."""
    static = drive.motion_start_t - drive.start_t
    moving = float(drive.truth.t[-1]) - drive.motion_start_t
    if moving <= 0.0:
        total = float(drive.truth.t[-1]) - drive.start_t
        raise DatasetError(f"the drive (seed {seed}) is {total:.0f} s long and ends before the "
                           f"vehicle moves ({static:.0f} s static at the start): --duration must "
                           f"be above that")
    for a, b in windows:
        if b > moving:
            raise DatasetError(f"--windows {a:g}:{b:g} s: past the end of the drive, which moves for "
                               f"{moving:.0f} s (seed {seed}; a longer --duration or scenario, or "
                               f"earlier windows)")


def _run_one(job) -> SeedRun:
    scenario, seed, n, windows, duration_s, progress = job
    run = run_seed(scenario, seed, windows, duration_s, progress=progress)
    r = run.runs["proposed"].metrics
    progress_note(f"seed {seed}/{n} done: proposed DGPS/INS {r['dgps_ins']['horizontal_rms_m']:.3f} m, "
                  f"INS/VMS {r['ins_vms']['horizontal_rms_m']:.3f} m")
    return run


def run_seeds(scenario: Scenario, seeds: list[int], windows=PAPER_WINDOWS_S, duration_s: float | None = None,
              jobs: int = 1, progress: bool = False) -> list[SeedRun]:
    """run_seed for every seed, in ``jobs`` worker processes; results in seed order."""
    n = len(seeds)
    todo = [(scenario, s, n, windows, duration_s, progress and jobs == 1) for s in seeds]
    progress_note(f"{n} seed(s) of scenario {scenario.name!r}, both strategies, {jobs} process(es)")
    if jobs == 1 or n == 1:
        return [_run_one(j) for j in todo]
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(_run_one, todo))


def _get(tree: dict, path: str):
    for key in path.split("."):
        tree = tree[key]
    return tree


def _set(tree: dict, path: str, value) -> None:
    keys = path.split(".")
    for key in keys[:-1]:
        tree = tree.setdefault(key, {})
    tree[keys[-1]] = value


def aggregate(seed_runs: list[SeedRun]) -> dict:
    """metrics.json content: mean leaves, ``worst`` subtrees and the per-seed trees."""
    strategies = {}
    for name in ("proposed", "previous"):
        tree: dict = {}
        worst: dict = {}
        for path in METRIC_PATHS:
            vals = [v for v in (_get(r.runs[name].metrics, path) for r in seed_runs) if v is not None]
            _set(tree, path, float(np.mean(vals)) if vals else None)
            _set(worst, path, float(np.max(vals)) if vals else None)
        tree["worst"] = worst
        strategies[name] = tree
    return {"strategies": strategies,
            "per_seed": [{"seed": r.seed, "strategies": {k: v.metrics for k, v in r.runs.items()}}
                         for r in seed_runs]}


def check_targets(metrics: dict) -> list[tuple[str, float | None, str, bool]]:
    """(name, value, limit text, met) for the issue's targets on the proposed strategy (means)."""
    prop, prev = metrics["strategies"]["proposed"], metrics["strategies"]["previous"]
    rows = []
    for path, limit in TARGETS.items():
        v = _get(prop, path)
        rows.append((path, v, f"<= {limit:g}", v is not None and v <= limit))
    a = _get(prop, "after_switch_60s.horizontal_rms_m")
    b = _get(prev, "after_switch_60s.horizontal_rms_m")
    rows.append(("after_switch_60s: proposed < previous", a, f"< {b:.3f}" if b is not None else "-",
                 a is not None and b is not None and a < b))
    return rows


def seeds_meeting(metrics: dict) -> dict[str, int]:
    """How many single seeds meet each absolute target (the targets themselves judge the means)."""
    out = {}
    for path, limit in TARGETS.items():
        vals = [_get(p["strategies"]["proposed"], path) for p in metrics["per_seed"]]
        out[path] = sum(1 for v in vals if v is not None and v <= limit)
    pairs = [(_get(p["strategies"]["proposed"], "after_switch_60s.horizontal_rms_m"),
              _get(p["strategies"]["previous"], "after_switch_60s.horizontal_rms_m")) for p in metrics["per_seed"]]
    out["after_switch_60s: proposed < previous"] = sum(1 for a, b in pairs if None not in (a, b) and a < b)
    return out


def table(metrics: dict, seeds: int) -> str:
    """Human-readable comparison of the two strategies (mean and worst over seeds)."""
    head = f"{'metric (' + str(seeds) + ' seed' + ('s' if seeds > 1 else '') + ')':<46}" \
           f"{'proposed':>22}{'previous':>22}"
    lines = [head, "-" * len(head)]
    for path in METRIC_PATHS:
        cells = []
        for name in ("proposed", "previous"):
            s = metrics["strategies"][name]
            m, w = _get(s, path), _get(s["worst"], path)
            cells.append("-" if m is None else (f"{m:.3f}" if seeds == 1 else f"{m:.3f} ({w:.3f})"))
        unit = "ppm" if path.endswith("ppm_at_first_switch") else "m"
        lines.append(f"{path + ' [' + unit + ']':<46}{cells[0]:>22}{cells[1]:>22}")
    if seeds > 1:
        lines.append("(mean over seeds, worst in brackets)")
    return "\n".join(lines)


def progress_note(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def mode_spans(t: np.ndarray, mode: np.ndarray, which: NavMode = NavMode.INS_VMS) -> list[tuple[float, float]]:
    """Contiguous time spans (s) where the solution's mode is ``which``."""
    on = np.array([m is which for m in mode], dtype=bool)
    if not on.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.view(np.int8), [0]])))
    return [(float(t[a]), float(t[min(b, t.size) - 1])) for a, b in zip(edges[::2], edges[1::2])]
