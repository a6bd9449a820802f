"""A solution moved from the IMU to another point of the vehicle (an output lever arm).

The filter navigates the IMU. Mapping software often wants another point: the LiDAR or camera
origin, the antenna, a point on the ground. As POS LV's "reference point" and SPAN's user output
translation do, an output with ``lever_arm_m`` (body frame, x forward, y right, z down, from the
IMU to that point) gets the solution of that point:

* position: the IMU's plus ``C_nb l`` (exact, through ECEF);
* velocity: the IMU's plus ``C_nb (w_nb x l)``, the rigid body's rotation about the IMU relative
  to the navigation frame: the solution's bias-corrected body rate ``w_ib`` less the Earth's and
  the transport rate, ``w_nb = w_ib - C_bn (w_ie + w_en)`` (the Earth's rotation does not move a
  point relative to the Earth). A solution without body rates (a ``process`` CSV) keeps the
  IMU's velocity: :func:`has_body_rate` tells;
* sigmas: the position's gets the attitude's share, ``C_nb [l x] diag(sigma_att^2) [l x]^T
  C_nb^T`` on the diagonal (the attitude error turns the lever arm: 2.5 mm at 2 m for a 0.07 deg
  heading sigma, a decimetre at 10 m for 0.6 deg), added to the IMU's in quadrature since the
  solution carries no correlation between the two; velocity and attitude sigmas stay;
* attitude, sensor estimates and the rest: unchanged (one rigid body).

Pure: no I/O.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..config import TomlSection
from ..nav import earth
from ..nav.rotation import dcm_from_euler, skew
from ..types import Solution

Vec3 = tuple[float, float, float]


def at_point(sol: Solution, lever_b: Vec3) -> Solution:
    """``sol`` moved from the IMU to the point ``lever_b`` (m, body frame); ``sol`` itself when
    the lever arm is zero."""
    if not any(lever_b):
        return sol
    lever = np.asarray(lever_b, dtype=float)
    mat_nb = dcm_from_euler(sol.roll, sol.pitch, sol.heading)
    d_ned = mat_nb @ lever
    xyz = earth.geodetic_to_ecef(sol.lat, sol.lon, sol.h) + earth.mat_eg(sol.lat, sol.lon) @ d_ned
    lat, lon, h = earth.ecef_to_geodetic(xyz)
    vel = sol.vel_ned
    if has_body_rate(sol):
        w_in = np.add(earth.earth_rate_ned(sol.lat),
                      earth.transport_rate_ned(sol.lat, sol.h, sol.vel_ned[0], sol.vel_ned[1]))
        w_nb = np.asarray(sol.rate_body, dtype=float) - mat_nb.T @ w_in
        vel = tuple(float(v + d) for v, d in zip(sol.vel_ned, mat_nb @ np.cross(w_nb, lever)))
    turn = mat_nb @ skew(lever)  # d(C l) = -C [l x] phi for a body-frame attitude error phi
    att_var = np.square(np.asarray(sol.sigma_att, dtype=float))
    extra = np.einsum("ij,j,ij->i", turn, att_var, turn)
    sigma = tuple(float(math.sqrt(s * s + e)) for s, e in zip(sol.sigma_pos_ned, extra))
    return replace(sol, lat=float(lat), lon=float(lon), h=float(h), vel_ned=vel,
                   sigma_pos_ned=sigma)


def has_body_rate(sol: Solution) -> bool:
    """Whether the solution carries its body rate (a ``process`` CSV has none: all exactly 0)."""
    return any(sol.rate_body)


def check_lever_arm(value: Vec3) -> str | None:
    """What is wrong with a lever arm (None if nothing): finite, each component within 100 m."""
    if not all(math.isfinite(x) for x in value):
        return "must be finite numbers (m)"
    if max(abs(x) for x in value) > 100.0:
        return "each component must be within 100 m of the IMU"
    return None


def lever_arm_from_toml(section: TomlSection) -> Vec3:
    """An output's ``lever_arm_m`` key (default: the IMU), checked; a bad one names the key."""
    value = section.vec3("lever_arm_m", (0.0, 0.0, 0.0))
    problem = check_lever_arm(value)
    if problem:
        raise section.error("lever_arm_m", list(value), problem)
    return value
