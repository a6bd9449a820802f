"""``surveynav log info FILE``: summarize a raw MCAP log (duration, channels, rates, gaps)."""

from __future__ import annotations

import argparse
import json

from .argtypes import positive_seconds

HELP = "inspect raw MCAP logs (surveynav log info FILE)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="duration, channels, message rates and gaps of a log")
    info.add_argument("file", metavar="FILE", help="a surveynav .mcap log (complete or truncated)")
    info.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    info.add_argument("--gap", type=positive_seconds, default=None, metavar="S",
                      help="report gaps longer than S seconds (default: 5 nominal periods)")


def _print(summary: dict) -> None:
    print(f"file        {summary['file']}")
    unread = summary["unread_bytes"]
    if unread:
        state = (f"{'yes, but' if summary['complete'] else 'no:'} reading stopped {unread} bytes "
                 f"before the end, at a record cut short or damaged (a crash cuts off less than "
                 f"a chunk; more is damage), the rest unread")
    elif summary["complete"]:
        state = "yes"
    else:
        state = "no (truncated: read up to the last chunk)"
    print(f"complete    {state}")
    print(f"size        {summary['size_bytes']} bytes")
    if summary["profile"] != "surveynav":
        print(f"profile     {summary['profile']!r}: not a surveynav log (channels are shown as "
              f"found; process and smooth need surveynav's)")
    print(f"duration    {summary['duration_s']:.3f} s (host receive time)")
    if summary["gps_start_s"] is not None:
        print(f"GPS time    {summary['gps_start_s']:.3f} .. {summary['gps_end_s']:.3f} s")
    print(f"messages    {summary['messages']}")
    listed = summary["summary_messages"]
    if listed is not None and listed > summary["messages"]:
        print(f"damaged     read {summary['messages']} of the {listed} messages the file's "
              f"summary lists: records were damaged in place (`mcap recover` may save more)")
    if summary["damaged_chunks"]:
        print(f"damaged     {summary['damaged_chunks']} chunk(s) unreadable and skipped "
              f"(their messages are missing from the figures below)")
    print(f"{'channel':<10} {'messages':>9} {'samples':>8} {'rate/Hz':>9} {'bytes':>10} {'gaps':>5} "
          f"{'longest gap/s':>14}  time base")
    for name, c in summary["channels"].items():
        print(f"{name:<10} {c['messages']:>9} {c.get('samples', '-'):>8} {c['rate_hz']:>9.2f} "
              f"{c['bytes']:>10} {len(c['gaps']):>5} {c['longest_gap_s']:>14.3f}  {c['time_base']}")
    for name, c in summary["channels"].items():
        for start, length in c["gaps"][:10]:
            print(f"gap         {name}: {length:.3f} s at +{start:.3f} s ({c['time_base']} time)")


def run(args: argparse.Namespace) -> int:
    from ..service.loginfo import summarize

    summary = summarize(args.file, gap_s=args.gap)
    if args.json:
        print(json.dumps(summary))
    else:
        _print(summary)
    return 0
