"""`surveynav experiment paper`: Kumagai 2002's switching experiment on simulated drives."""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from .argtypes import output_dir, positive_seconds

HELP = "reproduce an experiment (paper: Kumagai 2002)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=("paper",), help="which experiment (paper: Kumagai 2002, Figs. 7-9)")
    parser.add_argument("--seeds", type=int, default=1, metavar="N", help="seeds 1..N (default: 1)")
    parser.add_argument("--out", default="runs/experiment", metavar="DIR", type=output_dir,
                        help="folder for metrics.json and the figures (default: runs/experiment)")
    parser.add_argument("--scenario", default=None, metavar="NAME|FILE",
                        help="scenario to simulate instead of the built-in 'paper'")
    parser.add_argument("--windows", default=None, metavar="A:B,...",
                        help="INS/VMS windows, s after the drive starts (default: 180:360,540:720)")
    parser.add_argument("--duration", type=positive_seconds, default=None, metavar="S", help="cut the drive after S s")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="progress bars on stderr (default: on; one line per seed with --jobs > 1)")
    parser.add_argument("--jobs", type=int, default=None, metavar="J",
                        help="seeds run in J processes (default: one per CPU, at most one per seed)")


def run(args: argparse.Namespace) -> int:
    from .. import experiment as ex
    from ..errors import ConfigError
    from ..experiment_plots import write_figures
    from ..sim.scenario import load_scenario
    from .process import parse_windows
    if args.seeds < 1:
        raise ConfigError("--seeds", "--seeds", args.seeds, "must be at least 1")
    windows = parse_windows(args.windows, "--windows") if args.windows else ex.PAPER_WINDOWS_S
    scenario = load_scenario(args.scenario or args.name)
    out = Path(args.out)
    began = time.perf_counter()
    seeds = list(range(1, args.seeds + 1))
    jobs = args.jobs if args.jobs is not None else min(len(seeds), os.cpu_count() or 1)
    runs = ex.run_seeds(scenario, seeds, windows, args.duration, jobs=max(1, jobs), progress=args.progress)
    metrics = ex.aggregate(runs)
    metrics = {"experiment": args.name, "scenario": scenario.name, "seeds": list(range(1, args.seeds + 1)),
               "windows_s": [list(w) for w in windows], "after_switch_s": ex.AFTER_SWITCH_S, **metrics}
    targets = ex.check_targets(metrics)
    per_seed_ok = ex.seeds_meeting(metrics)
    metrics["targets"] = [{"metric": n, "value": v, "limit": lim, "met": ok, "seeds_meeting": per_seed_ok[n]}
                          for n, v, lim, ok in targets]
    metrics["wall_s"] = time.perf_counter() - began
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    figures = write_figures(runs[0], windows, out)
    print(ex.table(metrics, args.seeds))
    print()
    for name, value, limit, ok in targets:
        shown = "-" if value is None else f"{value:.3f}"
        print(f"target {name:<44} {shown:>10} {limit:>12}  {'met' if ok else 'NOT met'}"
              f"  ({per_seed_ok[name]}/{args.seeds} seeds)")
    print(f"\nwrote {out / 'metrics.json'}, " + ", ".join(p.name for p in figures))
    return 0
