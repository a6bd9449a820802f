"""Outage drift of the forward filter against the RTS smoother (issue 6: smoothed <= forward / 3).

Cases on the simulated `paper` drive: the paper's two 180 s INS/VMS windows (180-360 s and
540-720 s after the drive starts), and 60 s GNSS outages every 180 s, with the VMS and without it
(free inertial in the outages). Figures per case (the JSON keys of `process` and `smooth`,
docs/outputs.md):

* ``drift``: `outage_max_drift_m`, per window the smaller of the two below (the same rule for
  both estimators: each is judged by the reference that favours it), rms over the windows;
* ``chord``: `outage_max_chord_departure_m`, the rms over the windows of each window's largest
  departure of the horizontal error from the straight line between its values before the window
  and once DGPS is back (10 s after); the drift the outage added beyond the DGPS error at its
  two ends (for the forward filter it also counts the change of its DGPS-aided error between
  the two ends, which it could not know inside the window);
* ``growth``: `outage_max_error_growth_m`, the same for the growth of the error over its value
  when the window opened; for a smoother it also counts the change of the (unmodelled,
  Gauss-Markov 0.7 m, 100 s) DGPS error between the two ends;
* ``max err``: `outage_max_horizontal_rms_m`, each window's largest horizontal error against
  truth, DGPS error included;
* ``vert rms``: `vertical_rms_m` over the whole drive, where that same unmodelled error can leave
  the RTS solution worse than the forward one (docs/outputs.md).

``--white-dgps`` repeats every case with that correlated part set to zero (white DGPS noise
only, 0.3 m); ``--matched`` also runs white DGPS with the filter's R inflation for correlated
errors switched off (`gnss_pos_correlation_s = 0`), i.e. the 18-state model matched to the data.

    .venv/bin/python benchmarks/bench_smoother.py [--seeds 1,2,3] [--white-dgps] [--matched]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from surveynav.dataset import dataset_from_drive
from surveynav.nav.smoother import SmootherMethod
from surveynav.outputs import postprocess as pp
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario

PAPER_WINDOWS_S = ((180.0, 360.0), (540.0, 720.0))  # s after the drive starts
OUTAGE_S, PERIOD_S, FIRST_S = 60.0, 180.0, 120.0  # 60 s outages every 180 s, the first at 120 s
KEYS = ("outage_max_drift_m", "outage_max_chord_departure_m", "outage_max_error_growth_m",
        "outage_max_horizontal_rms_m", "vertical_rms_m")
LABELS = ("drift", "chord", "growth", "max err", "vert rms")
TARGETS = KEYS[:3]  # the drift figures, to which the 1/3 applies
DGPS_CASES = {  # label: (white DGPS errors, engine overrides)
    "as simulated": (False, ()),
    "white": (True, ()),
    "white, R not inflated (matched)": (True, (("gnss_pos_correlation_s", 0.0),)),
}


def periodic_outages(drive_s: float) -> tuple[tuple[float, float], ...]:
    out, start = [], FIRST_S
    while start + OUTAGE_S <= drive_s - 30.0:
        out.append((start, start + OUTAGE_S))
        start += PERIOD_S
    return tuple(out)


def case(ds, offset: float, use_odometer: bool = True, overrides=(),
         **windows) -> tuple[dict, dict, float]:
    """Forward and RTS figures and the wall time for one set of windows (s after drive start)."""
    shifted = {k: tuple((a + offset, b + offset) for a, b in v) for k, v in windows.items()}
    began = time.perf_counter()
    run = pp.run_dataset(ds, pp.RunOptions(progress=False, use_odometer=use_odometer,
                                           engine_overrides=overrides, **shifted),
                         record_history=True)
    fwd = pp.figures(run, run.forward)
    rts = pp.figures(run, pp.smooth(run, SmootherMethod.RTS))
    return fwd, rts, time.perf_counter() - began


def scenario_drive(name: str, seed: int, white: bool):
    scenario = load_scenario(name)
    if white:
        gnss = dataclasses.replace(scenario.gnss, position_markov_sigma_m=0.0)
        scenario = dataclasses.replace(scenario, gnss=gnss)
    return simulate(scenario, seed=seed)


def cases_of(drive_s: float) -> dict:
    outages = periodic_outages(drive_s)
    return {
        "INS/VMS windows 180-360, 540-720 s": dict(ins_vms_windows=PAPER_WINDOWS_S),
        "GNSS outages 60 s / 180 s, INS/VMS": dict(gnss_outages=outages),
        "GNSS outages 60 s / 180 s, INS only": dict(gnss_outages=outages, use_odometer=False),
    }


def print_case(name: str, fwd: dict, rts: dict, ratios: dict) -> None:
    for key, label in zip(KEYS, LABELS):
        if fwd.get(key) is None or not fwd[key] or rts.get(key) is None:
            print(f"{name:<36} {label:<8} {'-':>9} {'-':>7}")
            continue
        ratio = rts[key] / fwd[key]
        verdict = ""
        if key in TARGETS:
            verdict = "<= 1/3 met" if ratio <= 1.0 / 3.0 else "> 1/3 not met"
            ratios.setdefault((name, label), []).append(ratio)
        print(f"{name:<36} {label:<8} {fwd[key]:>9.3f} {rts[key]:>7.3f} {ratio:>7.3f}  {verdict}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1", help="comma-separated seeds (default 1)")
    parser.add_argument("--seed", type=int, help="one seed (same as --seeds N)")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--white-dgps", action="store_true",
                        help="also run with the DGPS error's correlated part set to zero")
    parser.add_argument("--matched", action="store_true",
                        help="also run white DGPS with gnss_pos_correlation_s = 0")
    args = parser.parse_args()
    seeds = [args.seed] if args.seed is not None else [int(x) for x in args.seeds.split(",")]
    dgps = ["as simulated"] + (["white"] if args.white_dgps else []) + (
        ["white, R not inflated (matched)"] if args.matched else [])
    for label in dgps:
        white, overrides = DGPS_CASES[label]
        ratios: dict = {}
        for seed in seeds:
            drive = scenario_drive(args.scenario, seed, white)
            ds = dataset_from_drive(drive)
            offset = drive.motion_start_t - drive.imu[0].t
            drive_s = drive.imu[-1].t - drive.motion_start_t
            print(f"\nscenario {args.scenario}, seed {seed}, drive {drive_s:.0f} s, DGPS errors {label}")
            print(f"{'case':<36} {'figure':<8} {'forward m':>9} {'RTS m':>7} {'RTS/fwd':>7}")
            for name, windows in cases_of(drive_s).items():
                fwd, rts, wall = case(ds, offset, overrides=overrides, **windows)
                print_case(name, fwd, rts, ratios)
                print(f"{'':<36} (wall {wall:.0f} s)")
        if len(seeds) > 1:
            print(f"\nRTS / forward over seeds {args.seeds}, DGPS errors {label} (worst = largest):")
            for (name, fig), r in ratios.items():
                met = sum(x <= 1.0 / 3.0 for x in r)
                print(f"  {name:<36} {fig:<7} {' '.join(f'{x:.2f}' for x in r)}   "
                      f"worst {max(r):.2f}, met on {met}/{len(r)} seeds")


if __name__ == "__main__":
    main()
