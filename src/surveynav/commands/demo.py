"""``surveynav demo [--duration S] [--imu ch10|xsens|kvh]``: the daemon on simulated hardware
stand-ins, in real time."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .argtypes import non_negative_int, positive_seconds

HELP = "run the daemon on simulated hardware stand-ins"

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
#: the demo config for each IMU: they differ from config/demo.toml in their [imu] section only
IMU_CONFIGS = {"ch10": CONFIG_DIR / "demo.toml", "xsens": CONFIG_DIR / "demo-xsens.toml",
               "kvh": CONFIG_DIR / "demo-kvh.toml"}
DEFAULT_CONFIG = IMU_CONFIGS["ch10"]

DESCRIPTION = """\
Plays the simulator's paper scenario through hardware stand-ins to the daemon, in real time:
GNSS NMEA on a pseudo-terminal with RTCM from a loopback NTRIP caster, the wheel encoder on a
virtual CAN bus, simulated PPS, and the IMU as the config's [imu] section names it. Ends with the
error of the published solutions against the simulator's truth.

--imu picks the config, and with it how the IMU is played:
  ch10   config/demo.toml        INS on the 1553 bus, IRIG 106 Ch10 packets on UDP (default)
  xsens  config/demo-xsens.toml  Xsens MTi, MTData2 frames on a serial pty at 115200 bit/s
  kvh    config/demo-kvh.toml    KVH 1750, 36-byte frames on a serial pty at 921600 bit/s
The three files differ only in [imu]: copy that section for a vehicle with that IMU. With
--config FILE the IMU is played as FILE's [imu] says (protocol; device for a serial IMU).
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = DESCRIPTION
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.add_argument("--duration", type=positive_seconds, default=60.0, metavar="S",
                        help="seconds of driving to play (default %(default)s; the first ~20 s "
                             "are the sensors' start and the static alignment)")
    parser.add_argument("--imu", choices=tuple(IMU_CONFIGS), default=None,
                        help="which IMU the stand-ins play, by picking its demo config "
                             "(default ch10: config/demo.toml)")
    parser.add_argument("--config", type=Path, default=None, metavar="FILE",
                        help="daemon config instead of the --imu one (default config/demo.toml)")
    parser.add_argument("--seed", type=non_negative_int, default=1, help="simulation seed (default 1)")
    parser.add_argument("--start-offset", type=float, default=160.0, metavar="S",
                        help="start this far into the paper scenario (default %(default)s: "
                             "20 s of static alignment, then driving)")
    parser.add_argument("--quiet", action="store_true", help="no live status line")


def demo_config(imu: str | None, config: Path | None) -> Path:
    """The config to run; ValueError when ``--imu`` contradicts ``--config``'s [imu] protocol."""
    if config is None:
        return IMU_CONFIGS[imu or "ch10"]
    if imu is not None:
        from ..settings import load_settings

        protocol = load_settings(config).imu.protocol.value
        if protocol != imu:
            raise ValueError(f"--imu {imu}, but {config} has [imu] protocol = \"{protocol}\"; "
                             "give one of the two")
    return config


def run(args: argparse.Namespace) -> int:
    from ..service.demo import run_demo_sync
    from ..service.demo_rig import DemoPlan

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        config = demo_config(args.imu, args.config)
    except ValueError as exc:
        print(f"surveynav demo: {exc}", file=sys.stderr)
        return 2
    from ..settings import load_settings

    align_s = load_settings(config).engine.align_s
    least = align_s + 10.0  # the sensors' start, the alignment, then a few solutions
    if args.duration < least:
        print(f"surveynav demo: warning: --duration {args.duration:g} s: the daemon aligns for "
              f"{align_s:g} s ({config.name} [filter] align_s) after its sensors start, so "
              f"there may be little or no solution to show; give at least {least:g} s",
              file=sys.stderr)
    plan = DemoPlan(duration_s=args.duration, seed=args.seed, start_offset_s=args.start_offset)
    result = run_demo_sync(config, plan, live=not args.quiet, out=sys.stdout)
    return result.exit_code
