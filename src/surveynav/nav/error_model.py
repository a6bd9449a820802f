"""Continuous error model A(t), its discretization, and the error <-> nav-state maps.

Kumagai et al. (2002) eqs. (1)-(5), re-derived for the wander-azimuth frame of
:mod:`surveynav.conventions` (z down, rho_z = 0) with the "phi-angle" (true-frame) attitude error
and the horizontal position error in metres; the derivation and every departure from the printed
equations are in docs/filter.md. State order: :mod:`surveynav.nav.states`.

Error definitions (computed minus true unless said otherwise):

* position: the computed n frame is the true one rotated by ``dtheta_p = (J F_c dr, 0)``,
  ``mat_en_hat = mat_en (I + [dtheta_p x])``; ``F_c`` is the 2x2 curvature matrix of the n frame
  (docs/filter.md section 1) and ``J = [[0, 1], [-1, 0]]``. The true frame's wander angle is the
  one that makes the vertical component of ``dtheta_p`` zero.
* ``dh = h - h_hat`` (error of the *down* coordinate, Kumagai's "Position Error z");
* ``dv = v_hat - v`` (components, each in its own frame);
* ``mat_nb_hat = (I - [dtheta x]) mat_nb``;
* sensor states: residual errors of the corrected data, e.g. ``b = b_true - b_hat``.
"""

from __future__ import annotations

import math

import numpy as np

from . import earth
from .rotation import rotvec_to_dcm
from .states import N_STATES, S


