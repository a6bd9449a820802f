"""`surveynav simulate`: simulate a survey drive into a data set folder (truth included)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from .argtypes import non_negative_int, output_dir, positive_seconds

HELP = "simulate a survey drive into a data set folder"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper",
                        help="built-in scenario name (paper, short) or a scenario TOML file (default: paper)")
    parser.add_argument("--seed", type=non_negative_int, default=1, help="random seed; same seed, same bytes (default: 1)")
    parser.add_argument("--out", required=True, type=output_dir, help="data set folder to write")
    parser.add_argument("--duration", type=positive_seconds, default=None, metavar="S",
                        help="stop the drive after S seconds (default: the whole scenario)")
    parser.add_argument("--imu-rate", type=float, default=None, metavar="HZ",
                        help="IMU output rate, 50-400 Hz (default: the scenario's)")
    parser.add_argument("--odometer", choices=("counts", "speed"), default="counts",
                        help="write wheel.txt (encoder counts, default) or odo.txt (forward speed)")


def run(args: argparse.Namespace) -> int:
    from ..dataset import OdometerFile, write_dataset
    from ..dataset_write import DATASET_FILES
    from ..errors import ConfigError
    from ..sim.drive import simulate
    from ..sim.scenario import load_scenario
    began = time.perf_counter()
    scenario = load_scenario(args.scenario)
    if args.imu_rate is not None:
        if not 50.0 <= args.imu_rate <= 400.0:
            raise ConfigError("--imu-rate", "--imu-rate", args.imu_rate, "must be within 50-400 Hz")
        scenario = dataclasses.replace(scenario, imu=dataclasses.replace(scenario.imu, rate_hz=args.imu_rate))
    print(f"simulating scenario {scenario.name!r} with seed {args.seed} ...", file=sys.stderr)
    drive = simulate(scenario, args.seed, duration_s=args.duration)
    out = Path(args.out)
    others = sorted(p.name for p in out.iterdir() if p.name not in DATASET_FILES) if out.is_dir() else []
    write_dataset(drive, out, OdometerFile(args.odometer))
    static_s = drive.motion_start_t - drive.start_t
    if drive.truth.t[-1] - drive.start_t <= static_s:
        print(f"surveynav simulate: warning: the drive ends before the vehicle moves "
              f"({static_s:.0f} s static at the start): `process` aligns on the static part and "
              f"then has no drive to navigate; give a longer --duration", file=sys.stderr)
    if others:  # e.g. the solutions of `process` on the data set this one replaces
        print(f"surveynav simulate: warning: {out} also holds files that are not part of the new "
              f"data set and may belong to the one it replaced: {', '.join(others)}", file=sys.stderr)
    span = drive.truth.t[-1] - drive.truth.t[0]
    print(f"wrote {args.out}: {span:.1f} s of drive ({drive.motion_start_t - drive.start_t:.1f} s static), "
          f"{len(drive.imu)} IMU samples at {scenario.imu.rate_hz:g} Hz, {len(drive.gnss)} GNSS fixes, "
          f"{_odometer_summary(drive, OdometerFile(args.odometer))}, in {time.perf_counter() - began:.1f} s")
    return 0


def _odometer_summary(drive, kind) -> str:
    """What was written for the odometer: encoder samples, or the speed rows derived from them."""
    from ..dataset import OdometerFile
    from ..dataset_write import odometer_speeds

    if kind is OdometerFile.COUNTS:
        return f"{len(drive.wheel)} wheel-encoder samples (wheel.txt)"
    return f"{len(odometer_speeds(drive))} odometer speeds (odo.txt)"
