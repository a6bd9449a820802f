"""``surveynav demo``: stand-ins + daemon in one process, a live status line, a truth summary."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from ..settings import load_settings
from ..sim.drive import SimDrive
from ..types import Solution
from .daemon import Daemon
from .demo_rig import DemoPlan, DemoRig
from .status import status_line


@dataclass
class DemoResult:
    exit_code: int
    log_files: list[Path]
    solutions: list[Solution] = field(default_factory=list)
    messages: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    last_status: dict | None = None
    rig: DemoRig | None = None  # the stand-ins' plan and drive: the played samples, the truth
    shutdown_s: float | None = None  # s, the daemon's stop at the end (sources, outputs, log)


class _Console:
    """The live status line: rewritten in place on a terminal, one line a second otherwise."""

    def __init__(self, out: TextIO | None, live: bool) -> None:
        self.out, self.live = out, live and out is not None
        self.tty = bool(self.live and getattr(out, "isatty", lambda: False)())
        self.last_msg: dict | None = None

    def solution(self, _sol: Solution, msg: dict) -> None:
        self.last_msg = msg

    def status(self, msg: dict) -> None:
        if not self.live:
            return
        line = status_line(msg, self.last_msg)
        if self.tty:
            self.out.write("\r\033[K" + line[:200])
        else:
            self.out.write(line + "\n")
        self.out.flush()

    def say(self, text: str) -> None:
        if self.out is not None:
            if self.tty:
                self.out.write("\r\033[K")
            self.out.write(text + "\n")
            self.out.flush()


def run_demo_sync(config: str | Path, plan: DemoPlan, *, live: bool = True,
                  out: TextIO | None = None) -> DemoResult:
    """:func:`run_demo` on a fresh event loop (for the command line)."""
    import asyncio

    return asyncio.run(run_demo(config, plan, live=live, out=out))


async def run_demo(config: str | Path, plan: DemoPlan, *, live: bool = True,
                   out: TextIO | None = None, drive: SimDrive | None = None) -> DemoResult:
    """Stand-ins and daemon for ``plan``; ``drive``: the plan's drive if simulated already
    (:func:`~.demo_rig.simulate_plan`)."""
    settings = load_settings(config)
    console = _Console(out, live)
    if drive is None:
        console.say(f"surveynav demo: simulating the '{plan.scenario}' drive (seed {plan.seed}) ...")
    rig = DemoRig(settings, plan, drive)
    rig.open()
    solutions: list[Solution] = []
    messages: list[dict] = []

    def on_solution(sol: Solution, msg: dict) -> None:
        solutions.append(sol)
        messages.append(msg)
        console.solution(sol, msg)

    def on_started(daemon: Daemon) -> None:
        rig.start()
        if daemon.rawlog is not None:
            for msg in rig.truth_messages():
                daemon.rawlog.write_json("truth", msg, msg["t"][-1])

    daemon = Daemon(settings, pps_source=rig.pps, on_solution=on_solution,
                    on_status=console.status, on_started=on_started,
                    extra_metadata={"surveynav.demo": {
                        "scenario": plan.scenario, "seed": str(plan.seed),
                        "start_offset_s": str(plan.start_offset_s),
                        "duration_s": str(plan.duration_s)}})
    console.say(f"publishing on {daemon.publisher.bound} (try: surveynav listen); "
                f"playing {plan.duration_s:.0f} s in real time")
    lead = max(0.0, (rig.host0 - time.monotonic_ns()) / 1e9)
    try:
        code = await daemon.run(plan.duration_s + lead)
    finally:
        rig.stop()
    files = list(daemon.rawlog.files) if daemon.rawlog is not None else []
    summary = summarize_errors(solutions, rig)
    console.say(_summary_text(summary, files, daemon.last_status, daemon.shutdown_s))
    return DemoResult(code, files, solutions, messages, summary, daemon.last_status, rig,
                      daemon.shutdown_s)


def summarize_errors(solutions: list[Solution], rig: DemoRig) -> dict:
    """Errors of the published solutions against the simulator's truth (moving part)."""
    if not solutions:
        return {"solutions": 0}
    from ..evaluate import evaluate

    result = evaluate(solutions, rig.drive.truth, outages=(),
                      motion_start_t=rig.drive.motion_start_t)
    modes: dict[str, int] = {}
    for s in solutions:
        modes[s.mode.value] = modes.get(s.mode.value, 0) + 1
    result = dict(result)
    result["solutions"] = len(solutions)
    result["modes"] = modes
    result["final_sigma_h_m"] = math.hypot(*solutions[-1].sigma_pos_ned[:2])
    return result


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v)


def _summary_text(summary: dict, files: list[Path], status: dict | None,
                  shutdown_s: float | None = None) -> str:
    lines = ["", "surveynav demo: summary against the simulator's truth"]
    if summary.get("solutions", 0) == 0:
        lines.append("  no solutions: the run ended before the static alignment did (its length is "
                     "align_s in the config's [filter]; play a longer --duration)")
    for key in ("solutions", "horizontal_rms_m", "vertical_rms_m", "cep50_m",
                "horizontal_max_m", "final_sigma_h_m", "modes"):
        if key in summary:
            lines.append(f"  {key:<20} {_fmt(summary[key])}")
    if status is not None:
        rates = ", ".join(f"{n} {s['rate_hz']:.1f} Hz ({s['drops']} drops, {s['bad_frames']} bad)"
                          for n, s in status["sensors"].items())
        lines.append(f"  sensors              {rates}")
        lines.append(f"  time sync            {status['time_sync']['state']} "
                     f"(residual {status['time_sync']['residual_rms_us']} us rms)")
    if shutdown_s is not None:
        lines.append(f"  stop                 {shutdown_s:.2f} s (sources, outputs and log closed; "
                     "the service allows 2 s after SIGTERM)")
    for f in files:
        lines.append(f"  log                  {f}  (surveynav log info {f}; surveynav process {f})")
    return "\n".join(lines)
