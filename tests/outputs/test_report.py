"""`report` files: the three figures and a one-page summary, from a synthetic loop."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from surveynav.outputs.report import ReportInput, write_report
from surveynav.types import NavMode

from .conftest import LAT0, LON0, T0, make_solution

RADIUS = 200.0  # m


def loop(n=1200, dt=0.5):
    """A 200 m circle at 10 m/s with an INS/VMS window; truth 0.5-3 m away from the solution."""
    sols, truth_lat, truth_lon, ts = [], [], [], []
    for k in range(n):
        t = T0 + k * dt
        ang = 10.0 * k * dt / RADIUS
        north, east = RADIUS * math.sin(ang), RADIUS * (1 - math.cos(ang))
        lat, lon = LAT0 + north / 6.36e6, LON0 + east / (6.38e6 * math.cos(LAT0))
        mode = NavMode.INS_VMS if 200 <= k * dt < 320 else NavMode.DGPS_INS
        drift = 0.5 + (0.02 * (k * dt - 200) if mode is NavMode.INS_VMS else 0.0)
        base = make_solution(t, mode)
        sols.append(replace(base, lat=lat + drift / 6.36e6, lon=lon, heading=ang % (2 * math.pi),
                            vms_scale_factor=2e-3 * (1 - math.exp(-k * dt / 60)),
                            accel_bias=(1e-4, -2e-4, 5e-5), gyro_bias=(1e-7, 0.0, -1e-7)))
        ts.append(t)
        truth_lat.append(lat)
        truth_lon.append(lon)
    truth = SimpleNamespace(t=np.array(ts), lat=np.array(truth_lat), lon=np.array(truth_lon))
    vms = SimpleNamespace(t=np.array(ts), scale_factor=np.full(n, 2e-3),
                          boresight_azimuth=np.full(n, 0.004), boresight_pitch=np.full(n, -0.002))
    return sols, truth, vms


def test_report_files(tmp_path):
    sols, truth, vms = loop()
    files = write_report(ReportInput(sols, truth=truth, vms_truth=vms,
                                     outages=[(T0 + 200, T0 + 320)],
                                     metrics={"horizontal_rms_m": 0.9}, title="loop"), tmp_path)
    names = {f.name for f in files}
    assert names == {"track.png", "error.png", "sensors.png", "summary.html"}
    for f in files:
        assert f.stat().st_size > 5000
    assert (tmp_path / "track.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (tmp_path / "summary.html").read_text()
    assert page.count("data:image/png;base64,") == 3
    assert "<th>horizontal rms, moving (m)</th><td>0.900</td>" in page


def test_summary_rows_label_every_figure_once():
    """The `process` JSON's figures appear under labels with units, each once, the solutions
    counted once; the spans not DGPS-aided come from the modes, the windows asked for apart."""
    from surveynav.outputs.report import series, summary_rows

    sols, truth, _ = loop()
    metrics = {"solutions": len(sols), "imu_samples": 60000, "duration_s": 600.0,
               "motion_start_t": 345612.5, "horizontal_rms_m": 0.9, "cep50_m": None,
               "wall_s": 1.5, "realtime_factor": 400.0, "outages": [], "mode_fraction": {},
               "outage_max_horizontal_rms_m": 0.0}  # what evaluate gives without windows
    inp = ReportInput(sols, truth=truth, outages=[(T0 + 200, T0 + 320)], metrics=metrics)
    rows = dict(summary_rows(inp, series(inp)))
    assert len(rows) == len(summary_rows(inp, series(inp)))  # no label twice
    assert rows["solutions"] == str(len(sols))
    assert rows["IMU record (s)"] == "600.0" and rows["solutions span (s)"] == "599.5"
    assert rows["vehicle starts moving (GPS s)"] == "345612.500"
    assert rows["real-time factor (x)"] == "400" and "CEP50, moving (m)" not in rows  # None
    assert rows["spans not DGPS-aided"] == "1" and rows["longest span not DGPS-aided (s)"] == "120.0"
    assert rows["requested outage / INS/VMS windows"] == "1"
    assert not any("_" in label for label in rows)  # no raw JSON key
    assert not any(label.startswith("windows:") for label in rows)  # none asked for: no figure
    with_windows = replace(inp, metrics=metrics | {"outages": [{"start_s": 200.0, "end_s": 320.0}],
                                                   "outage_max_horizontal_rms_m": 2.9})
    assert dict(summary_rows(with_windows, series(inp)))[
        "windows: rms of max horizontal error (m)"] == "2.900"
    # a span in the data that no window asked for is counted all the same
    rows = dict(summary_rows(replace(inp, outages=()), series(inp)))
    assert rows["spans not DGPS-aided"] == "1" and "requested outage / INS/VMS windows" not in rows


def test_report_without_truth(tmp_path):
    sols, _, _ = loop(n=300)
    files = write_report(ReportInput(sols), tmp_path)
    assert all(f.exists() for f in files)


def test_error_figure_counts_time_from_the_first_imu_sample(tmp_path):
    """`report --gnss-outages 300:360` counts from the first IMU sample (as `process` does), not
    from the first solution after the alignment: the axis starts there and the window is shaded
    at 300-360 on it."""
    import matplotlib

    from surveynav.outputs.report import plot_error, series

    matplotlib.use("Agg")
    sols, truth, _ = loop(n=600)
    imu_start = T0 - 144.0  # the solutions begin after a 144 s static alignment
    inp = ReportInput(sols, truth=truth, outages=[(imu_start + 300.0, imu_start + 360.0)],
                      t0=imu_start)
    s = series(inp)
    assert s.t0 == imu_start and abs(s.t[0] - 144.0) < 1e-9
    fig = plot_error(s, inp.outages, tmp_path / "error.png", "loop")
    ax = fig.axes[0]
    spans = [p.get_x() for p in ax.patches], [p.get_x() + p.get_width() for p in ax.patches]
    assert np.allclose(spans, [[300.0], [360.0]])
    assert f"{imu_start:.1f}" in ax.get_xlabel()
