"""Data set folders: round trip through the files, and errors that name the missing file or key."""

import math
import shutil

import numpy as np
import pytest

from surveynav.dataset import (InitMode, OdometerFile, dataset_from_drive, load_dataset, write_dataset)
from surveynav.errors import ConfigError, DatasetError
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario


@pytest.fixture(scope="module")
def drive():
    return simulate(load_scenario("short"), 5, duration_s=80.0)


@pytest.fixture()
def folder(drive, tmp_path):
    write_dataset(drive, tmp_path / "ds")
    return tmp_path / "ds"


def test_round_trip(drive, folder):
    ds = load_dataset(folder)
    assert len(ds.imu) == len(drive.imu) and ds.imu[0].t == drive.imu[0].t
    d_in = np.array([s.dtheta + s.dvel for s in drive.imu])
    d_out = np.array([s.dtheta + s.dvel for s in ds.imu])
    assert np.abs(d_out - d_in).max() <= 1e-12 * np.abs(d_in).max()  # %.12e keeps 1e-15 rad
    assert [w.count for w in ds.wheel] == [w.count for w in drive.wheel] and ds.odometer is None
    g_in, g_out = drive.gnss[10], ds.gnss[10]
    assert g_out.t == g_in.t and g_out.quality == g_in.quality and g_out.pdop == pytest.approx(g_in.pdop)
    assert (g_out.lat - g_in.lat) * 6.4e6 == pytest.approx(0.0, abs=1e-4)  # 1e-11 deg = 1 mm / 1000
    assert g_out.vel_ned == pytest.approx(g_in.vel_ned, abs=1e-4)
    assert np.abs(ds.truth.lat - drive.truth.lat).max() < 1e-12
    assert np.abs(ds.truth.heading - drive.truth.heading).max() < 1e-9
    cfg = ds.config
    assert cfg.odometer is OdometerFile.COUNTS and cfg.init_mode is InitMode.STATIC
    assert cfg.motion_start_t == pytest.approx(drive.motion_start_t)
    assert cfg.gnss_lever_arm_m == drive.scenario.gnss.lever_arm_m
    assert dataset_from_drive(drive).config == cfg


def test_engine_config_mapping(folder):
    ec = load_dataset(folder).engine_config()
    assert ec.align_s == load_dataset(folder).config.static_s
    assert ec.gyro_bias_sigma_rad_s == pytest.approx(0.03 * math.pi / 180 / 3600)
    assert ec.accel_bias_sigma_m_s2 == pytest.approx(80e-6 * 9.80665)
    assert ec.gnss_lever_arm_b == (0.3, -0.1, -1.2) and ec.vms_lever_arm_b == (-1.0, 0.0, 0.35)
    assert ec.pulses_per_rev == 500 and ec.wheel_circumference_m == 1.9 and ec.use_vms
    assert load_dataset(folder).engine_config(use_vms=False).use_vms is False


@pytest.mark.parametrize("name", ["imu.txt", "gnss.txt", "wheel.txt", "dataset.toml"])
def test_missing_file_is_named(folder, name):
    (folder / name).unlink()
    with pytest.raises(DatasetError, match=name.replace(".", r"\.")):
        load_dataset(folder)


def test_unknown_key_is_named(folder):
    toml = folder / "dataset.toml"
    toml.write_text(toml.read_text().replace("[odometer]", "[odometer]\nsigma_ms = 0.1"))
    with pytest.raises(ConfigError) as exc:
        load_dataset(folder)
    assert "odometer.sigma_ms" in str(exc.value) and "dataset.toml" in str(exc.value)


@pytest.mark.parametrize("text", ["", "# t dtheta_x dtheta_y dtheta_z dvel_x dvel_y dvel_z\n"])
def test_an_empty_imu_file_is_one_error_line_without_numpys_warning(folder, text):
    import warnings

    (folder / "imu.txt").write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "input contained no data" would raise here
        with pytest.raises(DatasetError, match=r"imu\.txt: fewer than 2 IMU samples"):
            load_dataset(folder)


def test_bad_table_and_bad_value(folder):
    (folder / "gnss.txt").write_text("1 2 3\n")
    with pytest.raises(DatasetError, match=r"gnss\.txt: 3 columns"):
        load_dataset(folder)
    toml = folder / "dataset.toml"
    toml.write_text(toml.read_text().replace('kind = "counts"', 'kind = "pulses"'))
    with pytest.raises(ConfigError, match="odometer.kind"):
        load_dataset(folder)