def skew(v) -> np.ndarray:
    """[v x] as (3,3)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _vee_skew(m: np.ndarray) -> np.ndarray:
    """The axial vector of the skew-symmetric part of m (small-angle log map)."""
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def position_angle(nav, drx: float, dry: float) -> tuple[float, float]:
    """Horizontal position error (m, n axes) -> position angle ``dtheta_p`` (rad, n x and y).

    ``dtheta_p = J F_c dr``, i.e. ``(f12 drx + f22 dry, -(f11 drx + f12 dry))`` with core A's
    curvature matrix ``F_c`` (:meth:`NavState.curvature`); the transport-rate relation integrated.
    """
    f11, f12, f22 = nav.curvature()
    return f12 * drx + f22 * dry, -(f11 * drx + f12 * dry)


_VAR_ROWS, _VAR_COLS = (np.array(x) for x in zip(
    *[(0, 8), (1, 8), (0, 0), (0, 1), (1, 0), (1, 1)],
    *[(r, c) for r in (2, 3, 4) for c in (0, 1, 2, 3, 4, 8, 5, 6, 7, 12, 13, 14)],
    *[(r, c) for r in (5, 6) for c in (0, 1, 2, 3, 8, 5, 6, 7, 15, 16, 17)],
    *[(7, c) for c in (0, 1, 5, 6, 7, 15, 16, 17)]))


_VAR_FLAT = _VAR_ROWS * N_STATES + _VAR_COLS  # flat indices: one cheap scatter per call


def new_a(tau_bias_s: float, tau_vms_s: float) -> np.ndarray:
    """An (18,18) A with its constant entries: the integrations of eq. (1) and the Markov poles of
    eq. (4). :func:`build_a` then overwrites only the entries that vary (the rest stay zero)."""
    a_mat = np.zeros((N_STATES, N_STATES))
    a_mat[S.DRX, S.DVX] = a_mat[S.DRY, S.DVY] = a_mat[S.DH, S.DVZ] = 1.0
    a_mat[9, 9] = a_mat[10, 10] = a_mat[11, 11] = -1.0 / tau_vms_s
    for i in range(12, 18):
        a_mat[i, i] = -1.0 / tau_bias_s
    return a_mat


def build_a(a_mat: np.ndarray, nav, f_n, mat_nb) -> None:
    """Set the time-varying entries of A(t), Kumagai 2002 eqs. (1)-(3) re-derived (docs/filter.md).

    ``a_mat`` comes from :func:`new_a`. In the rows of (1) ``d(dr)/dt = dv_h + F_c v_h dh
    - v_z F_c dr``; of (2) ``d(dv)/dt = f x dtheta + C b - (2 w_ie + rho) x dv + v x (2 dw_ie +
    drho) + (0, 0, 2 g / R) dh``; of (3) ``d(dtheta)/dt = -(w_ie + rho) x dtheta - C d + dw_ie +
    drho``, where ``dw_ie = w_ie x dtheta_p`` (the frame rotated by the position error) and
    ``drho`` follows from dv, dh (through F_c(h)) and, vertically, from the true-frame choice.
    Written out entry by entry on floats: numpy calls on 3x3 blocks cost more than the algebra.

    Parameters
    ----------
    nav : NavState, the computed state about which the errors are linearized.
    f_n : (3,) specific force in n, m/s^2, mean over the propagation interval (the n-frame
        velocity increment over dt, which is what couples the tilt errors, ``f x dtheta``).
    mat_nb : (3,3) array or 9 row-major floats, the attitude coupling the sensor errors; the
        engine passes the interval's mean,
        which makes a 0.1-0.2 s step as good as 0.01 s in turns (tests/nav/test_error_model.py).
    """
    f11, f12, f22 = nav.curvature()
    p = nav._p  # core A's float rows of mat_en: Earth rate is OMEGA_IE times the third row
    wx, wy, wz = earth.OMEGA_IE * p[6], earth.OMEGA_IE * p[7], earth.OMEGA_IE * p[8]
    vx, vy, vz = nav._v
    h = nav.h
    fx, fy, fz = float(f_n[0]), float(f_n[1]), float(f_n[2])
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = (
        mat_nb.ravel().tolist() if isinstance(mat_nb, np.ndarray) else mat_nb)
    rx, ry = f12 * vx + f22 * vy, -(f11 * vx + f12 * vy)  # transport rate, rho_z = 0
    kx, ky = f22 * rx - f12 * ry, -f12 * rx + f11 * ry  # d(rho_h)/d(dh)
    zx, zy = -(f11 * rx + f12 * ry), -(f12 * rx + f22 * ry)  # d(rho_z,true)/d(dr)
    ex0, ey0, ez0 = wz * f11, wz * f12, -wx * f11 - wy * f12  # d(w_ie)/d(drx)
    ex1, ey1, ez1 = wz * f12, wz * f22, -wx * f12 - wy * f22  # d(w_ie)/d(dry)
    ox, oy, oz = 2.0 * wx + rx, 2.0 * wy + ry, 2.0 * wz
    ux, uy, uz = wx + rx, wy + ry, wz
    sin_lat = -p[8]
    w2 = 1.0 - earth.E2 * sin_lat * sin_lat
    r_mean = earth.A * math.sqrt(1.0 - earth.E2) / w2 + h  # sqrt(R_N R_E) + h
    g2r = 2.0 * earth.gravity(math.asin(max(-1.0, min(1.0, sin_lat))), h) / r_mean
    a_mat.reshape(-1)[_VAR_FLAT] = (
        f11 * vx + f12 * vy, f12 * vx + f22 * vy, -vz * f11, -vz * f12, -vz * f12, -vz * f22,
        # dv_x row: DRX, DRY, DVX, DVY, DVZ, DH, dtheta (3), b (3)
        vy * zx + 2.0 * (vy * ez0 - vz * ey0), vy * zy + 2.0 * (vy * ez1 - vz * ey1),
        vz * f11, oz + vz * f12, -oy, -vz * ky, 0.0, -fz, fy, c0, c1, c2,
        -vx * zx + 2.0 * (vz * ex0 - vx * ez0), -vx * zy + 2.0 * (vz * ex1 - vx * ez1),
        -oz + vz * f12, vz * f22, ox, vz * kx, fz, 0.0, -fx, c3, c4, c5,
        2.0 * (vx * ey0 - vy * ex0), 2.0 * (vx * ey1 - vy * ex1),
        oy - vy * f12 - vx * f11, -ox - vy * f22 - vx * f12, 0.0, -vy * kx + vx * ky + g2r,
        -fy, fx, 0.0, c6, c7, c8,
        # dtheta_x, dtheta_y rows: DRX, DRY, DVX, DVY, DH, dtheta (3), d (3)
        ex0, ex1, f12, f22, kx, 0.0, uz, -uy, -c0, -c1, -c2,
        ey0, ey1, -f11, -f12, ky, -uz, 0.0, ux, -c3, -c4, -c5,
        # dtheta_z row: DRX, DRY, dtheta (3), d (3)
        ez0 + zx, ez1 + zy, uy, -ux, 0.0, -c6, -c7, -c8)


def discretize(a_mat: np.ndarray, qc: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Transition and process-noise covariance over ``dt`` s, with A held constant.

    ``Phi = I + A dt + (A dt)^2 / 2`` and the Taylor series of Van Loan's integral to third order,
    ``Qd = Qc dt + (A Qc + Qc A^T) dt^2/2 + (A^2 Qc + 2 A Qc A^T + Qc A^T^2) dt^3/6``, with diagonal
    ``Qc`` (``qc``, (18,)). At dt <= 0.2 s they agree with :func:`van_loan`'s exact result to
    better than 1e-3 in state-scaled terms (tests/nav/test_error_model.py); the dominant error is
    holding A constant over dt, which the engine halves by using the interval's mean attitude.
    """
    aa = a_mat @ a_mat
    phi = a_mat * dt
    phi += aa * (0.5 * dt * dt)
    phi.reshape(-1)[::N_STATES + 1] += 1.0  # the diagonal as a strided view: cheaper than indexing
    aq = a_mat * qc  # A Qc (columns scaled)
    half = aq * (0.5 * dt * dt)
    half += (aa * qc) * (dt ** 3 / 6.0)
    qd = aq @ a_mat.T
    qd *= dt ** 3 / 3.0
    qd += half
    qd += half.T
    qd.reshape(-1)[::N_STATES + 1] += qc * dt
    return phi, qd


