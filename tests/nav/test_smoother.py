"""RTS smoothing of a closed-loop (feedback) error-state filter.

1. On a linear system the closed-loop filter plus the smoother's corrections must reproduce the
   optimal open-loop smoother exactly (the corrections' bookkeeping is right).
2. On a seeded short survey drive with a 30 s GNSS outage, the smoothed outage drift must be
   well below the forward filter's.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from surveynav.nav.smoother import ForwardRecord, corrections_at, rts

DT = 0.1
PHI = np.array([[1.0, DT], [0.0, 1.0]])
Q = 0.05 * np.array([[DT**3 / 3, DT**2 / 2], [DT**2 / 2, DT]])  # white-acceleration model
R = np.array([[0.5**2]])
H = np.array([[1.0, 0.0]])


def _simulate(rng, steps=400, outage=(150, 250)):
    truth = np.zeros((steps, 2))
    truth[0] = (0.0, 3.0)
    chol = np.linalg.cholesky(Q)
    for k in range(1, steps):
        truth[k] = PHI @ truth[k - 1] + chol @ rng.standard_normal(2)
    z = truth[:, 0] + 0.5 * rng.standard_normal(steps)
    has_z = np.ones(steps, bool)
    has_z[outage[0]:outage[1]] = False
    return truth, z, has_z


def _update(x, p, z):
    s = H @ p @ H.T + R
    k_gain = p @ H.T @ np.linalg.inv(s)
    return x + k_gain @ (z - H @ x), (np.eye(2) - k_gain @ H) @ p


def _closed_loop(z, has_z, x0_nominal, p0):
    """Feedback filter on the error ``nominal - truth``; returns its record and post-feedback
    nominal trajectory at each step."""
    nominal = x0_nominal.copy()
    p = p0.copy()
    rec = {name: [] for name in ("phi", "x_prior", "x_post", "p_prior", "p_post")}
    out = []
    for k in range(len(z)):
        if k > 0:
            nominal = PHI @ nominal  # free propagation of the corrected state
            p = PHI @ p @ PHI.T + Q
        x_prior = np.zeros(2)
        rec["phi"].append(PHI)
        rec["x_prior"].append(x_prior)
        rec["p_prior"].append(p)
        x = x_prior
        if has_z[k]:  # error measurement: nominal position - measured position
            x, p = _update(x, p, np.array([nominal[0] - z[k]]))
        rec["x_post"].append(x)
        rec["p_post"].append(p)
        out.append(nominal.copy())  # the pre-update nominal, which the correction refers to
        nominal = nominal - x  # feedback
    arrays = {k: np.array(v) for k, v in rec.items()}
    return ForwardRecord(t=np.arange(len(z)) * DT, **arrays), np.array(out)


def _open_loop_rts(z, has_z, x0, p0):
    xs_f, ps_f, xs_p, ps_p = [], [], [], []
    x, p = x0.copy(), p0.copy()
    for k in range(len(z)):
        if k > 0:
            x, p = PHI @ x, PHI @ p @ PHI.T + Q
        xs_p.append(x)
        ps_p.append(p)
        if has_z[k]:
            x, p = _update(x, p, np.array([z[k]]))
        xs_f.append(x)
        ps_f.append(p)
    xs = [xs_f[-1]]
    ps = ps_f[-1]
    for k in range(len(z) - 2, -1, -1):
        c = ps_f[k] @ PHI.T @ np.linalg.inv(ps_p[k + 1])
        xs.insert(0, xs_f[k] + c @ (xs[0] - xs_p[k + 1]))
        ps = ps_f[k] + c @ (ps - ps_p[k + 1]) @ c.T
    return np.array(xs_f), np.array(xs)


def test_closed_loop_rts_equals_open_loop_smoother():
    rng = np.random.default_rng(7)
    truth, z, has_z = _simulate(rng)
    x0, p0 = np.array([1.0, 2.5]), np.diag([4.0, 1.0])
    rec, nominal_pre = _closed_loop(z, has_z, x0, p0)
    sm = rts(rec)
    # smoothed state at step k = pre-update nominal minus the smoothed error estimate
    delta, _ = corrections_at(sm, rec.t)
    smoothed_closed = nominal_pre - (rec.x_post + delta)
    forward_open, smoothed_open = _open_loop_rts(z, has_z, x0, p0)
    np.testing.assert_allclose(smoothed_closed, smoothed_open, atol=1e-9)
    forward_closed = nominal_pre - rec.x_post
    np.testing.assert_allclose(forward_closed, forward_open, atol=1e-9)
    # and the outage drift shrinks
    gap = slice(150, 250)
    fwd_err = np.abs(forward_closed[gap, 0] - truth[gap, 0]).max()
    smo_err = np.abs(smoothed_closed[gap, 0] - truth[gap, 0]).max()
    assert smo_err < fwd_err / 3.0


def test_interpolation_between_steps():
    rng = np.random.default_rng(3)
    _, z, has_z = _simulate(rng, steps=50, outage=(20, 30))
    rec, _ = _closed_loop(z, has_z, np.array([0.0, 3.0]), np.eye(2))
    sm = rts(rec)
    mid = 0.5 * (rec.t[10] + rec.t[11])
    delta, k = corrections_at(sm, np.array([rec.t[10], mid, -1.0]))
    assert k[1] == 10
    np.testing.assert_allclose(delta[0], sm.delta_post[10])
    np.testing.assert_allclose(delta[1], 0.5 * (sm.delta_post[10] + sm.delta_prior[11]))
    np.testing.assert_allclose(delta[2], 0.0)


def test_backward_filter_from_two_filter_identity():
    """The backward estimate equals a genuine backward filter away from the end of the record."""
    from surveynav.nav.smoother import backward_from_smoothed

    rng = np.random.default_rng(11)
    truth, z, has_z = _simulate(rng, steps=300, outage=(100, 150))
    rec, nominal_pre = _closed_loop(z, has_z, np.array([0.5, 3.0]), np.diag([4.0, 1.0]))
    back = backward_from_smoothed(rec, rts(rec))
    est = nominal_pre - back.x  # backward estimate of the state at each step
    # a backward information filter on the open-loop model, from a diffuse end
    phi_inv = np.linalg.inv(PHI)
    info, vec = np.zeros((2, 2)), np.zeros(2)
    ref = np.empty((300, 2))
    for k in range(299, -1, -1):
        if has_z[k]:
            info = info + H.T @ np.linalg.inv(R) @ H
            vec = vec + (H.T @ np.linalg.inv(R) @ np.array([z[k]]))
        ref[k] = np.linalg.pinv(info) @ vec if k < 290 else np.nan
        # predict to k-1: x_{k-1} = Phi^-1 (x_k - w)
        cov = np.linalg.pinv(info) if np.linalg.matrix_rank(info) == 2 else np.eye(2) * 1e9
        cov = phi_inv @ (cov + Q) @ phi_inv.T
        mean = phi_inv @ (np.linalg.pinv(info) @ vec) if np.linalg.matrix_rank(info) == 2 else np.zeros(2)
        info = np.linalg.inv(cov)
        vec = info @ mean
    np.testing.assert_allclose(est[:250, 0], ref[:250, 0], atol=0.05)


@functools.lru_cache(maxsize=None)
def _short_run(markov_sigma_m: float | None = None, use_odometer: bool = True):
    """The seeded `short` drive with a 30 s GNSS outage, run forward with history, and its truth.

    ``markov_sigma_m`` replaces the DGPS error's Gauss-Markov part (0.7 m, tau 100 s), which no
    smoother can remove because the filter does not model it.
    """
    import dataclasses

    from surveynav.dataset import dataset_from_drive
    from surveynav.outputs import postprocess as pp
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    scenario = load_scenario("short")
    if markov_sigma_m is not None:
        gnss = dataclasses.replace(scenario.gnss, position_markov_sigma_m=markov_sigma_m)
        scenario = dataclasses.replace(scenario, gnss=gnss)
    drive = simulate(scenario, seed=3)
    offset = drive.motion_start_t - drive.imu[0].t
    outage = ((offset + 15.0, offset + 45.0),)
    try:
        return pp.run_dataset(dataset_from_drive(drive),
                              pp.RunOptions(gnss_outages=outage, progress=False,
                                            use_odometer=use_odometer),
                              record_history=True)
    except NotImplementedError:
        pytest.skip("the engine is not implemented yet")


def _drift(run):
    from surveynav.nav.smoother import SmootherMethod
    from surveynav.outputs import postprocess as pp

    smoothed = pp.smooth(run, SmootherMethod.RTS)
    fwd, rts = pp.figures(run, run.forward), pp.figures(run, smoothed)
    return fwd, rts, smoothed


def test_rts_shrinks_outage_drift_on_a_short_drive():
    """DGPS errors as simulated (Gauss-Markov 0.7 m, tau 100 s): that correlated error is a floor
    neither filter can see through, so the test bounds the drift the outage itself caused (growth
    of the error over its value at the outage start) and only checks that the largest error
    does not get worse by more than the DGPS error's size."""
    run = _short_run()
    fwd, rts, smoothed = _drift(run)
    assert fwd["outage_max_error_growth_m"] > 0.05
    assert rts["outage_max_error_growth_m"] < fwd["outage_max_error_growth_m"] / 2.0
    assert rts["outage_max_horizontal_rms_m"] < fwd["outage_max_horizontal_rms_m"] + 0.7
    # the smoothed 1-sigma is below the forward one everywhere
    for i in range(0, len(smoothed), 500):
        assert smoothed[i].sigma_pos_ned[0] <= run.forward[i].sigma_pos_ned[0] + 1e-9


