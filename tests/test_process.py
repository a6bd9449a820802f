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
    # and the samples counted are the ones processed, after t (were all of the file's)
    imu = load_dataset(given).imu
    assert report["imu_samples"] == sum(1 for s in imu if s.t > tr.t[i]) < len(imu)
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


def test_a_gap_in_the_data_is_listed_and_windows_outside_are_warned(dataset, tmp_path, capsys):
    """Fixes missing from gnss.txt (no window asked for) show as a span not DGPS-aided, in the
    JSON, the printed table and the report; a window outside the navigation is warned of."""
    import shutil

    from surveynav.dataset import load_dataset

    gap = tmp_path / "gap"
    shutil.copytree(dataset, gap)
    t0 = load_dataset(gap).imu[0].t
    for name in ("gnss.txt", "gnss_status.txt"):
        lines = (gap / name).read_text().splitlines()
        (gap / name).write_text("\n".join(
            ln for ln in lines if ln.startswith("#") or not 70.0 <= float(ln.split()[0]) - t0 < 81.0)
            + "\n")
    js = tmp_path / "g.json"
    assert cli.main(["process", str(gap), "--json", str(js), "--no-progress",
                     "--gnss-outages", "0:5,140:400"]) == 0
    cap = capsys.readouterr()
    assert "window 0:5 s ends before the navigation starts" in cap.err
    assert "window 140:400 s ends after the last solution" in cap.err
    spans = json.loads(js.read_text())["unaided_spans"]
    in_gap = [sp for sp in spans if 69.0 < sp["start_s"] < 81.0]
    assert len(in_gap) == 1, spans
    # the filter leaves DGPS/INS once gnss_timeout_s has passed without a fix, and is back with
    # the first fix after the gap (81 s, its NMEA latency aside)
    assert 71.0 < in_gap[0]["start_s"] < 74.0 and 80.5 < in_gap[0]["end_s"] < 82.0
    assert in_gap[0]["modes"] == ["INS_VMS"]
    assert any(sp["start_s"] >= 140.0 for sp in spans)  # the requested window, too
    # and the scenario's own GNSS outage (100-110 s) and degraded DGPS (120-125 s)
    assert any(100.0 < sp["start_s"] < 104.0 for sp in spans)
    assert any(120.0 < sp["start_s"] < 124.0 for sp in spans)
    row = next(ln for ln in cap.out.splitlines() if ln.startswith("not DGPS-aided"))
    assert f"{len(spans)} span(s)" in row and "longest" in row
    # without the removed fixes the data set has no span there
    assert cli.main(["process", str(dataset), "--json", str(js), "--no-progress",
                     "--out", str(tmp_path / "s.csv")]) == 0
    assert not [sp for sp in json.loads(js.read_text())["unaided_spans"] if 69.0 < sp["start_s"] < 81.0]
    # the report counts the gap although no window was asked for
    assert cli.main(["report", str(gap), "--out", str(tmp_path / "rep"), "--no-progress"]) == 0
    page = (tmp_path / "rep" / "summary.html").read_text()
    assert "<th>spans not DGPS-aided</th><td>" in page and "GNSS outages" not in page


def test_no_solution_says_why_from_the_data(dataset, tmp_path, capsys):
    """A run without a solution names the alignment's missing need: fixes, time, or rest."""
    import shutil

    nofix = tmp_path / "nofix"
    shutil.copytree(dataset, nofix)
    (nofix / "gnss.txt").write_text("")
    assert cli.main(["process", str(nofix), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "no solution: no GNSS fix up to the IMU data's end" in err and "do not cover" not in err
    # every fix dropped by the windows asked for: the same, and said so
    assert cli.main(["process", str(dataset), "--no-progress", "--out", str(tmp_path / "s.csv"),
                     "--gnss-outages", "0:200"]) == 0
    assert "no GNSS fix up to the IMU data's end" in capsys.readouterr().err
    short = tmp_path / "short"
    assert cli.main(["simulate", "--scenario", "short", "--duration", "20", "--out", str(short)]) == 0
    capsys.readouterr()
    assert cli.main(["process", str(short), "--no-progress"]) == 0
    assert "do not cover the alignment" in capsys.readouterr().err


@pytest.mark.parametrize("text", ["nan:5", "1:inf", "5:nan"])
def test_windows_must_be_finite(dataset, text, capsys):
    assert cli.main(["process", str(dataset), "--gnss-outages", text]) == 2
    assert "finite" in capsys.readouterr().err


def test_a_truth_that_misses_the_run_is_warned_of(dataset, tmp_path, capsys):
    """A --truth of another run (or on another time base) used to give null accuracy figures
    without a word; the moving part not covered is said as well."""
    rows = (dataset / "truth.txt").read_text().splitlines()
    shifted = tmp_path / "later.txt"
    shifted.write_text("\n".join(" ".join([r.split()[0], f"{float(r.split()[1]) + 5000:.6f}",
                                           *r.split()[2:]]) for r in rows) + "\n")
    static = tmp_path / "static.txt"
    static.write_text("\n".join(rows[:5500]) + "\n")  # 55 s: the car stands for its first 60 s
    for truth, words in ((shifted, "does not overlap the solutions"),
                         (static, "only before the vehicle moves")):
        for command in ("process", "smooth"):
            js = tmp_path / f"{command}.json"
            assert cli.main([command, str(dataset), "--truth", str(truth), "--json", str(js),
                             "--out", str(tmp_path / "s.csv"), "--no-progress"]) == 0
            err = capsys.readouterr().err
            assert f"surveynav {command}: warning: the truth" in err and words in err, err
            assert json.loads(js.read_text())["horizontal_rms_m"] is None
    assert cli.main(["process", str(dataset), "--out", str(tmp_path / "s.csv"),
                     "--no-progress"]) == 0
    assert "warning" not in capsys.readouterr().err
    empty = tmp_path / "empty.txt"
    empty.write_text("")  # was an IndexError traceback
    assert cli.main(["process", str(dataset), "--truth", str(empty), "--no-progress"]) == 2
    assert "no epochs in this truth file" in capsys.readouterr().err
