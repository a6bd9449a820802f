"""``surveynav run --config FILE [--duration S] [--check]``: the navigation daemon."""

from __future__ import annotations

import argparse
import logging
import signal

from .argtypes import positive_seconds

HELP = "run the navigation daemon from a config file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", required=True, metavar="FILE",
                        help="daemon configuration (TOML, see config/vehicle.example.toml)")
    parser.add_argument("--duration", type=positive_seconds, default=None, metavar="S",
                        help="stop after S seconds (default: run until SIGTERM/SIGINT)")
    parser.add_argument("--check", action="store_true",
                        help="validate the config and show what it sets up (sensors, outputs, "
                             "log), with warnings for devices absent now or a log directory "
                             "that cannot be written; exit 0 if valid, 2 if not, without "
                             "starting the daemon (for ExecStartPre= or before enabling it)")
    parser.add_argument("--log-level", default="INFO",
                        choices=("DEBUG", "INFO", "WARNING", "ERROR"), help="journal verbosity")


def pps_source_for(settings):
    """The PPS source the config names (None for ``source = "none"``)."""
    from ..settings import PpsSource

    src = settings.pps.source
    if src is PpsSource.NONE:
        return None
    if src is PpsSource.SIM:
        from ..sim.standin_pps import SimulatedPpsSource

        return SimulatedPpsSource()
    from ..transports import pps

    if src is PpsSource.SERIAL_DCD:
        return pps.SerialDcdPps(settings.pps.device)
    return pps.KernelPps(settings.pps.device)


def check(path: str) -> int:
    """``--check``: load (errors are raised, exit 2), then print the config's parts."""
    from .config_check import check_lines, format_check
    from ..settings import load_settings

    settings = load_settings(path)
    load_referenced_files(settings)
    print(format_check(settings, check_lines(settings)))
    return 0


def load_referenced_files(settings) -> None:
    """Parse what the config points at as the daemon does at start-up: the 1553 message map
    and the DBC (the channels' decoders), the NTRIP credentials; errors name file and key."""
    from ..service.recipe import build_channels

    build_channels(settings)
    c = settings.corrections
    if c.enabled and c.caster and not c.source:
        from ..transports.ntrip import load_credentials

        load_credentials(c.credentials_file)


_EARLY: list[int] | None = None  # signals noted before the daemon's own handlers were in place


def catch_early_signals() -> list[int]:
    """Note SIGTERM/SIGINT instead of dying of them (exit -15, or a KeyboardInterrupt
    traceback) while the libraries load, a few hundred ms; the daemon then stops cleanly with 0.
    ``cli.main`` calls it first thing for ``run``, so that only the interpreter's own start-up
    is left uncovered; idempotent."""
    global _EARLY
    if _EARLY is None:
        _EARLY = []
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda signum, _frame: _EARLY.append(signum))
    return _EARLY


def run(args: argparse.Namespace) -> int:
    if args.check:
        return check(args.config)
    early = catch_early_signals()
    from ..service.daemon import Daemon, run_daemon
    from ..settings import load_settings

    logging.basicConfig(level=args.log_level, format="%(levelname)s %(name)s: %(message)s")
    settings = load_settings(args.config)  # ConfigError -> cli prints it and exits 2
    if early:
        logging.getLogger("surveynav").info("stopped during start-up (signal %d)", early[0])
        return 0
    daemon = Daemon(settings, pps_source=pps_source_for(settings))
    return run_daemon(daemon, args.duration, stop_requested=lambda: bool(early))
