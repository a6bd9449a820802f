"""The command line: the only place that parses argv, prints for humans and exits.

Each subcommand lives in ``surveynav.commands.<name>`` and provides ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only when needed so
that ``surveynav --help`` stays fast and a broken optional dependency affects only its command.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from . import __version__
from .errors import SurveynavError

# name -> (module, one-line help). The order is the order of `surveynav --help`.
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("surveynav.commands.run", "run the navigation daemon from a config file"),
    "demo": ("surveynav.commands.demo", "run the daemon on simulated hardware stand-ins"),
    "listen": ("surveynav.commands.listen", "print what a running daemon publishes"),
    "simulate": ("surveynav.commands.simulate", "simulate a survey drive into a data set folder"),
    "process": ("surveynav.commands.process", "run the filter over a data set folder or an MCAP log"),
    "experiment": ("surveynav.commands.experiment", "reproduce an experiment (paper: Kumagai 2002)"),
    "smooth": ("surveynav.commands.smooth", "forward/backward/RTS smoothing of a whole record"),
    "export": ("surveynav.commands.export", "write a trajectory as csv, geojson, kml, sbet, smrmsg or nmea"),
    "report": ("surveynav.commands.report", "plots and a one-page summary of a run"),
    "decode": ("surveynav.commands.decode", "decode a capture (nmea, rtcm3, xsens, kvh, ch10, can) to JSON"),
    "log": ("surveynav.commands.log", "inspect raw MCAP logs (surveynav log info FILE)"),
}


def _load(name: str):
    return importlib.import_module(COMMANDS[name][0])


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="surveynav",
        description="Real-time DGPS/INS/VMS navigation for survey vehicles "
                    "(Kumagai et al. 2002 filter). Units: SI, angles in degrees at the command line.",
    )
    parser.add_argument("--version", action="version", version=f"surveynav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        if only is None or only == name:
            try:
                _load(name).add_arguments(p)
            except ModuleNotFoundError as exc:
                if only == name:
                    raise
                p.description = f"{help_} (unavailable: {exc})"
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["run"] and "--check" not in argv:  # the daemon: a stop signal from now on is
        from .commands.run import catch_early_signals  # a clean stop, not a traceback

        catch_early_signals()
    # Only the chosen subcommand's module is imported, unless the user asks for the overview.
    only = argv[0] if argv and argv[0] in COMMANDS else None
    parser = build_parser(only)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(_load(args.command).run(args) or 0)
    except SurveynavError as exc:
        print(f"surveynav {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"surveynav {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`surveynav decode ... | head`): stop quietly, as Unix tools do.
        # Point stdout at /dev/null so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a tool killed by the signal
    except OSError as exc:  # after BrokenPipeError, one of its kind
        # a file the command reads or writes (disk full, a path that went away): one line, not a
        # traceback; paths given as flags are checked before the work starts (commands.argtypes)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"surveynav {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
