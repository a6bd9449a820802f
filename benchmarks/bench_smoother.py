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

* ``model``: what the filter's own covariances predict for the drift, whatever the data: per
  window, forward sqrt(max sigma_h^2 in the window - sigma_h^2 where it opens), RTS sqrt(max
  sigma_h^2 in the window - the smaller sigma_h^2 of its two ends), rms over the windows
  (sigma_h^2 = sigma_N^2 + sigma_E^2). A ratio above 1/3 here means that no data consistent
  with the model lets the smoother meet the target on average.

``--white-dgps`` repeats every case with that correlated part set to zero (white DGPS noise
only, 0.3 m); ``--matched`` also runs white DGPS with the filter's R inflation for correlated
errors switched off (`gnss_pos_correlation_s = 0`), i.e. the 18-state model matched to the DGPS
data; ``--matched-vms`` matches the VMS too: the forward-speed sigma from the simulated
encoder's slip and quantization at the drive's mean speed (~0.012 m/s, where the default 0.05 m/s
allows for a real tyre's slip), the lateral/vertical one 0.01 m/s (the simulated wheel has none;
the default 0.1 m/s allows for a real car's side slip and suspension).

    .venv/bin/python benchmarks/bench_smoother.py [--seeds 1,2,3] [--white-dgps] [--matched]
                                                  [--matched-vms]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from surveynav.dataset import dataset_from_drive
from surveynav.nav.earth import ned_offset
from surveynav.nav.engine_config import EngineConfig
from surveynav.nav.smoother import SmootherMethod
from surveynav.outputs import postprocess as pp
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario
from surveynav.sim.vms_model import MOVING_M_S

PAPER_WINDOWS_S = ((180.0, 360.0), (540.0, 720.0))  # s after the drive starts
OUTAGE_S, PERIOD_S, FIRST_S = 60.0, 180.0, 120.0  # 60 s outages every 180 s, the first at 120 s
KEYS = ("outage_max_drift_m", "outage_max_chord_departure_m", "outage_max_error_growth_m",
        "outage_max_horizontal_rms_m", "vertical_rms_m")
LABELS = ("drift", "chord", "growth", "max err", "vert rms")
MODEL = "model_drift_m"  # the covariances' prediction (sigma_drift below)
TARGETS = KEYS[:3]  # the drift figures, to which the 1/3 applies
MATCHED_VMS = "white, R not inflated, VMS R of the encoder (all matched)"  # + matched_vms_overrides
DGPS_CASES = {  # label: (white DGPS errors, engine overrides)
    "as simulated": (False, ()),
    "white": (True, ()),
    "white, R not inflated (matched)": (True, (("gnss_pos_correlation_s", 0.0),)),
    MATCHED_VMS: (True, (("gnss_pos_correlation_s", 0.0),)),
}


def matched_vms_overrides(drive) -> tuple:
    """The VMS noise of the engine set to what the simulated encoder has (sim/vms_model.py), at
    the drive's mean moving speed v: slip, a random walk of the distance with 1-sigma
    (fraction * v + floor) * dt per sample at ``rate_hz``, gives over the engine's speed interval
    T a speed error of that sigma / sqrt(rate_hz * T); the count quantization (pulse q, the two
    ends' floors independent) adds q / sqrt(6) / T."""
    spec = drive.scenario.vms
    cfg_interval = EngineConfig().vms_update_interval_s  # s, the engine's speed interval
    ticks = drive.wheel
    dist = (ticks[-1].count - ticks[0].count) * spec.wheel_circumference_m / spec.pulses_per_rev
    moving_s = sum(1 for a, b in zip(ticks, ticks[1:]) if b.count != a.count) / spec.rate_hz
    v = dist / moving_s
    slip = (spec.slip_noise_fraction * v + spec.slip_noise_m_s * min(1.0, v / MOVING_M_S))
    slip /= math.sqrt(spec.rate_hz * cfg_interval)
    quant = spec.wheel_circumference_m / spec.pulses_per_rev / math.sqrt(6.0) / cfg_interval
    return (("vms_sigma_m_s", math.hypot(slip, quant)), ("vms_nhc_sigma_m_s", 0.01))


def sigma_drift(run, solutions, *, one_sided: bool) -> float | None:
    """The drift the covariances predict (docs above: ``model``), rms over the windows, m.
    ``one_sided``: the forward filter's, from where each window opens; else the smoother's,
    from the better-known of its two ends."""
    t = np.array([s.t for s in solutions])
    var = np.array([s.sigma_pos_ned[0] ** 2 + s.sigma_pos_ned[1] ** 2 for s in solutions])
    out = []
    for a, b in run.windows:
        a, b = a + run.t0, b + run.t0
        inside = (t >= a) & (t <= b)
        if not inside.any():
            continue
        i, j = np.searchsorted(t, a), min(np.searchsorted(t, b), len(t) - 1)
        ref = var[i] if one_sided else min(var[i], var[j])
        out.append(max(0.0, float(var[inside].max()) - ref))
    return math.sqrt(sum(out) / len(out)) if out else None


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
    smoothed = pp.smooth(run, SmootherMethod.RTS)
    fwd = pp.figures(run, run.forward)
    rts = pp.figures(run, smoothed)
    fwd[MODEL] = sigma_drift(run, run.forward, one_sided=True)
    rts[MODEL] = sigma_drift(run, smoothed, one_sided=False)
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


def window_geometry(drive, offset: float, windows) -> list[tuple[float, float, float]]:
    """Per window: (path length, largest distance from where the window opened, distance from
    there at its end), m, from the truth. A VMS-aided error from heading and scale factor errors
    is those errors times the displacement since the window opened, so where the end is much
    closer to the start than the middle, the fix that ends the window says little about the
    error in the middle: only the two-sided estimate of the error states is left to the smoother."""
    tr = drive.truth
    t0 = drive.imu[0].t
    out = []
    for a, b in windows:
        i = np.flatnonzero((tr.t >= t0 + offset + a) & (tr.t <= t0 + offset + b))
        if i.size < 2:
            continue
        ne = ned_offset(tr.lat[i[0]], tr.lon[i[0]], tr.h[i[0]], tr.lat[i], tr.lon[i], tr.h[i])[:, :2]
        r = np.hypot(ne[:, 0], ne[:, 1])
        out.append((float(np.sum(np.hypot(*np.diff(ne, axis=0).T))), float(r.max()), float(r[-1])))
    return out


def print_case(name: str, fwd: dict, rts: dict, ratios: dict) -> None:
    for key, label in zip((*KEYS, MODEL), (*LABELS, "model")):
        if fwd.get(key) is None or not fwd[key] or rts.get(key) is None:
            print(f"{name:<36} {label:<8} {'-':>9} {'-':>7}")
            continue
        ratio = rts[key] / fwd[key]
        verdict = ""
        if key in TARGETS:
            verdict = "<= 1/3 met" if ratio <= 1.0 / 3.0 else "> 1/3 not met"
            ratios.setdefault((name, label), []).append(ratio)
        elif key == MODEL:
            verdict = "(the covariances' prediction)"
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
    parser.add_argument("--matched-vms", action="store_true",
                        help="also run that with the VMS noise of the simulated encoder")
    args = parser.parse_args()
    seeds = [args.seed] if args.seed is not None else [int(x) for x in args.seeds.split(",")]
    dgps = ["as simulated"] + (["white"] if args.white_dgps else []) + (
        ["white, R not inflated (matched)"] if args.matched else []) + (
        [MATCHED_VMS] if args.matched_vms else [])
    for label in dgps:
        white, overrides = DGPS_CASES[label]
        ratios: dict = {}
        for seed in seeds:
            drive = scenario_drive(args.scenario, seed, white)
            ds = dataset_from_drive(drive)
            offset = drive.motion_start_t - drive.imu[0].t
            case_overrides = overrides + (matched_vms_overrides(drive) if label == MATCHED_VMS else ())
            drive_s = drive.imu[-1].t - drive.motion_start_t
            print(f"\nscenario {args.scenario}, seed {seed}, drive {drive_s:.0f} s, DGPS errors {label}"
                  + "".join(f", {k} = {v:.4g}" for k, v in case_overrides))
            print(f"{'case':<36} {'figure':<8} {'forward m':>9} {'RTS m':>7} {'RTS/fwd':>7}")
            for name, windows in cases_of(drive_s).items():
                if label == dgps[0]:
                    spans = windows.get("ins_vms_windows") or windows.get("gnss_outages")
                    print(f"{name:<36} windows: path / farthest from its start / end from its "
                          "start, m: " + ", ".join(f"{p:.0f} / {f:.0f} / {z:.0f}" for p, f, z in
                                                  window_geometry(drive, offset, spans)))
                fwd, rts, wall = case(ds, offset, overrides=case_overrides, **windows)
                print_case(name, fwd, rts, ratios)
                print(f"{'':<36} (wall {wall:.0f} s)")
        if len(seeds) > 1:
            print(f"\nRTS / forward over seeds {args.seeds}, DGPS errors {label} (worst = largest):")
            for (name, fig), r in ratios.items():
                met = sum(x <= 1.0 / 3.0 for x in r)  # for "model": predicted to be met
                print(f"  {name:<36} {fig:<7} {' '.join(f'{x:.2f}' for x in r)}   "
                      f"worst {max(r):.2f}, met on {met}/{len(r)} seeds")


if __name__ == "__main__":
    main()
