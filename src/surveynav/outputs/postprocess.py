"""Post-processing pipeline shared by ``smooth``, ``export`` and ``report``.

INPUT is a data set folder, an MCAP log (both run through the engine) or a solution CSV (read).
Smoothing runs the engine with ``record_history`` and hands its FilterStep records to
:mod:`surveynav.nav.smoother`; the figures use :func:`surveynav.evaluate.evaluate`, so the JSON of
``smooth`` has the keys of ``process``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DatasetError
from ..nav import smoother
from ..types import Solution, Strategy


@dataclass(frozen=True)
class RunOptions:
    """How to run the forward filter (the flags ``process`` has). Windows: s from the first IMU."""

    strategy: Strategy = Strategy.PROPOSED
    gnss_outages: tuple[tuple[float, float], ...] = ()
    ins_vms_windows: tuple[tuple[float, float], ...] = ()
    use_odometer: bool = True
    truth_file: str | None = None
    progress: bool | None = None
    # the command's name, e.g. "smooth": an MCAP log's warnings (rotated, damaged, cut short)
    # go to stderr as "surveynav <command>: ..."; None: not printed
    command: str | None = None
    # EngineConfig fields set over the data set's (name, value), e.g. a benchmark's matched model;
    # a misspelled name is a TypeError from dataclasses.replace, not silently ignored
    engine_overrides: tuple[tuple[str, object], ...] = ()


@dataclass
class Processed:
    """A forward run and what came of it."""

    forward: list[Solution]
    dataset: object | None = None  # the Dataset, None for a solution CSV
    result: object | None = None  # runner.RunResult
    history: list | None = None  # the engine's FilterStep records
    t0: float = 0.0  # GPS s of the first IMU sample (origin of the windows)
    windows: tuple[tuple[float, float], ...] = ()  # GNSS outages and forced INS/VMS, s from t0
    began: float = field(default_factory=time.perf_counter)  # wall clock at reading INPUT


def is_solution_csv(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() == ".csv"


def load_dataset_input(path: Path, truth_file: str | None, command: str | None = None):
    """A data set folder or an MCAP log as a Dataset; with ``command``, what
    :func:`log_notes` says of a log is printed to stderr first."""
    from ..dataset import load_dataset, read_truth

    if path.is_file() and path.suffix.lower() == ".mcap":
        from ..service.replay import load_mcap_dataset

        ds = load_mcap_dataset(path)
        if command:
            for note in log_notes(ds, path):
                print(f"surveynav {command}: {note}", file=sys.stderr)
        if truth_file:
            ds.truth = read_truth(Path(truth_file))
        return ds
    if not path.exists():
        raise DatasetError(f"{path}: no such data set folder, MCAP log or solution CSV")
    return load_dataset(path, truth_file=truth_file)


def log_notes(ds, path: Path) -> list[str]:
    """What to know of a replayed log before trusting what comes of it: a later part of a
    rotated run (replayed from its first part), damaged chunks skipped, and parts that end
    before their summary (read up to their last whole chunk)."""
    out = []
    parts = getattr(ds, "parts", ())
    if len(parts) > 1:
        out.append(f"{path.name} is part {len(parts) - 1} of a rotated log; replaying from its "
                   f"first part: {', '.join(p.name for p in parts)}")
    if getattr(ds, "damaged_chunks", 0):
        out.append(f"warning: {path.name}: {ds.damaged_chunks} damaged chunk(s) skipped (about a "
                   "second of data each; `surveynav log info` shows the gaps)")
    for part, unread in getattr(ds, "cut_short", ()):
        out.append(f"warning: {part.name} ends without its summary (the run did not stop cleanly, "
                   f"or is still being written): read up to its last whole chunk, {unread} bytes "
                   "after it unread, so the end of the run may be missing")
    return out


def run_forward(path: str | Path, opts: RunOptions, *, record_history: bool) -> Processed:
    """Read INPUT; for a data set or log run the engine (recording its history if asked)."""
    path = Path(path)
    began = time.perf_counter()
    if is_solution_csv(path):
        from ..solution_io import read_solutions_csv

        sols = read_solutions_csv(path)
        if not sols:
            raise DatasetError(f"{path}: no solutions in this CSV (a header only)")
        return Processed(forward=sols, t0=sols[0].t if sols else 0.0, began=began)
    return run_dataset(load_dataset_input(path, opts.truth_file, opts.command), opts,
                       record_history=record_history, began=began)


def run_dataset(ds, opts: RunOptions, *, record_history: bool,
                began: float | None = None) -> Processed:
    """Run the engine over a loaded Dataset (e.g. ``dataset_from_drive`` of a simulation)."""
    began = time.perf_counter() if began is None else began
    result, history = _run_engine(ds, opts, record_history)
    return Processed(forward=result.solutions, dataset=ds, result=result, history=history,
                     t0=result.t0, windows=tuple(opts.gnss_outages) + tuple(opts.ins_vms_windows),
                     began=began)


def _run_engine(ds, opts: RunOptions, record_history: bool):
    """The forward run of :func:`surveynav.runner.run_engine`, with the flags of ``opts``."""
    from ..runner import run_engine

    result = run_engine(ds, opts.strategy, gnss_outages=tuple(opts.gnss_outages),
                        use_odometer=opts.use_odometer, ins_vms_windows=tuple(opts.ins_vms_windows),
                        progress=opts.progress, record_history=record_history,
                        **dict(opts.engine_overrides))
    return result, result.history


def no_solution_reason(ds, result, outages, path: Path) -> str:
    """Why a run gave no solution, from the data: the alignment's three needs, in turn."""
    where = "dataset.toml [init] static_s" if path.is_dir() else "the recorded run's alignment"
    if ds.config.initial is not None:
        return (f"the IMU data end before the given initial state's time "
                f"({ds.config.initial.t:.3f} s, dataset.toml [init] t)")
    if result.duration_s < ds.config.static_s:
        return (f"{result.duration_s:.1f} s of IMU data do not cover the alignment "
                f"({ds.config.static_s:g} s, {where})")
    t0, t1 = result.t0, result.t0 + result.duration_s
    arrivals = getattr(ds, "arrivals", None)  # a daemon's log: fed in its arrival order
    if arrivals is not None:
        from ..livefeed import Kind

        given = [r for k, r in arrivals if k is Kind.GNSS]
    else:
        given = ds.gnss
    fixes = [f for f in given if f.t <= t1 and not any(a <= f.t - t0 < b for a, b in outages)]
    if not fixes:
        return (f"no GNSS fix up to the IMU data's end ({t1:.3f} GPS s"
                f"{', after the --gnss-outages' if outages else ''}): the alignment takes its "
                f"position from one")
    return (f"no span of {ds.config.static_s:g} s at rest ({where}): the wheel turned or the "
            f"specific force was not 1 g throughout, so the static alignment never finished")


