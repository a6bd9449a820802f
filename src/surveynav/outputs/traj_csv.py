"""Trajectory CSV for export: the solution CSV columns of docs/interfaces.md, then extras.

The first 23 columns are exactly those of ``surveynav process --out``; the extra columns add the
UTC time, the GPS week and second of week, the estimated IMU biases, the wander angle and the
bias-corrected body specific force and angular rate (what an SBET needs besides the solution
columns). :func:`surveynav.solution_io.read_solutions_csv` reads both files back, this one with
the biases, wander angle, specific force and rate. Units are in the column names; angles in
degrees.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Iterable

from ..solution_io import COLUMNS
from ..types import Solution
from .gpstime import SECONDS_PER_WEEK, is_seconds_of_week, iso_utc

SOLUTION_COLUMNS = COLUMNS  # exactly those of `process --out`
EXTRA_COLUMNS = (
    "utc", "gps_week", "gps_sow_s", "accel_bias_x_ug", "accel_bias_y_ug", "accel_bias_z_ug",
    "gyro_bias_x_deg_h", "gyro_bias_y_deg_h", "gyro_bias_z_deg_h", "wander_angle_deg",
    "accel_body_x_m_s2", "accel_body_y_m_s2", "accel_body_z_m_s2",
    "rate_body_x_deg_s", "rate_body_y_deg_s", "rate_body_z_deg_s",
)
_G0 = 9.80665  # m/s^2 per g, for micro-g
_DEG_H = math.degrees(1.0) * 3600.0  # (deg/h) per (rad/s)


def _row(sol: Solution, week: int) -> list[str]:
    d = math.degrees
    t = sol.t
    full = t + week * SECONDS_PER_WEEK if is_seconds_of_week(t) else t
    values = [
        f"{t:.4f}", f"{d(sol.lat):.10f}", f"{d(sol.lon):.10f}", f"{sol.h:.4f}",
        *(f"{v:.4f}" for v in sol.vel_ned), f"{d(sol.roll):.6f}", f"{d(sol.pitch):.6f}",
        f"{d(sol.heading) % 360.0:.6f}", *(f"{v:.4f}" for v in sol.sigma_pos_ned),
        *(f"{v:.4f}" for v in sol.sigma_vel_ned), *(f"{d(v):.6f}" for v in sol.sigma_att),
        sol.mode.value, f"{sol.vms_scale_factor * 1e6:.2f}",
        f"{d(sol.vms_boresight_azimuth):.6f}", f"{d(sol.vms_boresight_pitch):.6f}",
        iso_utc(t, week=week), str(int(full // SECONDS_PER_WEEK)),
        f"{full % SECONDS_PER_WEEK:.4f}",
        *(f"{b / _G0 * 1e6:.3f}" for b in sol.accel_bias),
        *(f"{b * _DEG_H:.5f}" for b in sol.gyro_bias),
        f"{d(sol.wander_angle):.9f}", *(f"{a:.6f}" for a in sol.accel_body),
        *(f"{d(w):.8f}" for w in sol.rate_body),
    ]
    return values


def write_trajectory_csv(path: str | Path, solutions: Iterable[Solution], *, week: int = 0) -> int:
    """Write the trajectory CSV; returns the number of rows."""
    count = 0
    with Path(path).open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(SOLUTION_COLUMNS + EXTRA_COLUMNS)
        for sol in solutions:
            writer.writerow(_row(sol, week))
            count += 1
    return count
