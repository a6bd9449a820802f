"""Solution CSV files (columns in docs/interfaces.md) and solutions as arrays for evaluation.

One header line with the units in the column names, then one row per solution. Degrees appear only
here, at the file boundary (:mod:`surveynav.conventions`). The VMS scale factor error is written in
ppm (``eps_s * 1e6``: counted distance = true distance * (1 + eps_s)).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DatasetError
from .types import NavMode, Solution

_log = logging.getLogger(__name__)

DEG = math.pi / 180.0
COLUMNS = ("t_gps_s", "lat_deg", "lon_deg", "h_m", "vn_m_s", "ve_m_s", "vd_m_s", "roll_deg", "pitch_deg",
           "heading_deg", "sigma_n_m", "sigma_e_m", "sigma_d_m", "sigma_vn_m_s", "sigma_ve_m_s",
           "sigma_vd_m_s", "sigma_roll_deg", "sigma_pitch_deg", "sigma_heading_deg", "mode",
           "vms_scale_factor_ppm", "vms_boresight_azimuth_deg", "vms_boresight_pitch_deg")
_FMT = ("%.6f,%.11f,%.11f,%.4f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%.4f,%.4f,%.4f,%.5f,%.5f,%.5f,%.6f,%.6f,"
        "%.6f,%s,%.2f,%.6f,%.6f")


@dataclass(frozen=True, slots=True)
class SolutionArrays:
    """Solutions as columns: GPS s, rad, m, m/s (N, 3), rad, m (N, 3), modes, eps_s, rad."""

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    vel_ned: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    sigma_pos_ned: np.ndarray
    mode: np.ndarray  # object array of NavMode
    vms_scale_factor: np.ndarray
    vms_boresight_azimuth: np.ndarray
    vms_boresight_pitch: np.ndarray


def to_arrays(solutions: list[Solution]) -> SolutionArrays:
    """Columns of a solution list (empty arrays for an empty list)."""
    n = len(solutions)
    num = np.array([(s.t, s.lat, s.lon, s.h, *s.vel_ned, s.roll, s.pitch, s.heading, *s.sigma_pos_ned,
                     s.vms_scale_factor, s.vms_boresight_azimuth, s.vms_boresight_pitch)
                    for s in solutions], dtype=float).reshape(n, 16)
    mode = np.array([s.mode for s in solutions], dtype=object)
    return SolutionArrays(t=num[:, 0], lat=num[:, 1], lon=num[:, 2], h=num[:, 3], vel_ned=num[:, 4:7],
                          roll=num[:, 7], pitch=num[:, 8], heading=num[:, 9], sigma_pos_ned=num[:, 10:13],
                          mode=mode, vms_scale_factor=num[:, 13], vms_boresight_azimuth=num[:, 14],
                          vms_boresight_pitch=num[:, 15])


_SCALE = np.array([1.0, 1 / DEG, 1 / DEG, 1.0, 1.0, 1.0, 1.0, 1 / DEG, 1 / DEG, 1 / DEG, 1.0, 1.0, 1.0, 1.0,
                   1.0, 1.0, 1 / DEG, 1 / DEG, 1 / DEG, 1e6, 1 / DEG, 1 / DEG])  # SI -> file units


def write_solutions_csv(path, solutions: list[Solution]) -> None:
    """Write solutions as CSV with the header of :data:`COLUMNS`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    num = np.array([(s.t, s.lat, s.lon, s.h, *s.vel_ned, s.roll, s.pitch, s.heading, *s.sigma_pos_ned,
                     *s.sigma_vel_ned, *s.sigma_att, s.vms_scale_factor, s.vms_boresight_azimuth,
                     s.vms_boresight_pitch) for s in solutions], dtype=float).reshape(-1, 22) * _SCALE
    head, tail = _FMT.split(",%s,")
    modes = [s.mode.value for s in solutions]
    with path.open("w", encoding="ascii", newline="\n") as fh:
        fh.write(",".join(COLUMNS) + "\n")
        fh.write("".join(f"{head % tuple(r[:19])},{m},{tail % tuple(r[19:])}\n"
                         for r, m in zip(num.tolist(), modes)))


