"""`surveynav report`: plots and a one-page summary of a run."""

from __future__ import annotations

import argparse
from pathlib import Path

from .argtypes import output_dir
from .process import warn_truth, warn_windows
from .smooth import add_run_arguments, run_options

HELP = "plots and a one-page summary of a run"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_run_arguments(parser, method_default="forward")
    parser.add_argument("--out", metavar="DIR", required=True, type=output_dir, help="folder for the PNGs and summary.html")
    parser.add_argument("--title", default=None, help="title of the figures (default: INPUT's name)")


def run(args: argparse.Namespace) -> int:
    from ..nav.smoother import SmootherMethod
    from ..outputs import postprocess as pp
    from ..outputs.report import ReportInput, write_report

    method = SmootherMethod(args.method)
    path = Path(args.input)
    opts = run_options(args)
    run_ = pp.run_forward(path, opts, record_history=method is not SmootherMethod.FORWARD)
    pp.require_solutions(run_, opts, path)
    if run_.dataset is not None:  # a solution CSV is drawn as it is (its windows are the user's)
        warn_windows("report", run_.windows, run_.forward, run_.t0)
    solutions = pp.smooth(run_, method)
    truth = run_.dataset.truth if run_.dataset is not None else None
    if truth is None and args.truth:
        from ..dataset import read_truth

        truth = read_truth(Path(args.truth))
    t0 = run_.t0
    windows = tuple((t0 + a, t0 + b) for a, b in opts.gnss_outages + opts.ins_vms_windows)
    metrics = pp.figures(run_, solutions) if run_.dataset is not None else {}
    if metrics:
        warn_truth("report", truth, solutions, metrics)
    smoothed = method is not SmootherMethod.FORWARD
    inp = ReportInput(solutions, truth=truth, vms_truth=pp.vms_truth(run_), outages=windows,
                      metrics=metrics,
                      title=args.title or f"{path.name} ({method.value})",
                      forward=run_.forward if smoothed else None,
                      label={"rts": "RTS smoothed", "backward": "backward filter"}.get(
                          method.value, "forward filter"),
                      t0=t0)  # the windows' origin, as in `process`
    files = write_report(inp, args.out)
    for f in files:
        print(f)
    return 0
