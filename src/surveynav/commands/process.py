"""`surveynav process`: run the filter over a data set folder or an MCAP log, evaluate vs truth."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from ..errors import ConfigError, DatasetError
from .argtypes import check_output_file, output_file

HELP = "run the filter over a data set folder or an MCAP log"


def parse_windows(text: str | None, option: str = "--gnss-outages") -> tuple[tuple[float, float], ...]:
    """``"300:360,480:540"`` -> ((300, 360), (480, 540)); s from the first IMU sample.

    ``option`` is the flag the text came from, named in the error (process, smooth, experiment).
    """
    if not text:
        return ()
    out = []
    for part in text.split(","):
        try:
            a, b = (float(x) for x in part.split(":"))
        except ValueError:
            raise ConfigError(option, option, part, "expected START:END in seconds") from None
        if not (math.isfinite(a) and math.isfinite(b)) or a < 0.0:
            raise ConfigError(option, option, part,
                              "START and END must be finite seconds from the first IMU sample, START >= 0")
        if b <= a:
            raise ConfigError(option, option, part, "END must be after START")
        out.append((a, b))
    return tuple(out)


def default_solution_csv(path: Path, name: str) -> Path:
    """Where a solution CSV goes without --out: ``DIR/solution_<name>.csv`` in a data set
    folder; beside a log, ``<log name>_solution_<name>.csv``, so that the logs of one runs/
    folder do not overwrite each other's."""
    if path.is_dir():
        return path / f"solution_{name}.csv"
    return path.with_name(f"{path.stem}_solution_{name}.csv")


def _warn(command: str, messages) -> None:
    for message in messages:
        print(f"surveynav {command}: warning: {message}", file=sys.stderr)


def warn_windows(command: str, windows, solutions, t0: float) -> None:
    """Say on stderr which requested windows fall (partly) outside the navigation."""
    from ..evaluate import window_warnings

    _warn(command, window_warnings(windows, solutions, t0))


def warn_truth(command: str, truth, solutions, figures: dict) -> None:
    """Say on stderr why a run given a truth has no accuracy figures."""
    from ..evaluate import truth_warnings

    _warn(command, truth_warnings(truth, solutions, figures))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", metavar="DIR", help="data set folder (KF-GINS layout) or FILE.mcap")
    parser.add_argument("--strategy", choices=("proposed", "previous"), default="proposed",
                        help="Kumagai 2002 strategy (default: proposed)")
    parser.add_argument("--no-odometer", action="store_true", help="ignore the wheel/odometer data")
    parser.add_argument("--gnss-outages", metavar="A:B,...", default=None,
                        help="drop GNSS in these windows, s from the first IMU sample (e.g. 300:360,480:540)")
    parser.add_argument("--truth", metavar="FILE", default=None,
                        help="reference trajectory (truth.nav layout; default: DIR/truth.txt if present)")
    parser.add_argument("--json", metavar="FILE", default=None, type=output_file, help="write the figures as JSON")
    parser.add_argument("--out", metavar="FILE.csv", default=None, type=output_file,
                        help="solution CSV (default: DIR/solution_<strategy>.csv; for a log, "
                             "LOG_solution_<strategy>.csv beside it)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="progress bar on stderr (default: on)")


def run(args: argparse.Namespace) -> int:
    from ..evaluate import run_figures
    from ..outputs.postprocess import load_dataset_input
    from ..solution_io import write_solutions_csv
    from ..types import Strategy
    from ..runner import run_engine
    outages = parse_windows(args.gnss_outages)
    began = time.perf_counter()
    path = Path(args.dataset)
    strategy = Strategy(args.strategy)
    out = Path(args.out) if args.out else default_solution_csv(path, strategy.value)
    if not path.exists():
        raise DatasetError(f"{path}: no such data set folder or MCAP log")
    ds = load_dataset_input(path, args.truth, "process")
    check_output_file(out)  # before the run: a read-only data set folder fails now, not after it
    result = run_engine(ds, strategy, gnss_outages=outages, use_odometer=not args.no_odometer,
                        progress=args.progress)
    warn_windows("process", outages, result.solutions, result.t0)
    write_solutions_csv(out, result.solutions)
    wall = time.perf_counter() - began
    report = {"dataset": str(path), "strategy": strategy.value, "odometer": not args.no_odometer,
              "solution_csv": str(out)}
    report.update(run_figures(result, result.solutions, ds.truth, windows=outages,
                              motion_start_t=ds.config.motion_start_t, t0=result.t0, wall_s=wall))
    warn_truth("process", ds.truth, result.solutions, report)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    if not result.solutions:
        from ..outputs.postprocess import no_solution_reason

        print(f"surveynav process: warning: no solution: {no_solution_reason(ds, result, outages, path)}",
              file=sys.stderr)
    print(summary(report))
    return 0


def _fmt(v, unit: str) -> str:
    return "-" if v is None else f"{v:.3f} {unit}"


def summary(r: dict) -> str:
    """The human table printed by `process`."""
    rows = [("data set", r["dataset"]), ("strategy", r["strategy"]),
            ("odometer", "used" if r["odometer"] else "ignored"),
            ("IMU samples", str(r["imu_samples"])), ("duration", _fmt(r["duration_s"], "s")),
            ("wall time", _fmt(r["wall_s"], "s")),
            ("real-time factor", "-" if r["realtime_factor"] is None else f"{r['realtime_factor']:.0f} x"),
            ("horizontal rms", _fmt(r["horizontal_rms_m"], "m")), ("vertical rms", _fmt(r["vertical_rms_m"], "m")),
            ("CEP50", _fmt(r["cep50_m"], "m"))]
    for o in r["outages"]:
        rows.append((f"outage {o['start_s']:g}-{o['end_s']:g} s max", _fmt(o["max_horizontal_error_m"], "m")))
    if r["outages"]:
        rows.append(("outage max rms", _fmt(r["outage_max_horizontal_rms_m"], "m")))
        rows.append(("outage drift rms", _fmt(r.get("outage_max_drift_m"), "m")))
    spans = r.get("unaided_spans") or []
    rows.append(("not DGPS-aided", f"{len(spans)} span(s)" + (
        f", longest {max(sp['duration_s'] for sp in spans):.1f} s, "
        f"{sum(sp['duration_s'] for sp in spans):.1f} s in all" if spans else "")))
    rows.append(("solution", r["solution_csv"]))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)
