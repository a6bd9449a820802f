"""Every observation Jacobian against central finite differences of the full nonlinear model.

``h(x)`` is computed from the *true* state that the error ``x`` implies (the filter's own feedback
function applied to a copy of the nav state), in a frame fixed to the unperturbed state, so a sign
or frame slip in either the Jacobian or the error definitions shows up.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from surveynav.nav import earth
from surveynav.nav import error_model as em
from surveynav.nav import measurements as ms
from surveynav.nav.states import N_STATES
from surveynav.nav.strapdown import nav_state_from_geodetic

LEVER_GNSS = np.array([0.4, -0.3, -1.5])
LEVER_VMS = np.array([-1.2, 0.7, 0.4])
RATE = np.array([0.02, -0.03, 0.25])  # rad/s, turning
EPS = np.array([0.006, 0.004, -0.005])  # eps_a, eps_s, eps_p
STEP = np.array([1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-3,
                 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-7, 1e-7, 1e-7])


def _nav():
    return nav_state_from_geodetic(1000.0, math.radians(34.98), math.radians(135.96), 150.0,
                                   (8.0, -6.0, 0.3), 0.05, -0.03, math.radians(130.0), wander=0.8)


def _true(nav, x):
    t = nav.copy()
    em.correct_nav(t, x[:9])
    return t, EPS + x[9:12], RATE - x[15:18]


def _rot_ng(nav):
    return nav.mat_gn().T


def _fd(h_full, nav):
    cols = []
    for i in range(N_STATES):
        x = np.zeros(N_STATES)
        x[i] = STEP[i]
        cols.append((h_full(nav, x) - h_full(nav, -x)) / (2 * STEP[i]))
    return np.array(cols).T


def _h_gnss_pos(nav, x):
    t, _, _ = _true(nav, x)
    ant_n_true = t.mat_nb @ LEVER_GNSS  # in the true frame; to NED through its wander angle
    d = earth.ned_offset(nav.lat(), nav.lon(), nav.h, t.lat(), t.lon(), t.h)
    return _rot_ng(nav) @ (d + t.mat_gn() @ ant_n_true)


def _h_gnss_vel(nav, x):
    t, _, rate = _true(nav, x)
    v = t.vel_n + t.mat_nb @ np.cross(rate, LEVER_GNSS)
    return _rot_ng(nav) @ (t.mat_gn() @ v)


def _h_vms(nav, x):
    t, eps, rate = _true(nav, x)
    u = ms.mat_wb(eps[0], eps[2]) @ ms.wheel_velocity_b(t, rate, LEVER_VMS)
    return np.array([(1.0 + eps[1]) * u[0], u[1], u[2]])


def _h_zupt(nav, x):
    t, _, _ = _true(nav, x)
    return _rot_ng(nav) @ (t.mat_gn() @ t.vel_n)


def _check(h_an, h_full, nav):
    h_fd = _fd(h_full, nav)
    scale = np.abs(h_fd).max(axis=1, keepdims=True) + 1e-12
    assert np.abs((h_an - h_fd) / scale).max() < 1e-4, np.round((h_an - h_fd) / scale, 6)


def test_gnss_position_jacobian():
    nav = _nav()
    _, H, _ = ms.gnss_position(nav, nav.lat(), nav.lon(), nav.h, (1, 1, 1), LEVER_GNSS)
    _check(H, _h_gnss_pos, nav)


def test_gnss_position_innovation_is_zero_for_a_perfect_fix():
    nav = _nav()
    ant = _h_gnss_pos(nav, np.zeros(N_STATES))
    ned = nav.mat_gn() @ ant
    lat, lon, h = earth.ecef_to_geodetic(earth.geodetic_to_ecef(nav.lat(), nav.lon(), nav.h)
                                         + earth.mat_eg(nav.lat(), nav.lon()) @ ned)
    y, _, R = ms.gnss_position(nav, float(lat), float(lon), float(h), (1, 2, 3), LEVER_GNSS)
    assert np.abs(y).max() < 1e-3
    assert np.allclose(np.linalg.eigvalsh(R), [1, 4, 9])


def test_gnss_velocity_jacobian():
    nav = _nav()
    _, H, _ = ms.gnss_velocity(nav, (0, 0, 0), (0.1, 0.1, 0.1), LEVER_GNSS, RATE)
    _check(H, _h_gnss_vel, nav)


def test_vms_mean_jacobian_over_an_interval_in_a_turn():
    """Encoder counts measure the mean wheel velocity over 0.2 s; in a 0.25 rad/s turn the start
    state's attitude and velocity differ from the end's, and the mean's H is the same weighted
    mean of their Jacobians (the error state taken as one over the interval)."""
    end = _nav()
    start = nav_state_from_geodetic(999.8, math.radians(34.98), math.radians(135.96), 150.0,
                                    (8.9, -4.7, 0.2), 0.06, -0.02, math.radians(130.0 - 2.9),
                                    wander=0.8)
    w_end = 0.4
    u_start = np.asarray(ms.wheel_velocity_b(start, RATE, LEVER_VMS))

    def h_mean(nav, x):  # nav is `end`; the same error x applied to the start state
        t_end, eps, rate = _true(nav, x)
        t_start, _, _ = _true(start, x)
        u = (w_end * np.asarray(ms.wheel_velocity_b(t_end, rate, LEVER_VMS))
             + (1 - w_end) * np.asarray(ms.wheel_velocity_b(t_start, rate, LEVER_VMS)))
        u = ms.mat_wb(eps[0], eps[2]) @ u
        return np.array([(1.0 + eps[1]) * u[0], u[1], u[2]])

    y, H, _ = ms.vms(end, 10.0, EPS, RATE, LEVER_VMS, 0.05, 0.1, u_b_start=u_start, w_end=w_end,
                     nav_start=(list(start._c), tuple(start._v)))
    _check(H, h_mean, end)
    assert np.allclose(10.0 - y[0], h_mean(end, np.zeros(N_STATES))[0])


@pytest.mark.parametrize("mean", [False, True])
def test_vms_jacobian(mean):
    nav = _nav()
    u0 = ms.wheel_velocity_b(nav, RATE, LEVER_VMS) if mean else None
    y, H, _ = ms.vms(nav, 10.0, EPS, RATE, LEVER_VMS, 0.05, 0.1, u_b_start=u0)
    _check(H, _h_vms, nav)
    # the innovation is measurement minus the full model at x = 0
    assert np.allclose(10.0 - y[0], _h_vms(nav, np.zeros(N_STATES))[0])


def test_zupt_jacobian():
    nav = _nav()
    _, H, _ = ms.zero_velocity(nav, 0.01)
    _check(H, _h_zupt, nav)


def test_wheel_axis_convention_matches_simulator():
    """C_bw = Rz(eps_a) Ry(eps_p), the simulator's VMS mounting (surveynav.sim.vms_model.mat_bw)."""
    c_wb = ms.mat_wb(0.01, -0.02)
    from surveynav.nav.rotation import dcm_from_euler

    c_bw = dcm_from_euler(0.0, -0.02, 0.01)  # Rz(heading) Ry(pitch) Rx(roll)
    assert np.allclose(c_wb, c_bw.T)


def test_speed_from_counts():
    assert ms.speed_from_counts(100, 600, 1.0, 1.1, 500, 1.9) == pytest.approx(19.0)


def test_gnss_position_across_the_antimeridian():
    nav = nav_state_from_geodetic(0.0, 0.3, math.pi - 1e-7, 10.0, (0, 0, 0), 0.0, 0.0, 0.0)
    y, _, _ = ms.gnss_position(nav, 0.3, -math.pi + 1e-7, 10.0, (1, 1, 1), (0, 0, 0))
    assert abs(np.linalg.norm(y) - 2e-7 * earth.radii(0.3)[1] * math.cos(0.3)) < 0.01  # ~1.2 m
