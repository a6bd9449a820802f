"""`surveynav export`: a trajectory as CSV, GeoJSON, KML or Applanix SBET."""

from __future__ import annotations

import argparse
from pathlib import Path

from .argtypes import non_negative_seconds, output_file
from .smooth import add_run_arguments, run_options

HELP = "write a trajectory as csv, geojson, kml or sbet"
FORMATS = ("csv", "geojson", "kml", "sbet")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_run_arguments(parser, method_default="forward")
    parser.add_argument("--format", choices=FORMATS, required=True, help="output format")
    parser.add_argument("--out", metavar="FILE", required=True, type=output_file, help="file to write")
    parser.add_argument("--interval", type=non_negative_seconds, default=0.0, metavar="S",
                        help="keep one solution per S seconds (default 0: all)")
    parser.add_argument("--gps-week", type=int, default=0, metavar="WEEK",
                        help="GPS week for times given in seconds of the week (UTC in KML/CSV)")


def run(args: argparse.Namespace) -> int:
    from ..nav.smoother import SmootherMethod
    from ..outputs import postprocess as pp
    from ..outputs.export import decimate, write_trajectory

    method = SmootherMethod(args.method)
    run_ = pp.run_forward(Path(args.input), run_options(args),
                          record_history=method is not SmootherMethod.FORWARD)
    solutions = decimate(pp.smooth(run_, method), args.interval)
    count = write_trajectory(args.format, Path(args.out), solutions, week=args.gps_week)
    print(f"{count} {method.value} solutions -> {args.out} ({args.format})")
    return 0
