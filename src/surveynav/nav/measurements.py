"""Observation models: DGPS position/velocity, VMS velocity, zero velocity (Kumagai 2002 eqs. (6)-(21)).

Every model returns ``(y, H, R)``: the innovation ``y = z - h(0)`` (measurement minus its
prediction from the current nav state and sensor estimates), the Jacobian ``H = dh/dx`` at
``x = 0`` over the 18 error states (:mod:`surveynav.nav.states`) and the noise covariance ``R``.
``h(x)`` is the measurement predicted from the *true* state implied by the error ``x``
(:func:`surveynav.nav.error_model.correct_nav`); tests check each H against finite differences of
that full nonlinear function. The paper writes (6) as ``z = +dr``; with ``y = z - h`` the DGPS rows
are its negatives (docs/filter.md, departure list).

Position offsets are in metres along the n axes (x, y) and down, matching states DRX, DRY, DH.
"""

from __future__ import annotations

import math

import numpy as np

from . import earth
from .error_model import skew
from .states import N_STATES, S

_POS_COLS = np.array([S.DRX, S.DRY, S.DH])  # an index array (see _VMS_COLS)


def _rot_ng(alpha: float) -> np.ndarray:
    """NED -> n (3,3): rotation by the wander angle about down."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([[ca, sa, 0.0], [-sa, ca, 0.0], [0.0, 0.0, 1.0]])


def gnss_position(nav, lat: float, lon: float, h: float, sigma_ned, lever_b, dt_back: float = 0.0):
    """DGPS antenna position minus INS (Kumagai 2002 eqs. (6)-(10) with a lever arm), 3 rows.

    Parameters
    ----------
    nav : NavState at the update time t.
    lat, lon, h : the fix, rad, rad, m; valid at ``t - dt_back``.
    sigma_ned : (3,) m, 1-sigma north, east, down.
    lever_b : (3,) m, IMU -> antenna in b.
    dt_back : s, how long before ``nav.t`` the fix is valid; the INS antenna position is taken
        back along the velocity (error ~ a dt^2 / 2, 50 um for 10 ms at 1 m/s^2).

    Returns
    -------
    y (3,) m in n (x, y, down); H (3, 18); R (3, 3) m^2.
    """
    lat0, lon0, h0 = nav.lat(), nav.lon(), nav.h
    r_n, r_e = earth.radii(lat0)
    dlon = (lon - lon0 + math.pi) % (2.0 * math.pi) - math.pi  # across the antimeridian too
    d_ned = np.array([(lat - lat0) * (r_n + h0), dlon * (r_e + h0) * math.cos(lat0), h0 - h])
    c_ng = _rot_ng(nav.wander())
    mat_nb = nav.mat_nb
    lever_n = mat_nb @ np.asarray(lever_b, dtype=float)
    y = c_ng @ d_ned - lever_n + nav.vel_n * dt_back
    H = np.zeros((3, N_STATES))
    H[:, _POS_COLS] = -np.eye(3)
    H[:, 5:8] = -skew(lever_n)
    R = c_ng @ np.diag(np.square(sigma_ned)) @ c_ng.T
    return y, H, R


def gnss_velocity(nav, vel_ned, sigma_vel_ned, lever_b, rate_b, accel_n=(0.0, 0.0, 0.0),
                  dt_back=0.0):
    """DGPS antenna velocity minus INS (Kumagai 2002 eq. (6) rows 4-6 with a lever arm), 3 rows.

    ``rate_b`` (3,) rad/s is the bias-corrected body rate; the antenna moves at
    ``v + C_nb (omega_nb x l)``, with ``omega_nb ~ omega_ib`` (Earth and transport rate times a
    metre lever arm are below 1e-4 m/s). ``accel_n`` (3,) m/s^2 is the INS acceleration in n
    (x, y, down) and ``dt_back`` s how long before ``nav.t`` the fix is valid: the INS velocity
    is taken back to the fix time, ``v - a dt_back`` (as :func:`gnss_position` takes the
    position back; without it 10 ms at 2 m/s^2 is 0.02 m/s of false innovation).
    Returns y (3,) m/s in n, H (3, 18), R (3, 3).
    """
    c_ng = _rot_ng(nav.wander())
    mat_nb = nav.mat_nb
    lever = np.asarray(lever_b, dtype=float)
    rot_b = np.array(_cross(rate_b, lever_b))
    v_ant = nav.vel_n - np.asarray(accel_n, dtype=float) * dt_back + mat_nb @ rot_b
    y = c_ng @ np.asarray(vel_ned, dtype=float) - v_ant
    H = np.zeros((3, N_STATES))
    H[:, 2:5] = -np.eye(3)
    H[:, 5:8] = -skew(mat_nb @ rot_b)
    H[:, 15:18] = mat_nb @ skew(lever)
    R = c_ng @ np.diag(np.square(sigma_vel_ned)) @ c_ng.T
    return y, H, R


def mat_wb(eps_a: float, eps_p: float) -> np.ndarray:
    """b -> w (3,3): the wheel axes are b turned by eps_a about z then eps_p about y.

    ``C_bw = Rz(eps_a) Ry(eps_p)``, so the rolling direction in b is
    ``(cos p cos a, cos p sin a, -sin p)`` (azimuth to the right, pitch nose up positive).
    """
    ca, sa, cp, sp = math.cos(eps_a), math.sin(eps_a), math.cos(eps_p), math.sin(eps_p)
    return np.array([[cp * ca, cp * sa, -sp], [-sa, ca, 0.0], [sp * ca, sp * sa, cp]])


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def wheel_velocity_b(nav, rate_b, lever_b) -> tuple[float, float, float]:
    """Velocity (m/s) of the wheel contact point in b: ``C_bn v + omega_nb x l`` (3 floats)."""
    c = nav._c  # core A's row-major mat_nb floats
    vx, vy, vz = nav._v
    wx, wy, wz = _cross(rate_b, lever_b)
    return (c[0] * vx + c[3] * vy + c[6] * vz + wx, c[1] * vx + c[4] * vy + c[7] * vz + wy,
            c[2] * vx + c[5] * vy + c[8] * vz + wz)


def vms(nav, speed: float, eps, rate_b, lever_b, sigma_fwd: float, sigma_nhc: float,
        u_b_start=None, w_end: float = 0.5, nav_start=None):
    """VMS forward speed and the two non-holonomic zeros (Kumagai 2002 eqs. (11)-(17), re-derived).

    The wheel measures ``(1 + eps_s) u_x`` along its own axis and nothing across it:
    ``h(x) = ((1 + eps_s) u_x, u_y, u_z)`` with ``u = C_wb(eps_a, eps_p) (C_bn v + omega x l)``.

    Parameters
    ----------
    nav : NavState at the end of the VMS interval.
    speed : measured speed, m/s (positive forward).
    eps : (3,) current estimates (eps_a rad, eps_s, eps_p rad) in the paper's order.
    rate_b : (3,) rad/s bias-corrected body rate; lever_b : (3,) m IMU -> wheel in b.
    sigma_fwd, sigma_nhc : m/s, noise of the speed and of the lateral/vertical zeros.
    u_b_start : (3,) wheel velocity in b at the start of the interval; when given the predicted
        measurement uses ``w_end u_end + (1 - w_end) u_start``, the mean over the interval of the
        linear interpolation (0.5 when the end points are the interval's; the count difference
        measures the mean speed; the linear model errs by ~ jerk dt^2 / 12, ~1 mm/s).
    nav_start : ``(mat_nb floats row-major, vel_n)`` of the nav state at the interval's start,
        with ``u_b_start``: the velocity and attitude columns of H are then the same weighted
        mean of the start's and the end's (the error state taken as one over the interval, 0.2 s;
        the start's attitude differs by up to 3 deg in a sharp turn). Without it, the end's.

    Returns
    -------
    y (3,) m/s, H (3, 18), R (3, 3).
    """
    eps_a, eps_s, eps_p = float(eps[0]), float(eps[1]), float(eps[2])
    # floats throughout: this runs at every VMS update and numpy calls on 3x3 blocks dominate
    c = nav._c  # core A's row-major mat_nb floats; C_bn = its transpose
    vx, vy, vz = nav._v
    lx, ly, lz = (float(q) for q in lever_b)
    rx, ry, rz = (float(q) for q in rate_b)
    ub = [c[0] * vx + c[3] * vy + c[6] * vz + ry * lz - rz * ly,
          c[1] * vx + c[4] * vy + c[7] * vz + rz * lx - rx * lz,
          c[2] * vx + c[5] * vy + c[8] * vz + rx * ly - ry * lx]
    if u_b_start is not None:
        w0 = 1.0 - w_end
        ub = [w_end * ub[i] + w0 * float(u_b_start[i]) for i in range(3)]
    ca, sa, cp, sp = math.cos(eps_a), math.sin(eps_a), math.cos(eps_p), math.sin(eps_p)
    wb = ((cp * ca, cp * sa, -sp), (-sa, ca, 0.0), (sp * ca, sp * sa, cp))  # mat_wb
    da = ((-cp * sa, cp * ca, 0.0), (-ca, -sa, 0.0), (-sp * sa, sp * ca, 0.0))  # d mat_wb / d eps_a
    dp = ((-sp * ca, -sp * sa, -cp), (0.0, 0.0, 0.0), (cp * ca, cp * sa, -sp))  # d mat_wb / d eps_p
    k = 1.0 + eps_s
    ends = [(1.0, c, (vx, vy, vz))]  # (weight, C_nb floats, v) of the states u is the mean of
    if u_b_start is not None and nav_start is not None:
        ends = [(w_end, c, (vx, vy, vz)), (1.0 - w_end, nav_start[0], tuple(nav_start[1]))]
    rows = []
    uw = []
    for i in range(3):
        w = wb[i]
        uw.append(w[0] * ub[0] + w[1] * ub[1] + w[2] * ub[2])
        # row of M = C_wb C_bn (w <- n); dv -> -M, dtheta -> M [v x] (row-wise m x v), d -> w x l
        nav_cols = [0.0] * 6
        for f, cc, (ex, ey, ez) in ends:
            m0 = w[0] * cc[0] + w[1] * cc[1] + w[2] * cc[2]
            m1 = w[0] * cc[3] + w[1] * cc[4] + w[2] * cc[5]
            m2 = w[0] * cc[6] + w[1] * cc[7] + w[2] * cc[8]
            for j, q in enumerate((-m0, -m1, -m2, m1 * ez - m2 * ey, m2 * ex - m0 * ez,
                                   m0 * ey - m1 * ex)):
                nav_cols[j] += f * q
        g = k if i == 0 else 1.0
        a, p = da[i], dp[i]
        rows.append([g * q for q in (
            *nav_cols,
            a[0] * ub[0] + a[1] * ub[1] + a[2] * ub[2], 0.0, p[0] * ub[0] + p[1] * ub[1] + p[2] * ub[2],
            w[1] * lz - w[2] * ly, w[2] * lx - w[0] * lz, w[0] * ly - w[1] * lx)])
    rows[0][7] = uw[0]  # d h_0 / d eps_s
    H = np.zeros((3, N_STATES))
    H[:, _VMS_COLS] = rows
    y = np.array([speed - k * uw[0], -uw[1], -uw[2]])
    a, b = sigma_fwd * sigma_fwd, sigma_nhc * sigma_nhc
    R = np.array([[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, b]])
    return y, H, R


# an index array: numpy converts a list of IntEnum members one __index__ call at a time
_VMS_COLS = np.array([S.DVX, S.DVY, S.DVZ, S.DTX, S.DTY, S.DTZ, S.EPS_A, S.EPS_S, S.EPS_P, S.DX, S.DY,
                      S.DZ])


def _dwb_da(a: float, p: float) -> np.ndarray:
    """d C_wb / d eps_a."""
    ca, sa, cp, sp = math.cos(a), math.sin(a), math.cos(p), math.sin(p)
    return np.array([[-cp * sa, cp * ca, 0.0], [-ca, -sa, 0.0], [-sp * sa, sp * ca, 0.0]])


def _dwb_dp(a: float, p: float) -> np.ndarray:
    """d C_wb / d eps_p."""
    ca, sa, cp, sp = math.cos(a), math.sin(a), math.cos(p), math.sin(p)
    return np.array([[-sp * ca, -sp * sa, -cp], [0.0, 0.0, 0.0], [cp * ca, cp * sa, -sp]])


def zero_velocity(nav, sigma: float):
    """Zero-velocity update while stationary: ``z = 0 = v_true = v_hat - dv``, 3 rows."""
    y = -nav.vel_n
    H = np.zeros((3, N_STATES))
    H[:, 2:5] = -np.eye(3)
    return y, H, np.eye(3) * sigma ** 2


def speed_from_counts(count0: int, count1: int, t0: float, t1: float, pulses_per_rev: float,
                      circumference_m: float) -> float:
    """Mean speed (m/s) over (t0, t1] from cumulative encoder counts (nominal wheel size)."""
    return (count1 - count0) / pulses_per_rev * circumference_m / (t1 - t0)
