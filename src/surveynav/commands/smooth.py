"""`surveynav smooth`: forward filter, backward filter or RTS smoother over a whole record.

Also home of the flags ``export`` and ``report`` share with it (:func:`add_run_arguments`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import ConfigError
from .argtypes import check_output_file, output_file
from .process import default_solution_csv, parse_windows, warn_truth, warn_windows

HELP = "forward/backward/RTS smoothing of a whole record"


def add_run_arguments(parser: argparse.ArgumentParser, *, method_default: str) -> None:
    """INPUT and the forward-run flags (as `process` has them), and ``--method``."""
    parser.add_argument("input", metavar="INPUT",
                        help="data set folder, FILE.mcap log, or (export/report) a solution CSV")
    parser.add_argument("--method", choices=("forward", "backward", "rts"), default=method_default,
                        help=f"estimate to use (default: {method_default})")
    parser.add_argument("--strategy", choices=("proposed", "previous"), default="proposed",
                        help="Kumagai 2002 strategy of the forward filter (default: proposed)")
    parser.add_argument("--no-odometer", action="store_true", help="ignore the wheel/odometer data")
    parser.add_argument("--gnss-outages", metavar="A:B,...", default=None,
                        help="drop GNSS in these windows, s from the first IMU sample")
    parser.add_argument("--ins-vms-windows", metavar="A:B,...", default=None,
                        help="force the INS/VMS mode in these windows, s from the first IMU sample")
    parser.add_argument("--truth", metavar="FILE", default=None,
                        help="reference trajectory (truth.nav layout; default: INPUT/truth.txt)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="progress bar on stderr (default: on)")


def run_options(args: argparse.Namespace):
    from ..outputs.postprocess import RunOptions
    from ..types import Strategy

    return RunOptions(strategy=Strategy(args.strategy),
                      gnss_outages=parse_windows(args.gnss_outages, "--gnss-outages"),
                      ins_vms_windows=parse_windows(args.ins_vms_windows, "--ins-vms-windows"),
                      use_odometer=not args.no_odometer, truth_file=args.truth,
                      progress=args.progress, command=getattr(args, "command", None))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_run_arguments(parser, method_default="rts")
    parser.add_argument("--out", metavar="FILE.csv", default=None, type=output_file,
                        help="solution CSV, as `process --out` (default: INPUT/solution_<method>.csv; "
                             "for a log, LOG_solution_<method>.csv beside it)")
    parser.add_argument("--json", metavar="FILE", default=None, type=output_file,
                        help="figures as JSON: the keys of `process`, plus input, method and "
                             "forward (the forward filter's figures under the same keys, without "
                             "the run's own: dataset, strategy, odometer, solution_csv)")


def run(args: argparse.Namespace) -> int:
    from ..nav.smoother import SmootherMethod
    from ..outputs import postprocess as pp
    from ..solution_io import write_solutions_csv

    method = SmootherMethod(args.method)
    path = Path(args.input)
    out = Path(args.out) if args.out else default_solution_csv(path, method.value)
    if path.exists():
        check_output_file(out)  # before the run (a missing INPUT is reported by the loader)
    run_ = pp.run_forward(path, run_options(args), record_history=True)
    pp.require_solutions(run_, run_options(args), path)
    if run_.dataset is None:
        raise ConfigError("INPUT", "INPUT", str(path), "smooth needs a data set folder or an MCAP log")
    warn_windows("smooth", run_.windows, run_.forward, run_.t0)
    smoothed = pp.smooth(run_, method)
    write_solutions_csv(out, smoothed)
    # the keys of `process` (dataset, strategy, odometer, solution_csv, then the figures), plus
    # input, method and forward
    report = {"dataset": str(path), "strategy": args.strategy, "odometer": not args.no_odometer,
              "solution_csv": str(out), "input": str(path), "method": method.value}
    figures = pp.figures(run_, smoothed)
    warn_truth("smooth", run_.dataset.truth, smoothed, figures)
    report.update(figures)
    # the forward filter's figures under the same keys (outage_max_error_growth_m included)
    forward = (pp.figures(run_, run_.forward) if method is not SmootherMethod.FORWARD
               else figures)
    report["forward"] = dict(forward)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(summary(report))
    return 0


def _fmt(value, unit: str) -> str:
    return "-" if value is None else f"{value:.3f} {unit}"


def summary(r: dict) -> str:
    """Forward against the chosen estimate, one row per figure."""
    f = r["forward"]
    rows = [("", "forward", r["method"])]
    for key, unit in (("horizontal_rms_m", "m"), ("vertical_rms_m", "m"), ("cep50_m", "m"),
                      ("outage_max_horizontal_rms_m", "m"), ("outage_max_error_growth_m", "m"),
                      ("outage_max_chord_departure_m", "m"), ("outage_max_drift_m", "m")):
        if key in r:  # the drift figures need truth
            rows.append((key, _fmt(f.get(key), unit), _fmt(r[key], unit)))
    for fo, so in zip(f["outages"], r["outages"]):
        rows.append((f"outage {so['start_s']:g}-{so['end_s']:g} s max",
                     _fmt(fo["max_horizontal_error_m"], "m"), _fmt(so["max_horizontal_error_m"], "m")))
    rows.append(("duration / wall", _fmt(r["duration_s"], "s"), _fmt(r["wall_s"], "s")))
    width = max(len(a) for a, _, _ in rows)
    lines = [f"{a:<{width}}  {b:>12}  {c:>12}" for a, b, c in rows]
    lines.append(f"solution: {r['solution_csv']}")
    return "\n".join(lines)