def test_rts_cuts_outage_drift_with_white_dgps_errors():
    """With white DGPS errors the smoother beats the forward filter on every figure."""
    run = _short_run(markov_sigma_m=0.0)
    fwd, rts, smoothed = _drift(run)
    assert rts["outage_max_horizontal_rms_m"] < fwd["outage_max_horizontal_rms_m"] / 2.0
    assert rts["outage_max_error_growth_m"] < fwd["outage_max_error_growth_m"] / 2.0
    assert rts["horizontal_rms_m"] < fwd["horizontal_rms_m"]
    # the vertical too (a wrong sign or pairing on the DH state would make it worse, as the
    # correlated DGPS error of the paper scenario can: see docs/outputs.md)
    assert rts["vertical_rms_m"] < fwd["vertical_rms_m"]
    # and the smoothed sigmas are honest: rms(error / sigma) per NED axis near 1 (STYLE habit 9)
    from surveynav.evaluate import errors_ned
    from surveynav.solution_io import to_arrays

    arrays = to_arrays(smoothed)
    mask, err = errors_ned(arrays, run.dataset.truth)
    sigma = np.array([s.sigma_pos_ned for s in smoothed])[mask]
    moving = arrays.t[mask] >= run.dataset.config.motion_start_t
    z_rms = np.sqrt(np.mean((err[moving] / sigma[moving]) ** 2, axis=0))
    assert np.all((z_rms > 0.2) & (z_rms < 2.5)), z_rms


