"""A solution moved from the IMU to another point of the vehicle (an output lever arm).

The filter navigates the IMU. Mapping software often wants another point: the LiDAR or camera
origin, the antenna, a point on the ground. As POS LV's "reference point" and SPAN's user output
translation do, an output with ``lever_arm_m`` (body frame, x forward, y right, z down, from the
IMU to that point) gets the solution of that point:

* position: the IMU's plus ``C_nb l`` (exact, through ECEF);
* velocity: the IMU's plus ``C_nb (w x l)``, the rigid body's rotation about the IMU, with ``w``
  the bias-corrected body rate of the solution (it includes the Earth's rate, which moves a
  point 10 m away by 0.7 mm/s);
* attitude, sensor estimates and the rest: unchanged (one rigid body);
* sigmas: the IMU's. The attitude error adds ``|l| sigma_att`` to the point's position error,
  0.35 mm for 2 m and 0.01 deg, which is left out.

Pure: no I/O.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..nav import earth
from ..nav.rotation import dcm_from_euler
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
    dv = mat_nb @ np.cross(np.asarray(sol.rate_body, dtype=float), lever)
    vel = tuple(float(v + d) for v, d in zip(sol.vel_ned, dv))
    return replace(sol, lat=float(lat), lon=float(lon), h=float(h), vel_ned=vel)


def check_lever_arm(value: Vec3) -> str | None:
    """What is wrong with a configured lever arm (None if nothing): finite, within 100 m."""
    if not all(math.isfinite(x) for x in value):
        return "must be finite numbers (m)"
    if max(abs(x) for x in value) > 100.0:
        return "each component must be within 100 m of the IMU"
    return None