def test_kf_gins_style_folder_with_given_init(folder, tmp_path):
    """7-column gnss.txt, odo.txt speeds, no status/truth files, init from a given state."""
    kf = tmp_path / "kf"
    kf.mkdir()
    shutil.copy(folder / "imu.txt", kf / "imu.txt")
    g = np.loadtxt(folder / "gnss.txt")[:, :7]
    np.savetxt(kf / "gnss.txt", g, fmt="%.9f")
    np.savetxt(kf / "odo.txt", np.column_stack([g[:, 0], np.full(len(g), 3.0)]), fmt="%.6f")
    (kf / "dataset.toml").write_text(
        '[imu]\nrate_hz = 100.0\n[odometer]\nkind = "speed"\nsigma_m_s = 0.1\n'
        '[init]\nmode = "given"\nt = 345610.0\nlat_deg = 34.98\nlon_deg = 135.96\nh_m = 120.0\n'
        'vn_m_s = 0.0\nve_m_s = 0.0\nvd_m_s = 0.0\nroll_deg = 0.0\npitch_deg = 0.0\nyaw_deg = -90.0\n')
    ds = load_dataset(kf)
    assert ds.truth is None and ds.wheel is None and len(ds.odometer) == len(g)
    assert ds.gnss[0].vel_ned is None and ds.gnss[0].sigma_ned == pytest.approx((0.7616, 0.7616, 1.1424))
    assert ds.config.initial.t == 345610.0 and ds.config.initial.heading == pytest.approx(1.5 * math.pi)
    from surveynav.nav.engine import OdometerKind
    assert ds.engine_config().odometer_kind is OdometerKind.SPEED
    (kf / "dataset.toml").write_text('[init]\nmode = "given"\nt = 1.0\n')
    with pytest.raises(ConfigError, match="init.lat_deg"):
        load_dataset(kf)


def test_repeated_and_bad_lines_are_dropped_with_a_warning(folder, caplog):
    lines = (folder / "imu.txt").read_text().splitlines()
    lines.insert(10, lines[9])  # a repeated sample
    lines[20] = lines[20].split()[0] + " nan 0 0 0 0 0"
    (folder / "imu.txt").write_text("\n".join(lines) + "\n")
    ds = load_dataset(folder)
    assert len(ds.imu) == len(lines) - 2
    assert all(b.t > a.t for a, b in zip(ds.imu, ds.imu[1:]))
    assert "imu.txt: dropped 2 of" in caplog.text


def test_speed_odometer_folder_carries_no_encoder_geometry(drive, tmp_path):
    """pulses_per_rev and wheel_circumference_m belong to kind = "counts" only (issue 3 layout)."""
    write_dataset(drive, tmp_path / "speed", OdometerFile.SPEED)
    text = (tmp_path / "speed" / "dataset.toml").read_text()
    assert 'kind = "speed"' in text and "pulses_per_rev" not in text
    write_dataset(drive, tmp_path / "counts", OdometerFile.COUNTS)
    assert "pulses_per_rev = " in (tmp_path / "counts" / "dataset.toml").read_text()
    assert load_dataset(tmp_path / "speed").odometer


def _shift_times(src, dst, offset_s: float) -> None:
    """Copy a data set with every time stamp moved by ``offset_s`` and taken modulo one week,
    as a recording made over the end of a GPS week has it (the truth's week column follows)."""
    import re

    week = 604800.0
    dst.mkdir()

    def moved(t: float) -> float:
        return (t + offset_s) % week

    for f in src.iterdir():
        text = f.read_text()
        if f.name == "dataset.toml":
            text = re.sub(r"(motion_start_t_s = )([0-9.]+)",
                          lambda m: f"{m.group(1)}{moved(float(m.group(2))):.6f}", text)
        elif f.name == "truth.txt":
            rows = []
            for line in text.splitlines():
                w, t, rest = line.split(" ", 2)
                total = float(w) * week + float(t) + offset_s
                rows.append(f"{int(total // week)} {total % week:.6f} {rest}")
            text = "\n".join(rows) + "\n"
        elif f.suffix == ".txt":
            text = "\n".join(f"{moved(float(line.split(' ', 1)[0])):.6f} {line.split(' ', 1)[1]}"
                             for line in text.splitlines() if line and not line.startswith("#")) + "\n"
        (dst / f.name).write_text(text)


def test_a_data_set_over_the_end_of_a_gps_week_runs_as_if_it_did_not(tmp_path):
    """Seconds of the week restart at 0 after 604799.99; the loader unwraps them against the
    first IMU sample, and the run gives the same solutions (a week later) as the same data
    inside one week. Before, every row after the wrap was dropped as 'time not increasing'."""
    from surveynav.dataset import run_engine

    src = tmp_path / "inside"
    write_dataset(simulate(load_scenario("short"), 2, duration_s=100.0), src)
    t0 = load_dataset(src).imu[0].t
    offset = 604800.0 - 80.0 - t0  # the week ends 80 s in, after the vehicle starts moving
    over = tmp_path / "over"
    _shift_times(src, over, offset)
    a, b = load_dataset(src), load_dataset(over)
    assert min(s.t for s in b.imu[-10:]) > 604800.0  # unwrapped, not dropped
    assert len(b.imu) == len(a.imu) and len(b.gnss) == len(a.gnss) and len(b.wheel) == len(a.wheel)
    assert b.config.motion_start_t == pytest.approx(a.config.motion_start_t + offset, abs=1e-5)
    assert b.truth.t[-1] == pytest.approx(a.truth.t[-1] + offset, abs=1e-5)
    ra, rb = run_engine(a), run_engine(b)
    assert len(ra.solutions) == len(rb.solutions) > 1000
    last_a, last_b = ra.solutions[-1], rb.solutions[-1]
    assert last_b.t == pytest.approx(last_a.t + offset, abs=1e-5)
    # (the same to centimetres: the shifted time stamps round differently in their last digits)
    assert math.isclose(last_a.lat, last_b.lat, abs_tol=1e-8)
    assert math.isclose(last_a.lon, last_b.lon, abs_tol=1e-8)
