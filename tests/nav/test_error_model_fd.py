"""A(t) entry by entry: the Jacobian of the continuous wander-frame dynamics, by central finite
differences through the filter's own error definitions (``correct_nav`` / ``nav_error``).

The mechanization test (test_error_model.py) checks A by what it predicts over 1-60 s, to 5 %;
that cannot see the small couplings (through the radii, the position's Earth-rate error and the
transport rate), which move the error by less than that. Here every entry is checked to 1e-3
of its value, or, for entries that are zero or below what the differences resolve, against a
floor set by that resolution (one per block of rows and columns, about ten times the noise of
the differences and ten times below the smallest non-zero entry of the block).

The reference dynamics are written here from the textbook equations, independently of
``error_model``: ``dC_nb/dt = C_nb [w_ib x] - [(w_ie + rho) x] C_nb``,
``dv/dt = C_nb f + g - (2 w_ie + rho) x v``, ``dC_en/dt = C_en [rho x]``, ``dh/dt = -v_z``,
with ``rho = J F_c v_h`` and normal gravity at the latitude and height, integrated over +-TAU by
the midpoint rule. Two entries of A are documented approximations (docs/filter.md section 2):
``A[DVZ, DRX/DRY]`` leaves out the latitude dependence of gravity and ``A[DVZ, DH]`` is the
spherical ``2 g / R``; they are checked against those bounds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from surveynav.nav import earth
from surveynav.nav import error_model as em
from surveynav.nav.rotation import rotvec_to_dcm
from surveynav.nav.states import S
from surveynav.nav.strapdown import nav_state_from_geodetic

TAU_NAV, TAU_BIAS = 0.1, 0.01  # s, half-span of the time differences (see the bias columns)
# state steps of the differences: m, m/s, rad, m; accelerometer m/s^2, gyro rad/s
STEP = np.array([300, 300, 1, 1, 1, 1e-3, 1e-3, 1e-3, 300, 0, 0, 0, 1e-2, 1e-2, 1e-2, 1e-4, 1e-4, 1e-4])
POS, VEL, TILT = [S.DRX, S.DRY, S.DH], [S.DVX, S.DVY, S.DVZ], [S.DTX, S.DTY, S.DTZ]
ACC, GYR = list(range(12, 15)), list(range(15, 18))


def _floors() -> np.ndarray:
    """Resolution floor per block (rows: the nine navigation errors; columns: all 18)."""
    fl = np.zeros((9, 18))
    for rows, cols, value in [
        (POS, POS, 4e-11), (POS, VEL, 2e-8), (POS, TILT, 1e-5), (POS, ACC + GYR, 1e-6),
        (VEL, [S.DRX, S.DRY], 1e-12), (VEL, [S.DH], 3e-14), (VEL, VEL, 1e-9), (VEL, TILT, 1e-6),
        (VEL, ACC, 1e-7), (VEL, GYR, 1e-4),
        (TILT, [S.DRX, S.DRY], 1e-13), (TILT, [S.DH], 1e-17), (TILT, VEL, 1e-14),
        (TILT, TILT, 1e-11), (TILT, ACC, 1e-8), (TILT, GYR, 1e-8),
    ]:
        fl[np.ix_(rows, cols)] = value
    return fl


def _step(nav, w_ib, f_b, tau):
    """The true dynamics over tau (may be negative), rates taken at the midpoint."""
    def advance(n0, at, t):
        f11, f12, f22 = at.curvature()
        v = at.vel_n
        rho = np.array([f12 * v[0] + f22 * v[1], -(f11 * v[0] + f12 * v[1]), 0.0])
        w_ie = at.earth_rate_n()
        g = np.array([0.0, 0.0, earth.gravity(at.lat(), at.h)])
        n = n0.copy()
        n.mat_nb = rotvec_to_dcm(-(w_ie + rho) * t) @ n0.mat_nb @ rotvec_to_dcm(w_ib * t)
        n.vel_n = n0.vel_n + (at.mat_nb @ f_b + g - np.cross(2.0 * w_ie + rho, v)) * t
        n.mat_en = n0.mat_en @ rotvec_to_dcm(rho * t)
        n.h = n0.h - v[2] * t
        return n
    return advance(nav, advance(nav, nav, tau / 2.0), tau)


@pytest.fixture(scope="module")
def case():
    """A climbing, turning, accelerating vehicle at 55 deg N with a wander angle of 0.7 rad (so
    that the off-diagonal curvature f12 and every Earth-rate component are non-zero)."""
    true = nav_state_from_geodetic(0.0, math.radians(55.0), math.radians(10.0), 300.0,
                                   (25.0, -18.0, 1.5), 0.1, -0.08, math.radians(40.0), wander=0.7)
    w_ib, f_b = np.array([0.03, -0.05, 0.2]), np.array([1.5, -2.5, -9.5])
    a = em.new_a(300.0, 36000.0)
    em.build_a(a, true, true.mat_nb @ f_b, true.mat_nb)
    return true, w_ib, f_b, a


def _fd_a(true, w_ib, f_b, a):
    """A (9 x 18 navigation rows) from central differences in the state and in time."""
    def error_and_rate(x, tau):
        est = true.copy()
        em.correct_nav(est, -x[:9])
        w, f = w_ib + x[15:18], f_b + x[12:15]
        def err(s):
            return em.nav_error(_step(est, w, f, s * tau), _step(true, w_ib, f_b, s * tau))
        return em.nav_error(est, true), (err(1.0) - err(-1.0)) / (2.0 * tau)

    je, jd = np.zeros((9, 18)), np.zeros((9, 18))
    for j in list(range(9)) + ACC + GYR:
        tau = TAU_NAV if j < 9 else TAU_BIAS  # a bias acts through A^3 tau^2 terms: a short span
        e = np.eye(18)[j] * STEP[j]
        (e_p, d_p), (e_m, d_m) = error_and_rate(e, tau), error_and_rate(-e, tau)
        je[:, j], jd[:, j] = (e_p - e_m) / (2 * STEP[j]), (d_p - d_m) / (2 * STEP[j])
    a_fd = np.zeros((9, 18))
    a_fd[:, :9] = jd[:, :9] @ np.linalg.inv(je[:, :9])  # rates per unit error of the filter's kind
    a_fd[:, 12:] = jd[:, 12:] - a[:9, :9] @ je[:, 12:]  # a bias step is no navigation error at once
    return a_fd


def test_a_is_the_jacobian_of_the_continuous_dynamics(case):
    true, w_ib, f_b, a = case
    a_fd = _fd_a(true, w_ib, f_b, a)
    code = a[:9]
    bound = 1e-3 * np.abs(code) + _floors()
    approx = [(S.DVZ, S.DRX), (S.DVZ, S.DRY), (S.DVZ, S.DH)]
    for i, j in approx:
        bound[i, j] = np.inf
    bad = np.argwhere(np.abs(a_fd - code) > bound)
    assert not len(bad), [(S(i).name, S(j).name if j < 9 else j, code[i, j], a_fd[i, j])
                          for i, j in bad]
    # the two documented approximations, within what they leave out
    assert abs(a_fd[S.DVZ, S.DH] - code[S.DVZ, S.DH]) < 0.01 * a_fd[S.DVZ, S.DH]
    for j in (S.DRX, S.DRY):
        assert abs(a_fd[S.DVZ, j]) < 1e-8 and abs(code[S.DVZ, j]) < 1e-8  # s^-2