def test_chord_drift_keeps_the_forward_filters_free_inertial_drift():
    """The chord figure (evaluate.outage_drift) must not hide the forward filter's drift: with the
    VMS off (free inertial in the 30 s outage) it is at least the forward filter's growth, and
    the smoother's is under a third of it (DGPS errors as simulated)."""
    run = _short_run(use_odometer=False)
    fwd, rts, _ = _drift(run)
    assert fwd["outage_max_chord_departure_m"] >= 0.9 * fwd["outage_max_error_growth_m"] > 0.3
    assert rts["outage_max_chord_departure_m"] < fwd["outage_max_chord_departure_m"] / 3.0
    row = fwd["outages"][0]
    assert row["chord_departure_m"] == pytest.approx(fwd["outage_max_chord_departure_m"])


def test_rts_consistent_and_below_forward_mid_outage_with_a_matched_model():
    """White DGPS errors and no R inflation (the 18-state model matched to the data), two seeds
    of the short drive, free inertial in the outage: the smoothed horizontal error is inside its
    own sigma (time-averaged 2-dof NEES of the north/east pair with the diagonal sigmas between
    0.3 and 4, 2 being consistent: the epochs are too correlated in time for a chi-square
    interval of the mean; measured 1.35) and, in the middle of
    the outage, well below the forward filter's (rms over the seeds under half)."""
    import dataclasses

    from surveynav.dataset import dataset_from_drive
    from surveynav.evaluate import errors_ned
    from surveynav.nav.smoother import SmootherMethod
    from surveynav.outputs import postprocess as pp
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario
    from surveynav.solution_io import to_arrays

    scenario = load_scenario("short")
    scenario = dataclasses.replace(
        scenario, gnss=dataclasses.replace(scenario.gnss, position_markov_sigma_m=0.0))
    nees, mid_fwd, mid_rts = [], [], []
    for seed in (3, 4):
        drive = simulate(scenario, seed=seed)
        offset = drive.motion_start_t - drive.imu[0].t
        a, b = offset + 15.0, offset + 45.0
        run = pp.run_dataset(dataset_from_drive(drive), pp.RunOptions(
            gnss_outages=((a, b),), progress=False, use_odometer=False,
            engine_overrides=(("gnss_pos_correlation_s", 0.0),)), record_history=True)
        for sols, mid in ((run.forward, mid_fwd), (pp.smooth(run, SmootherMethod.RTS), mid_rts)):
            arrays = to_arrays(sols)
            mask, err = errors_ned(arrays, run.dataset.truth)
            t = arrays.t[mask]
            i_mid = int(np.argmin(np.abs(t - (run.t0 + 0.5 * (a + b)))))
            mid.append(float(np.hypot(*err[i_mid, :2])))
            if mid is mid_rts:
                sigma = np.array([s.sigma_pos_ned for s in sols])[mask]
                moving = t >= run.dataset.config.motion_start_t
                nees.append(np.sum((err[moving, :2] / sigma[moving, :2]) ** 2, axis=1))
    nees_mean = float(np.mean(np.concatenate(nees)))
    print(f"NEES {nees_mean:.2f}, mid-outage forward {mid_fwd}, RTS {mid_rts}")
    assert 0.3 < nees_mean < 4.0, nees_mean  # 2 = consistent; the IMU-rate epochs are correlated
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    assert rms(mid_rts) < rms(mid_fwd) / 2.0, (mid_fwd, mid_rts)


