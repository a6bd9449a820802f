"""`surveynav simulate` + `surveynav process` end to end on a short simulated data set (real engine)."""

import json

import pytest

from surveynav import cli
from surveynav.solution_io import COLUMNS, read_solutions_csv

JSON_KEYS = {"imu_samples": int, "duration_s": float, "wall_s": float, "realtime_factor": float,
             "horizontal_rms_m": float, "vertical_rms_m": float, "cep50_m": float, "outages": list,
             "outage_max_horizontal_rms_m": float}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("proc") / "short"
    assert cli.main(["simulate", "--scenario", "short", "--seed", "3", "--out", str(out)]) == 0
    return out


def test_process_writes_solution_and_json(dataset, tmp_path, capsys):
    js, csv = tmp_path / "r.json", tmp_path / "sol.csv"
    rc = cli.main(["process", str(dataset), "--gnss-outages", "85:95,120:130", "--json", str(js),
                   "--out", str(csv), "--no-progress"])
    assert rc == 0
    report = json.loads(js.read_text())
    for key, typ in JSON_KEYS.items():
        assert isinstance(report[key], typ), key
    assert report["imu_samples"] == 14953
    assert report["duration_s"] == pytest.approx(149.52, abs=0.01)
    assert report["realtime_factor"] == pytest.approx(report["duration_s"] / report["wall_s"])
    assert [(o["start_s"], o["end_s"]) for o in report["outages"]] == [(85.0, 95.0), (120.0, 130.0)]
    assert all(o["max_horizontal_error_m"] > 0.0 for o in report["outages"])
    # the outages really drop the fixes: no DGPS-aided solution inside them (once the filter's
    # gnss_timeout_s, 2.5 s, has passed without a fix)
    from surveynav.dataset import load_dataset
    from surveynav.types import NavMode

    t0 = load_dataset(dataset).imu[0].t
    sols = read_solutions_csv(csv)
    for a, b in ((85.0, 95.0), (120.0, 130.0)):
        inside = [s.mode for s in sols if t0 + a + 3.0 < s.t < t0 + b]
        assert inside and NavMode.DGPS_INS not in inside, (a, set(inside))
    assert any(s.mode is NavMode.DGPS_INS for s in sols if t0 + 100.0 < s.t < t0 + 115.0)
    # 90 s of driving with DGPS (0.76 m per axis) and the Table 1 IMU: metres, not tens of metres
    assert report["horizontal_rms_m"] < 3.0 and report["cep50_m"] < 3.0
    assert report["outage_max_horizontal_rms_m"] < 5.0
    assert csv.read_text().splitlines()[0] == ",".join(COLUMNS)
    assert len(read_solutions_csv(csv)) == report["solutions"] > 0
    text = capsys.readouterr().out
    assert "horizontal rms" in text and " m" in text and "real-time factor" in text


@pytest.mark.parametrize("extra", [["--strategy", "previous"], ["--no-odometer"]])
def test_process_variants_run(dataset, tmp_path, extra):
    js = tmp_path / "r.json"
    assert cli.main(["process", str(dataset), "--json", str(js), "--out", str(tmp_path / "s.csv"),
                     "--no-progress", *extra]) == 0
    report = json.loads(js.read_text())
    assert report["outages"] == [] and report["horizontal_rms_m"] < 5.0


def test_process_missing_folder_and_bad_windows(tmp_path, capsys):
    assert cli.main(["process", str(tmp_path / "nothing")]) == 2
    assert "nothing" in capsys.readouterr().err
    (tmp_path / "ds").mkdir()
    assert cli.main(["process", str(tmp_path / "ds")]) == 2
    assert "dataset.toml" in capsys.readouterr().err
    assert cli.main(["process", str(tmp_path / "ds"), "--gnss-outages", "10-20"]) == 2
    assert "START:END" in capsys.readouterr().err


def test_process_given_initial_state(dataset, tmp_path):
    """[init] mode = "given": processing starts at t from the given state (a recorded data set)."""
    import math
    import shutil

    from surveynav.dataset import load_dataset
    given = tmp_path / "given"
    shutil.copytree(dataset, given)
    tr = load_dataset(given).truth
    i = tr.index_at(tr.t[0] + 70.0)  # moving at 10 m/s
    toml = given / "dataset.toml"
    text = toml.read_text()
    head, tail = text.split("[init]")
    init = (f'[init]\nmode = "given"\nt = {tr.t[i]:.6f}\nlat_deg = {math.degrees(tr.lat[i]):.11f}\n'
            f"lon_deg = {math.degrees(tr.lon[i]):.11f}\nh_m = {tr.h[i]:.4f}\nvn_m_s = {tr.vel_ned[i, 0]:.5f}\n"
            f"ve_m_s = {tr.vel_ned[i, 1]:.5f}\nvd_m_s = {tr.vel_ned[i, 2]:.5f}\n"
            f"roll_deg = {math.degrees(tr.roll[i]):.6f}\npitch_deg = {math.degrees(tr.pitch[i]):.6f}\n"
            f"yaw_deg = {math.degrees(tr.heading[i]):.6f}\n\n[source]" + tail.split("[source]")[1])
    toml.write_text(head + init)
    js = tmp_path / "g.json"
    assert cli.main(["process", str(given), "--json", str(js), "--no-progress"]) == 0
    report = json.loads(js.read_text())
    first = read_solutions_csv(given / "solution_proposed.csv")[0]
    assert first.t == pytest.approx(tr.t[i] + 0.01, abs=1e-6)
    # the span processed, from t (the real-time factor is taken over it)
    last_imu = load_dataset(given).imu[-1].t
    assert report["duration_s"] == pytest.approx(last_imu - tr.t[i], abs=1e-6)
    assert report["horizontal_rms_m"] < 3.0
    # the fixes before t are not fed (they were, extrapolated over seconds, and mostly rejected)
    inn = report["innovations"]
    assert inn["gnss_rejected"] <= 2, inn
    fixes_after = sum(1 for f in load_dataset(given).gnss if f.t > tr.t[i])
    assert inn["gnss_accepted"] + inn["gnss_rejected"] <= fixes_after


def test_speed_odometer_at_200_hz(tmp_path):
    """A data set with odo.txt (forward speeds) and a 200 Hz IMU goes through the same path."""
    out = tmp_path / "odo"
    assert cli.main(["simulate", "--scenario", "short", "--seed", "4", "--out", str(out), "--imu-rate", "200",
                     "--odometer", "speed", "--duration", "120"]) == 0
    assert (out / "odo.txt").exists() and not (out / "wheel.txt").exists()
    js = tmp_path / "o.json"
    assert cli.main(["process", str(out), "--json", str(js), "--no-progress", "--gnss-outages", "80:95"]) == 0
    report = json.loads(js.read_text())
    assert report["imu_samples"] == 24000
    assert report["horizontal_rms_m"] < 3.0 and report["outages"][0]["max_horizontal_error_m"] < 5.0
