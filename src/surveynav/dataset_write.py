"""Writing simulated drives as data set folders (the layout of :mod:`surveynav.dataset`).

Every file is written with fixed %-formats, one line per sample, so that the same drive gives the
same bytes. Resolutions: IMU increments with 13 significant digits (1e-15 rad for a 1e-3 rad
increment), positions to 1e-11 deg (1 um), times to 1 us.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .dataset import (DEG, GNSS_FILE, IMU_FILE, ODO_FILE, STATUS_FILE, TOML_FILE, TRUTH_FILE,
                      VMS_TRUTH_FILE, WHEEL_FILE, OdometerFile)
from .sim.drive import SimDrive

ODO_INTERVAL_S = 0.1  # s, forward speed from the count difference over this interval (10 Hz)


def _savetxt(path: Path, data: np.ndarray, fmt: str) -> None:
    """Write rows with one %-format line per row (byte-reproducible, fast enough for 1e5 rows)."""
    with path.open("w", encoding="ascii", newline="\n") as fh:
        fh.write("\n".join(fmt % tuple(row) for row in data.tolist()))
        if data.shape[0]:
            fh.write("\n")


DATASET_FILES = (IMU_FILE, GNSS_FILE, STATUS_FILE, WHEEL_FILE, ODO_FILE, TRUTH_FILE, VMS_TRUTH_FILE,
                 TOML_FILE)


def write_dataset(drive: SimDrive, folder, odometer: OdometerFile = OdometerFile.COUNTS) -> None:
    """Write a simulated drive as a data set folder.

    ``odometer`` COUNTS writes wheel.txt (cumulative pulses), SPEED writes odo.txt instead: the
    forward speed from the pulse difference over each ODO_INTERVAL_S, time-stamped at the middle
    of its interval (a CAN odometer's speed, quantized as the encoder is).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    imu = drive.imu_arrays
    # 1e-12 relative resolution: dtheta of 1e-3 rad keeps 1e-15 rad, dvel of 0.1 m/s 1e-13 m/s
    _savetxt(folder / IMU_FILE, np.column_stack([imu.t, imu.dtheta, imu.dvel]), "%.6f" + " %.12e" * 6)
    g = drive.gnss
    rows = np.array([[f.t, f.lat / DEG, f.lon / DEG, f.h, *f.sigma_ned, *f.vel_ned, *f.sigma_vel_ned]
                     for f in g]).reshape(-1, 13)
    _savetxt(folder / GNSS_FILE, rows, "%.6f %.11f %.11f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f")
    st = np.array([[f.t, int(f.quality), f.num_sats, f.pdop, f.correction_age] for f in g]).reshape(-1, 5)
    _savetxt(folder / STATUS_FILE, st, "%.6f %d %d %.2f %.2f")
    if odometer is OdometerFile.COUNTS:
        w = np.array([[x.t, x.count] for x in drive.wheel]).reshape(-1, 2)
        _savetxt(folder / WHEEL_FILE, w, "%.6f %d")
    else:
        _savetxt(folder / ODO_FILE, odometer_speeds(drive), "%.6f %.5f")
    # a set written over an earlier one with the other odometer kind: its file would be stale
    (folder / (ODO_FILE if odometer is OdometerFile.COUNTS else WHEEL_FILE)).unlink(missing_ok=True)
    tr = drive.truth
    week = np.full(tr.t.size, drive.scenario.start_gps_week)
    cols = np.column_stack([week, tr.t, tr.lat / DEG, tr.lon / DEG, tr.h, tr.vel_ned,
                            tr.roll / DEG, tr.pitch / DEG, tr.heading / DEG])
    _savetxt(folder / TRUTH_FILE, cols, "%d %.6f %.11f %.11f %.5f %.6f %.6f %.6f %.9f %.9f %.9f")
    vt = drive.vms_truth
    _savetxt(folder / VMS_TRUTH_FILE, np.column_stack([vt.t, vt.scale_factor * 1e6, vt.boresight_azimuth / DEG,
                                                       vt.boresight_pitch / DEG]), "%.6f %.3f %.6f %.6f")
    (folder / TOML_FILE).write_text(dataset_toml(drive, odometer), encoding="utf-8")


def odometer_speeds(drive: SimDrive) -> np.ndarray:
    """(t, speed) rows (M, 2): the wheel's mean speed over each ODO_INTERVAL_S, at its middle."""
    t = np.array([x.t for x in drive.wheel])
    c = np.array([x.count for x in drive.wheel], dtype=float)
    vms = drive.scenario.vms
    step = max(1, int(round(ODO_INTERVAL_S * vms.rate_hz)))
    t_end, c_end = t[step::step], c[step::step]
    t_beg, c_beg = t[:-step:step][: t_end.size], c[:-step:step][: t_end.size]
    speed = (c_end - c_beg) * (vms.wheel_circumference_m / vms.pulses_per_rev) / (t_end - t_beg)
    return np.column_stack([0.5 * (t_beg + t_end), speed])


def _encoder_keys(vms) -> str:
    """The encoder geometry, which dataset.toml carries only for kind = "counts"."""
    return f"pulses_per_rev = {vms.pulses_per_rev}\nwheel_circumference_m = {vms.wheel_circumference_m}"


def dataset_toml(drive: SimDrive, odometer: OdometerFile = OdometerFile.COUNTS) -> str:
    """dataset.toml for a simulated drive: the sensor specifications, not the drawn errors."""
    s = drive.scenario
    imu, gnss, vms = s.imu, s.gnss, s.vms
    static_s = drive.motion_start_t - drive.start_t
    align_s = max(1.0, min(static_s - 10.0, 0.8 * static_s))  # leave still time for fine alignment

    def vec(v) -> str:
        return "[" + ", ".join(f"{x:.3f}" for x in v) + "]"

    return f"""# surveynav data set, simulated: scenario {s.name!r}, seed {drive.seed}. Units in the key names.
[imu]
rate_hz = {imu.rate_hz:.1f}
gyro_bias_deg_h = {imu.gyro_bias_deg_h}
gyro_arw_deg_rt_h = {imu.gyro_arw_deg_rt_h}
accel_bias_ug = {imu.accel_bias_ug}
accel_vrw_m_s_rt_h = {imu.accel_vrw_m_s_rt_h}
bias_tau_s = {imu.gyro_bias_markov_tau_s}

[gnss]
lever_arm_m = {vec(gnss.lever_arm_m)}      # body frame, IMU -> antenna

[odometer]
kind = "{odometer.value}"                     # {"wheel.txt" if odometer is OdometerFile.COUNTS else "odo.txt"}
sigma_m_s = 0.05
lever_arm_m = {vec(vms.lever_arm_m)}
{_encoder_keys(vms) if odometer is OdometerFile.COUNTS else ""}

[init]
mode = "static"
static_s = {align_s:.1f}                    # the vehicle stands still for {static_s:.1f} s

[source]
generator = "surveynav simulate"
scenario = "{s.name}"
seed = {drive.seed}
motion_start_t_s = {drive.motion_start_t:.6f}   # GPS s at which the vehicle starts to move
gps_week = {s.start_gps_week}                     # the week of the seconds-of-week time stamps
"""


