"""Applanix SBET (Smoothed Best Estimate of Trajectory) writer and reader.

An SBET file has no header: it is a run of 136-byte records, each 17 little-endian float64:

==  ==================  ======  ============================================================
 0  time                s       seconds of the GPS week
 1  latitude            rad     geodetic, WGS84
 2  longitude           rad
 3  altitude            m       ellipsoidal (WGS84)
 4  x_velocity          m/s     along the wander frame's x axis
 5  y_velocity          m/s     along the wander frame's y axis (90 deg clockwise of x)
 6  z_velocity          m/s     down
 7  roll                rad
 8  pitch               rad
 9  platform_heading    rad     heading from the wander frame's x axis
10  wander_angle        rad     Applanix sign: true_heading = platform_heading - wander_angle
11  x_body_accel        m/s^2   body frame (x fwd, y right, z down), gravity removed
12  y_body_accel        m/s^2
13  z_body_accel        m/s^2
14  x_body_ang_rate     rad/s   body frame, bias-corrected
15  y_body_ang_rate     rad/s
16  z_body_ang_rate     rad/s
==  ==================  ======  ============================================================

Its companion, the accuracy file POSPac writes beside it (``smrmsg_*.out``, read by LiDAR tools
and PDAL's ``readers.smrmsg``), is a run of 80-byte records, each 10 little-endian float64:
time (seconds of the GPS week), north, east and down position RMS (m), north, east and down
velocity RMS (m/s), roll, pitch and heading RMS (arc minutes): :func:`write_smrmsg` writes the
filter's (or smoother's) 1-sigma values there.

Our wander angle ``alpha`` (:mod:`surveynav.conventions`) rotates the n-frame x axis clockwise
*from* north; Applanix's rotates north *from* the wander x axis, so ``wander_angle = -alpha`` and
``platform_heading = heading - alpha``. Velocities are the n-frame (wander) components:
``x = vN cos(alpha) + vE sin(alpha)``, ``y = -vN sin(alpha) + vE cos(alpha)``. Software that ignores
the wander angle and reads x/y as north/east is only right where ``alpha`` is 0.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable

import numpy as np

from ..nav.earth import gravity
from ..nav.rotation import dcm_from_euler
from ..types import Solution
from .gpstime import seconds_of_week

FIELDS = ("time", "latitude", "longitude", "altitude", "x_velocity", "y_velocity", "z_velocity",
          "roll", "pitch", "platform_heading", "wander_angle", "x_body_accel", "y_body_accel",
          "z_body_accel", "x_body_ang_rate", "y_body_ang_rate", "z_body_ang_rate")
DTYPE = np.dtype([(name, "<f8") for name in FIELDS])
RECORD_BYTES = DTYPE.itemsize  # 136


SMRMSG_FIELDS = ("time", "north_position_rms", "east_position_rms", "down_position_rms",
                 "north_velocity_rms", "east_velocity_rms", "down_velocity_rms", "roll_rms",
                 "pitch_rms", "heading_rms")
SMRMSG_DTYPE = np.dtype([(name, "<f8") for name in SMRMSG_FIELDS])
ARCMIN_PER_RAD = 60.0 * 180.0 / math.pi


def sbet_record(sol: Solution) -> tuple[float, ...]:
    """The 17 SBET values of one solution (see the module table)."""
    alpha = sol.wander_angle
    vn, ve, vd = sol.vel_ned
    ca, sa = math.cos(alpha), math.sin(alpha)
    # Kinematic acceleration: specific force plus gravity, resolved in the body frame. A solution
    # read from a `process --out` CSV has no specific force (all exactly 0, which no vehicle on
    # the ground measures): write 0 rather than gravity alone, which would be a 9.8 m/s^2 lie.
    if any(sol.accel_body):
        g_b = dcm_from_euler(sol.roll, sol.pitch, sol.heading).T @ np.array(
            [0.0, 0.0, gravity(sol.lat, sol.h)])
        acc = np.asarray(sol.accel_body) + g_b
    else:
        acc = np.zeros(3)
    platform = (sol.heading - alpha) % (2.0 * math.pi)
    return (seconds_of_week(sol.t), sol.lat, sol.lon, sol.h, vn * ca + ve * sa, -vn * sa + ve * ca,
            vd, sol.roll, sol.pitch, platform, -alpha, float(acc[0]), float(acc[1]),
            float(acc[2]), *sol.rate_body)


def write_sbet(path: str | Path, solutions: Iterable[Solution]) -> int:
    """Write solutions as an SBET file; returns the number of records."""
    rows = [sbet_record(s) for s in solutions]
    array = np.array(rows, dtype="<f8").reshape(-1, len(FIELDS))
    Path(path).write_bytes(array.tobytes())
    return len(rows)


def read_sbet(path: str | Path) -> np.ndarray:
    """Read an SBET file into a structured array with the fields of :data:`FIELDS`."""
    data = Path(path).read_bytes()
    if len(data) % RECORD_BYTES:
        raise ValueError(f"{path}: {len(data)} bytes is not a whole number of "
                         f"{RECORD_BYTES}-byte SBET records")
    return np.frombuffer(data, dtype=DTYPE)


def smrmsg_record(sol: Solution) -> tuple[float, ...]:
    """The 10 smrmsg values of one solution: its 1-sigma position (m), velocity (m/s) and
    roll, pitch, heading (arc minutes)."""
    return (seconds_of_week(sol.t), *sol.sigma_pos_ned, *sol.sigma_vel_ned,
            *(a * ARCMIN_PER_RAD for a in sol.sigma_att))


def write_smrmsg(path: str | Path, solutions: Iterable[Solution]) -> int:
    """Write the solutions' sigmas as an smrmsg accuracy file; returns the number of records."""
    rows = [smrmsg_record(s) for s in solutions]
    Path(path).write_bytes(np.array(rows, dtype="<f8").reshape(-1, len(SMRMSG_FIELDS)).tobytes())
    return len(rows)


def read_smrmsg(path: str | Path) -> np.ndarray:
    """Read an smrmsg file into a structured array with the fields of :data:`SMRMSG_FIELDS`."""
    data = Path(path).read_bytes()
    if len(data) % SMRMSG_DTYPE.itemsize:
        raise ValueError(f"{path}: {len(data)} bytes is not a whole number of "
                         f"{SMRMSG_DTYPE.itemsize}-byte smrmsg records")
    return np.frombuffer(data, dtype=SMRMSG_DTYPE)


def true_heading(records: np.ndarray) -> np.ndarray:
    """True heading (rad, [0, 2 pi)) of SBET records: platform heading minus wander angle."""
    return np.mod(records["platform_heading"] - records["wander_angle"], 2.0 * math.pi)


def velocity_ned(records: np.ndarray) -> np.ndarray:
    """(N, 3) north, east, down velocity (m/s) of SBET records, undoing the wander rotation."""
    alpha = -records["wander_angle"]
    ca, sa = np.cos(alpha), np.sin(alpha)
    x, y = records["x_velocity"], records["y_velocity"]
    return np.column_stack([x * ca - y * sa, x * sa + y * ca, records["z_velocity"]])