# Extra columns after the 23 of COLUMNS that the reader keeps (``surveynav export --format csv``
# writes them, docs/outputs.md): Solution field, its component (None for a scalar), file -> SI.
_G0 = 9.80665  # m/s^2 per g (the export writes accelerometer biases in micro-g)
EXTRA_FIELDS = {
    **{f"accel_bias_{a}_ug": ("accel_bias", i, _G0 * 1e-6) for i, a in enumerate("xyz")},
    **{f"gyro_bias_{a}_deg_h": ("gyro_bias", i, DEG / 3600.0) for i, a in enumerate("xyz")},
    "wander_angle_deg": ("wander_angle", None, DEG),
    **{f"accel_body_{a}_m_s2": ("accel_body", i, 1.0) for i, a in enumerate("xyz")},
    **{f"rate_body_{a}_deg_s": ("rate_body", i, DEG) for i, a in enumerate("xyz")},
}


def read_solutions_csv(path) -> list[Solution]:
    """Read a CSV written by :func:`write_solutions_csv` or by ``surveynav export --format csv``
    (the same 23 columns first; of the further columns those of :data:`EXTRA_FIELDS` are read,
    the others -- UTC, GPS week and second, which repeat ``t_gps_s`` -- are skipped). Innovation
    statistics are not kept."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: file not found")
    try:
        lines = path.read_text(encoding="ascii").splitlines()
    except UnicodeDecodeError:
        raise DatasetError(f"{path}: not a surveynav solution CSV (not ASCII text)") from None
    header = tuple(lines[0].split(",")) if lines else ()
    if header[:len(COLUMNS)] != COLUMNS:
        raise DatasetError(f"{path}: not a surveynav solution CSV (header differs)")
    extras = [(j, EXTRA_FIELDS[name]) for j, name in enumerate(header) if name in EXTRA_FIELDS]
    out = []
    unusable: list[int] = []  # lines without a finite time and position
    for i, line in enumerate(lines[1:], start=2):
        f = line.split(",")
        if len(f) != len(header):
            raise DatasetError(f"{path}: line {i}: {len(f)} fields, expected {len(header)}")
        try:
            v = [float(x) for x in f[:19]] + [float(x) for x in f[20:len(COLUMNS)]]
            mode = NavMode(f[19])
            more = _extra_fields(f, extras)
        except ValueError as exc:
            raise DatasetError(f"{path}: line {i}: {exc}") from None
        if not all(map(math.isfinite, v[:4])):
            unusable.append(i)
            continue
        out.append(Solution(t=v[0], lat=v[1] * DEG, lon=v[2] * DEG, h=v[3], vel_ned=(v[4], v[5], v[6]),
                            roll=v[7] * DEG, pitch=v[8] * DEG, heading=v[9] * DEG,
                            sigma_pos_ned=(v[10], v[11], v[12]), sigma_vel_ned=(v[13], v[14], v[15]),
                            sigma_att=(v[16] * DEG, v[17] * DEG, v[18] * DEG), mode=mode,
                            vms_scale_factor=v[19] * 1e-6, vms_boresight_azimuth=v[20] * DEG,
                            vms_boresight_pitch=v[21] * DEG, **more))
    if unusable:
        _log.warning("%s: dropped %d line(s) without a finite time and position (first: line %d)",
                     path, len(unusable), unusable[0])
    return out


def _extra_fields(f: list[str], extras) -> dict:
    """Solution keyword arguments from the extra columns ``extras`` [(index, EXTRA_FIELDS value)]."""
    vectors: dict[str, list[float]] = {}
    scalars: dict[str, float] = {}
    for j, (name, comp, scale) in extras:
        value = float(f[j]) * scale
        if comp is None:
            scalars[name] = value
        else:
            vectors.setdefault(name, [0.0, 0.0, 0.0])[comp] = value
    return {**scalars, **{k: tuple(v) for k, v in vectors.items()}}
