"""`surveynav export`: a trajectory as CSV, GeoJSON, KML, Applanix SBET (and its smrmsg) or NMEA."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .argtypes import lever_arm, non_negative_int, non_negative_seconds, output_file
from .smooth import add_run_arguments, run_options

HELP = "write a trajectory as csv, geojson, kml, sbet, smrmsg or nmea"
FORMATS = ("csv", "geojson", "kml", "sbet", "smrmsg", "nmea")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_run_arguments(parser, method_default="forward")
    parser.add_argument("--format", choices=FORMATS, required=True,
                        help="output format: csv (header with units), geojson (LineString), kml "
                             "(gx:Track), sbet (Applanix, 17 float64 a record), smrmsg (the "
                             "sbet's accuracy file: 1-sigma position m, velocity m/s, roll, pitch, "
                             "heading arc minutes; same times as an sbet of the same flags), nmea "
                             "(an NMEA 0183 log, GGA RMC VTG GST HDT ZDA per solution: give "
                             "--interval, e.g. 0.1)")
    parser.add_argument("--out", metavar="FILE", required=True, type=output_file, help="file to write")
    parser.add_argument("--interval", type=non_negative_seconds, default=0.0, metavar="S",
                        help="keep one solution per S seconds (default 0: all)")
    parser.add_argument("--lever-arm", type=lever_arm, default=(0.0, 0.0, 0.0), metavar="X,Y,Z",
                        help="report the point X,Y,Z m from the IMU in the body frame (x forward, "
                             "y right, z down), e.g. the LiDAR's origin, instead of the IMU "
                             "(default 0,0,0: the IMU; a negative X needs the = form: "
                             "--lever-arm=-1.5,0,0)")
    parser.add_argument("--gps-week", type=non_negative_int, default=None, metavar="WEEK",
                        help="GPS week of times given in seconds of the week (data sets and their "
                             "CSVs), for the UTC dates in CSV, GeoJSON, KML and NMEA (default: the data "
                             "set's [source] gps_week; MCAP logs carry full GPS time)")


def run(args: argparse.Namespace) -> int:
    from ..nav.smoother import SmootherMethod
    from ..outputs import postprocess as pp
    from ..outputs.export import decimate, write_trajectory

    method = SmootherMethod(args.method)
    run_ = pp.run_forward(Path(args.input), run_options(args),
                          record_history=method is not SmootherMethod.FORWARD)
    pp.require_solutions(run_, run_options(args), Path(args.input))
    solutions = decimate(pp.smooth(run_, method), args.interval)
    if any(args.lever_arm):
        from ..outputs.reference_point import at_point, has_body_rate

        if solutions and not any(has_body_rate(s) for s in solutions):
            print("surveynav export: warning: the input carries no body rates (a `process` "
                  "solution CSV): --lever-arm moves the position, but the velocity stays the "
                  "IMU's (the rotation's share, w x l, is unknown); export from the data set or "
                  "log, or from an `export --format csv` file, to have it", file=sys.stderr)
        solutions = [at_point(s, args.lever_arm) for s in solutions]
    week = _gps_week(args, run_, solutions)
    if args.format == "sbet" and solutions and all(s.accel_body == (0.0, 0.0, 0.0) for s in solutions):
        # a `process` CSV has no specific force (gravity alone is ~9.8 m/s^2): the CSV lacks them
        print("surveynav export: warning: the input carries no body accelerations, rates or "
              "wander angle (a `process` solution CSV): the SBET has 0 there; export from the "
              "data set or log, or from an `export --format csv` file, to have them",
              file=sys.stderr)
    fixes = getattr(run_.dataset, "gnss", None) or ()
    count = write_trajectory(args.format, Path(args.out), solutions, week=week, fixes=fixes)
    print(f"{count} {method.value} solutions -> {args.out} ({args.format})")
    return 0


def _gps_week(args: argparse.Namespace, run_, solutions) -> int:
    """--gps-week, else the data set's; 0 (dates in 1980) with a warning when the times are
    seconds of the week and no week is known (SBET has no dates: no warning)."""
    from ..outputs.gpstime import is_seconds_of_week

    if args.gps_week is not None:
        return args.gps_week
    config = getattr(run_.dataset, "config", None)
    if getattr(config, "gps_week", None) is not None:
        return config.gps_week
    if args.format not in ("sbet", "smrmsg") and solutions and is_seconds_of_week(solutions[0].t):
        print("surveynav export: warning: times are seconds of a GPS week that the input does not "
              "name: UTC dates are in January 1980; give --gps-week WEEK (or [source] gps_week in "
              "dataset.toml)", file=sys.stderr)
    return 0