def test_smooth_command_json_keys(tmp_path):
    """`smooth` on a data set folder writes the keys of `process`."""
    import json

    from surveynav.cli import main
    from surveynav.dataset import write_dataset
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    folder = tmp_path / "ds"
    write_dataset(simulate(load_scenario("short"), seed=3), folder)
    out_json = tmp_path / "smooth.json"
    assert main(["smooth", str(folder), "--json", str(out_json), "--no-progress",
                 "--gnss-outages", "80:100"]) == 0
    report = json.loads(out_json.read_text())
    assert main(["process", str(folder), "--json", str(tmp_path / "process.json"),
                 "--no-progress", "--gnss-outages", "80:100"]) == 0
    assert set(json.loads((tmp_path / "process.json").read_text())) <= set(report)
    assert report["method"] == "rts" and "forward" in report
    # the forward block has every figure the smoothed block has, growth metric included
    figures = set(report) - {"dataset", "strategy", "odometer", "solution_csv", "input", "method",
                             "forward"}
    assert "outage_max_error_growth_m" in figures
    assert set(report["forward"]) == figures
    assert report["forward"]["outage_max_error_growth_m"] is not None
    assert (folder / "solution_rts.csv").exists()


def test_vectorized_corrections_match_the_filters_feedback():
    """`apply`'s array maths against `correct_solution` (the engine's own correct_nav)."""
    from surveynav.nav.smoother import correct_solution, corrected_arrays
    from surveynav.types import NavMode, Solution

    rng = np.random.default_rng(5)
    sols, deltas = [], []
    for _ in range(20):
        sols.append(Solution(
            t=0.0, lat=rng.uniform(-1.2, 1.2), lon=rng.uniform(-3, 3), h=rng.uniform(-50, 2000),
            vel_ned=tuple(rng.normal(0, 10, 3)), roll=rng.normal(0, 0.1),
            pitch=rng.normal(0, 0.1), heading=rng.uniform(0, 2 * np.pi),
            sigma_pos_ned=(1, 1, 1), sigma_vel_ned=(1, 1, 1), sigma_att=(1, 1, 1),
            mode=NavMode.INS_ONLY, wander_angle=rng.uniform(-np.pi, np.pi)))
        d = np.zeros(18)
        d[:9] = np.concatenate([rng.normal(0, 5, 2), rng.normal(0, 0.5, 3), rng.normal(0, 2e-3, 3),
                                rng.normal(0, 3, 1)])
        deltas.append(d)
    fast = corrected_arrays(sols, np.array(deltas))
    for i, (sol, d) in enumerate(zip(sols, deltas)):
        exact = correct_solution(sol, d)
        assert fast["lat"][i] == pytest.approx(exact.lat, abs=2e-9)  # 1 cm
        assert fast["lon"][i] == pytest.approx(exact.lon, abs=2e-9 / np.cos(sol.lat))
        assert fast["h"][i] == pytest.approx(exact.h, abs=1e-3)
        np.testing.assert_allclose(fast["vel"][i], exact.vel_ned, atol=1e-4)
        for key in ("roll", "pitch"):
            assert fast[key][i] == pytest.approx(getattr(exact, key), abs=5e-6)
        err = (fast["heading"][i] - exact.heading + np.pi) % (2 * np.pi) - np.pi
        assert abs(err) < 5e-6