def require_solutions(run: Processed, opts: RunOptions, path: Path) -> None:
    """A data set or log that gave no solution is an error for the commands that write files
    from them (smooth, export, report), naming why: an empty file is no trajectory."""
    if run.dataset is not None and not run.forward:
        reason = no_solution_reason(run.dataset, run.result, tuple(opts.gnss_outages), Path(path))
        raise DatasetError(f"{path}: no solution: {reason}")


def smooth(run: Processed, method: smoother.SmootherMethod) -> list[Solution]:
    """The run's solutions as ``method`` estimates them over the whole record."""
    if method is smoother.SmootherMethod.FORWARD:
        return list(run.forward)
    if not run.history:
        raise DatasetError("smoothing needs a data set folder or an MCAP log (the filter's "
                           "history), not a solution CSV")
    record = smoother.forward_record(run.history)
    return smoother.apply(run.forward, smoother.estimate(record, method))


def figures(run: Processed, solutions: list[Solution]) -> dict:
    """The JSON figures of ``process`` (:func:`surveynav.evaluate.run_figures`) for ``solutions``
    of this run; accuracy keys None without truth."""
    from ..evaluate import run_figures

    ds = run.dataset
    return run_figures(run.result, solutions, ds.truth if ds is not None else None,
                       windows=run.windows,
                       motion_start_t=ds.config.motion_start_t if ds is not None else None,
                       t0=run.t0, wall_s=time.perf_counter() - run.began)


@dataclass(frozen=True)
class VmsTruthArrays:
    """The simulator's true VMS errors (``vms_truth.txt`` of a data set): GPS s, 1, rad, rad."""

    t: object
    scale_factor: object
    boresight_azimuth: object
    boresight_pitch: object


def vms_truth(run: Processed) -> VmsTruthArrays | None:
    """``vms_truth.txt`` of the run's data set folder, if it has one."""
    import numpy as np

    folder = getattr(run.dataset, "folder", None)
    path = Path(folder) / "vms_truth.txt" if folder is not None else None
    if path is None or not path.is_file():
        return None
    data = np.loadtxt(path, ndmin=2)
    return VmsTruthArrays(t=data[:, 0], scale_factor=data[:, 1] * 1e-6,
                          boresight_azimuth=np.radians(data[:, 2]),
                          boresight_pitch=np.radians(data[:, 3]))
