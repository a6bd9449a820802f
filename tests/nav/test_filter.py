"""The Kalman machinery: Joseph update, stacking, gating, inactive states."""

from __future__ import annotations

import numpy as np
import pytest

from surveynav.nav.filter import Block, ErrorStateFilter, chi2_thresholds, inv_small
from surveynav.nav.states import N_STATES


def _random_p(rng):
    m = rng.normal(size=(N_STATES, N_STATES))
    return m @ m.T + np.eye(N_STATES)


def _block(rng, m, kind="gnss"):
    H = rng.normal(size=(m, N_STATES))
    R = np.diag(rng.uniform(0.5, 2.0, m))
    return Block(rng.normal(size=m), H, R, kind)


def test_inv_small_matches_numpy():
    rng = np.random.default_rng(0)
    for m in (1, 2, 3, 6):
        a = rng.normal(size=(m, m))
        s = a @ a.T + np.eye(m)
        assert np.allclose(inv_small(s), np.linalg.inv(s))


def test_joseph_update_matches_textbook_and_stays_symmetric():
    rng = np.random.default_rng(1)
    f = ErrorStateFilter(np.ones(N_STATES), 0.9999)
    P0 = _random_p(rng)
    f.P = P0.copy()
    b = _block(rng, 3)
    dx = f.update([b])
    S = b.H @ P0 @ b.H.T + b.R
    K = P0 @ b.H.T @ np.linalg.inv(S)
    assert np.allclose(dx, K @ b.y)
    assert np.allclose(f.P, P0 - K @ S @ K.T)
    assert np.array_equal(f.P, f.P.T)
    assert np.linalg.eigvalsh(f.P).min() > 0


def test_stacked_update_equals_sequential_updates():
    """Kumagai 2002 eqs. (18)-(21): one stacked DGPS+VMS update = the two updates in sequence."""
    rng = np.random.default_rng(2)
    P0 = _random_p(rng)
    b1, b2 = _block(rng, 3), _block(rng, 3, "vms")
    f = ErrorStateFilter(np.ones(N_STATES), 0.9999)
    f.P = P0.copy()
    dx_stacked = f.update([b1, b2])
    p_stacked = f.P.copy()
    g = ErrorStateFilter(np.ones(N_STATES), 0.9999)
    g.P = P0.copy()
    dx1 = g.update([b1])
    # second update on the residual innovation, in closed loop (after feeding dx1 back)
    dx2 = g.update([Block(b2.y - b2.H @ dx1, b2.H, b2.R, "vms")])
    assert np.allclose(dx_stacked, dx1 + dx2)
    assert np.allclose(p_stacked, g.P)


def test_gate_rejects_outliers_at_the_chi_square_rate():
    rng = np.random.default_rng(3)
    f = ErrorStateFilter(np.ones(N_STATES) * 0.01, 0.99)
    H = np.zeros((3, N_STATES))
    H[:, :3] = np.eye(3)
    R = np.eye(3)
    S = H @ f.P @ H.T + R
    L = np.linalg.cholesky(S)
    n_rej = sum(not f.gate(Block(L @ rng.normal(size=3), H, R, "gnss"))[0] for _ in range(4000))
    assert 0.005 < n_rej / 4000 < 0.016  # 1 % expected
    assert not f.gate(Block(np.array([30.0, 0.0, 0.0]), H, R, "gnss"))[0]


def test_gated_update_keeps_the_good_block_when_one_is_an_outlier():
    rng = np.random.default_rng(4)
    f = ErrorStateFilter(np.ones(N_STATES), 0.9999)
    f.P = _random_p(rng)
    good = _block(rng, 3, "vms")
    bad = Block(np.array([1e4, 0.0, 0.0]), good.H, good.R, "gnss")
    P0 = f.P.copy()
    dx, results = f.gated_update([bad, good])
    assert [ok for ok, _ in results] == [False, True]
    g = ErrorStateFilter(np.ones(N_STATES), 0.9999)
    g.P = P0
    assert np.allclose(dx, g.update([good]))


def test_inactive_states_get_no_gain_and_no_noise():
    f = ErrorStateFilter(np.ones(N_STATES), 0.9999)
    active = np.ones(N_STATES, bool)
    active[9:12] = False
    f.reset(np.ones(N_STATES), active)
    rng = np.random.default_rng(5)
    phi = np.eye(N_STATES) + 0.01 * rng.normal(size=(N_STATES, N_STATES))
    f.propagate(phi, np.eye(N_STATES) * 0.1)
    assert np.all(f.P[9:12, :] == 0) and np.all(f.P[:, 9:12] == 0)
    dx = f.update([_block(rng, 3)])
    assert np.all(dx[9:12] == 0)


@pytest.mark.parametrize("p", [0.99, 0.9999])
def test_thresholds_are_chi_square_quantiles(p):
    from scipy.stats import chi2

    f = ErrorStateFilter(np.ones(N_STATES), p)
    assert f.thresholds[3] == pytest.approx(chi2.ppf(p, 3))


@pytest.mark.parametrize("p", [0.95, 0.99, 0.999, 0.9999])
def test_gate_thresholds_are_scipy_chi2_quantiles_exactly(p):
    from scipy.stats import chi2

    assert chi2_thresholds(p) == [0.0] + [float(chi2.ppf(p, m)) for m in range(1, 13)]
    assert chi2_thresholds(p, 4) == chi2_thresholds(p)[:5]