def van_loan(a_mat: np.ndarray, qc_mat: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact Phi and Qd by Van Loan's method (1978), for tests: expm of [[-A, Qc], [0, A^T]] dt."""
    from scipy.linalg import expm

    n = a_mat.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a_mat
    m[:n, n:] = qc_mat
    m[n:, n:] = a_mat.T
    e = expm(m * dt)
    phi = e[n:, n:].T
    return phi, phi @ e[:n, n:]


def correct_nav(nav, dx) -> None:
    """Feed the nine estimated inertial errors ``dx[0:9]`` back into ``nav`` (in place).

    Inverse of the error definitions in the module docstring: ``mat_en <- mat_en
    exp(-[dtheta_p x])``, ``h += dh``, ``v -= dv`` and ``mat_nb <- exp([dtheta x]) mat_nb`` -- core
    A's correction primitives (NavState.rotate_position_n etc.), done here on its float rows
    because the feedback runs at every update (a tenth of the numpy version's cost).
    """
    drx, dry, dvx, dvy, dvz, tx, ty, tz, dh = (dx[:9].tolist() if isinstance(dx, np.ndarray) else dx[:9])
    px, py = position_angle(nav, drx, dry)
    nav._p = _times_exp_right(nav._p, -px, -py, 0.0)
    nav.h += dh
    v = nav._v
    nav._v = [v[0] - dvx, v[1] - dvy, v[2] - dvz]
    nav._c = _exp_times_left(tx, ty, tz, nav._c)


def _exp_rows(x: float, y: float, z: float) -> tuple[float, ...]:
    """exp([phi x]) as 9 row-major floats (Rodrigues, exact)."""
    n2 = x * x + y * y + z * z
    if n2 < 1e-8:
        a, b = 1.0 - n2 / 6.0, 0.5 - n2 / 24.0
    else:
        n = math.sqrt(n2)
        a, b = math.sin(n) / n, (1.0 - math.cos(n)) / n2
    return (1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y,
            b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x,
            b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y))


def _times_exp_right(m, x: float, y: float, z: float) -> list[float]:
    """m @ exp([phi x]) on 9 row-major floats."""
    r = _exp_rows(x, y, z)
    return [m[i] * r[j] + m[i + 1] * r[j + 3] + m[i + 2] * r[j + 6] for i in (0, 3, 6) for j in (0, 1, 2)]


def _exp_times_left(x: float, y: float, z: float, m) -> list[float]:
    """exp([phi x]) @ m on 9 row-major floats."""
    r = _exp_rows(x, y, z)
    return [r[i] * m[j] + r[i + 1] * m[j + 3] + r[i + 2] * m[j + 6] for i in (0, 3, 6) for j in (0, 1, 2)]


def nav_error(est, true) -> np.ndarray:
    """The nine inertial error states (Table 2 indices 0-8) of ``est`` against ``true`` NavStates.

    ``true`` may have any wander angle: it is re-expressed in the frame whose wander angle makes
    the vertical position-angle error vanish (the model's choice of the true frame).
    """
    mat_en_t = true.mat_en
    mat_en = est.mat_en
    psi = 0.0
    for _ in range(3):  # each pass removes the higher-order residue of the previous one
        rz = rotvec_to_dcm((0.0, 0.0, psi))
        psi += _vee_skew((mat_en_t @ rz).T @ mat_en)[2]
    rz = rotvec_to_dcm((0.0, 0.0, psi))
    tp = _vee_skew((mat_en_t @ rz).T @ mat_en)
    f11, f12, f22 = est.curvature()
    # dr = F_c^-1 (-tp_y, tp_x)  (inverse of position_angle)
    det = f11 * f22 - f12 * f12
    ux, uy = -tp[1], tp[0]
    dx = np.zeros(9)
    dx[S.DRX] = (f22 * ux - f12 * uy) / det
    dx[S.DRY] = (-f12 * ux + f11 * uy) / det
    dx[S.DH] = true.h - est.h
    dx[2:5] = est.vel_n - rz.T @ true.vel_n
    dx[5:8] = -_vee_skew(est.mat_nb @ (rz.T @ true.mat_nb).T)
    return dx