def test_vectorized_sigmas_match():
    from surveynav.nav.smoother import _sigmas, sigma_arrays

    rng = np.random.default_rng(2)
    a = rng.normal(size=(4, 18, 18))
    p = a @ a.transpose(0, 2, 1)
    kk = np.array([0, 3, 1, 3])
    wander, heading = rng.uniform(-3, 3, 4), rng.uniform(0, 6, 4)
    fast = sigma_arrays(p, kk, wander, heading)
    for i in range(4):
        slow = _sigmas(p[kk[i]], wander[i], heading[i])
        for f, s in zip(fast, slow):
            np.testing.assert_allclose(f[i], s, rtol=1e-12)


def test_no_information_crosses_a_covariance_reset():
    """The `previous` strategy re-initializes P: smoothing stops there, the backward estimate
    before it keeps to what it saw and stays finite."""
    import dataclasses

    from surveynav.nav.smoother import backward_from_smoothed

    rng = np.random.default_rng(9)
    _, z, has_z = _simulate(rng, steps=200, outage=(80, 120))
    rec, _ = _closed_loop(z, has_z, np.array([0.0, 3.0]), np.eye(2))
    reset = np.zeros(len(rec), bool)
    reset[100] = True
    rec = dataclasses.replace(rec, reset=reset)
    sm = rts(rec)
    np.testing.assert_array_equal(sm.x[99], rec.x_post[99])
    back = backward_from_smoothed(rec, sm)
    assert np.all(np.isfinite(back.x)) and np.abs(back.x).max() < 50.0
