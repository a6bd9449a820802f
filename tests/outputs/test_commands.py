"""`surveynav export` and `surveynav report` end to end, from a solution CSV."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from surveynav.cli import main
from surveynav.outputs.sbet import read_sbet
from surveynav.solution_io import write_solutions_csv

from .conftest import T0, make_solution


@pytest.fixture
def solution_csv(tmp_path):
    path = tmp_path / "solution.csv"
    write_solutions_csv(path, [make_solution(T0 + 0.1 * k) for k in range(100)])
    return path


@pytest.mark.parametrize("fmt", ["csv", "geojson", "kml", "sbet", "smrmsg", "nmea"])
def test_export_formats(tmp_path, solution_csv, fmt):
    out = tmp_path / f"track.{fmt}"
    assert main(["export", str(solution_csv), "--format", fmt, "--out", str(out),
                 "--interval", "0.5"]) == 0
    if fmt == "sbet":
        assert len(read_sbet(out)) == 20
    elif fmt == "smrmsg":
        from surveynav.outputs.sbet import read_smrmsg

        acc = read_smrmsg(out)  # make_solution: sigma N, E, D 0.5, 0.4, 0.9 m; heading 3 mrad
        assert len(acc) == 20 and acc["east_position_rms"][0] == 0.4
        assert acc["heading_rms"][0] == pytest.approx(3e-3 * 180 / 3.141592653589793 * 60, rel=1e-5)
    elif fmt == "geojson":
        assert len(json.loads(out.read_text())["features"][0]["geometry"]["coordinates"]) == 20
    elif fmt == "kml":
        ET.parse(out)
    elif fmt == "nmea":  # no receiver fixes in a solution CSV: GGA quality 1 while aided
        lines = out.read_bytes().split(b"\r\n")[:-1]
        assert len(lines) == 6 * 20 and lines[0].startswith(b"$GNGGA") and b",1,00," in lines[0]
    else:
        assert len(out.read_text().splitlines()) == 21


def test_report_from_csv(tmp_path, solution_csv):
    out = tmp_path / "report"
    assert main(["report", str(solution_csv), "--out", str(out), "--gnss-outages", "2:5"]) == 0
    assert {p.name for p in out.iterdir()} == {"track.png", "error.png", "sensors.png",
                                                "summary.html"}


def test_smooth_refuses_a_csv(tmp_path, solution_csv, capsys):
    assert main(["smooth", str(solution_csv)]) == 2
    assert "data set folder or an MCAP log" in capsys.readouterr().err


def test_export_sbet_of_a_smoothed_data_set(tmp_path):
    """From a simulated data set: engine, RTS, SBET whose heading and position match the truth."""
    import numpy as np

    from surveynav.dataset import write_dataset
    from surveynav.outputs.sbet import true_heading
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    drive = simulate(load_scenario("short"), seed=5)
    folder = tmp_path / "ds"
    write_dataset(drive, folder)
    out = tmp_path / "sbet.out"
    assert main(["export", str(folder), "--format", "sbet", "--method", "rts", "--out", str(out),
                 "--interval", "1", "--no-progress"]) == 0
    rec = read_sbet(out)
    assert len(rec) > 50
    truth = drive.truth
    sow = np.mod(truth.t, 604800.0)
    heading_err = np.angle(np.exp(1j * (true_heading(rec) - np.interp(rec["time"], sow,
                                                                        np.unwrap(truth.heading)))))
    assert np.degrees(np.abs(heading_err)).max() < 0.5
    lat_err_m = (rec["latitude"] - np.interp(rec["time"], sow, truth.lat)) * 6.36e6
    assert np.abs(lat_err_m).max() < 5.0


def test_unusable_solution_csvs_are_named_errors(tmp_path, solution_csv, capsys):
    """A header-only CSV, a binary file and a one-row CSV stop export and report with a message
    (before: an empty KML with exit 0, or a traceback)."""
    lines = solution_csv.read_text().splitlines()
    header_only = tmp_path / "header.csv"
    header_only.write_text(lines[0] + "\n")
    binary = tmp_path / "binary.csv"
    binary.write_bytes(bytes(range(256)) * 8)
    one_row = tmp_path / "one.csv"
    one_row.write_text("\n".join(lines[:2]) + "\n")
    for path, words in ((header_only, "no solutions"), (binary, "not ASCII text")):
        for argv in (["export", str(path), "--format", "kml", "--out", str(tmp_path / "t.kml")],
                     ["report", str(path), "--out", str(tmp_path / "r")]):
            assert main(argv) == 2
            assert words in capsys.readouterr().err
    assert main(["report", str(one_row), "--out", str(tmp_path / "r1")]) == 2
    assert "a report needs at least two" in capsys.readouterr().err
    assert not (tmp_path / "t.kml").exists() and not (tmp_path / "r").exists()


def test_rows_without_a_finite_position_are_dropped_with_a_warning(tmp_path, solution_csv, caplog):
    """A NaN latitude (a hand-edited or damaged file) is not written into the GeoJSON as a bare
    NaN, which is not JSON."""
    lines = solution_csv.read_text().splitlines()
    fields = lines[5].split(",")
    fields[1] = "nan"
    lines[5] = ",".join(fields)
    damaged = tmp_path / "damaged.csv"
    damaged.write_text("\n".join(lines) + "\n")
    out = tmp_path / "t.geojson"
    assert main(["export", str(damaged), "--format", "geojson", "--out", str(out)]) == 0
    doc = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the GeoJSON"))
    assert len(doc["features"][0]["geometry"]["coordinates"]) == 99
    assert "dropped 1 line(s)" in caplog.text and "line 6" in caplog.text


def test_export_dates_come_from_the_data_sets_week(tmp_path, capsys):
    """A simulated set says its week ([source] gps_week, 1170 for the paper's 2002 drive): the KML
    carries 2002 dates, with 2002's 13 leap seconds; its CSV without --gps-week warns."""
    data = tmp_path / "set"
    assert main(["simulate", "--scenario", "short", "--out", str(data), "--duration", "70"]) == 0
    kml = tmp_path / "t.kml"
    assert main(["export", str(data), "--format", "kml", "--out", str(kml), "--no-progress"]) == 0
    first = ET.parse(kml).getroot().find(".//{http://www.google.com/kml/ext/2.2}Track/"
                                          "{http://www.opengis.net/kml/2.2}when").text
    assert first.startswith("2002-06-13T00:00:")
    capsys.readouterr()
    assert main(["process", str(data), "--no-progress"]) == 0
    csv_out = tmp_path / "t.csv"
    assert main(["export", str(data / "solution_proposed.csv"), "--format", "csv",
                 "--out", str(csv_out)]) == 0
    assert "UTC dates are in January 1980; give --gps-week" in capsys.readouterr().err
    assert main(["export", str(data / "solution_proposed.csv"), "--format", "csv",
                 "--out", str(csv_out), "--gps-week", "1170"]) == 0
    assert "warning" not in capsys.readouterr().err
    assert ",2002-06-13T00:00:" in csv_out.read_text().splitlines()[1]


def test_sbet_from_a_csv_without_body_rates_says_so(tmp_path, capsys):
    """A `process` CSV has no specific force, rates or wander angle: the SBET gets 0 there, and
    export says where to take them from; an exported CSV (which has them) gets no warning."""
    from dataclasses import replace

    plain = tmp_path / "plain.csv"
    write_solutions_csv(plain, [replace(make_solution(T0 + 0.1 * k), accel_body=(0.0, 0.0, 0.0),
                                        rate_body=(0.0, 0.0, 0.0), wander_angle=0.0)
                                for k in range(20)])
    assert main(["export", str(plain), "--format", "sbet", "--out", str(tmp_path / "p.sbet")]) == 0
    assert "the SBET has 0 there" in capsys.readouterr().err
    full = tmp_path / "full.csv"
    from surveynav.outputs.traj_csv import write_trajectory_csv
    write_trajectory_csv(full, [make_solution(T0 + 0.1 * k) for k in range(20)], week=2400)
    assert main(["export", str(full), "--format", "sbet", "--out", str(tmp_path / "f.sbet")]) == 0
    assert "the SBET has 0 there" not in capsys.readouterr().err


def test_smrmsg_matches_the_sbet_record_for_record(tmp_path):
    """The SBET's accuracy file: one record per SBET record at the same time, the estimate's
    1-sigma position and velocity in m and m/s and attitude in arc minutes; the smoother's
    sigmas, smaller than the forward filter's in a GNSS outage."""
    import math

    import numpy as np

    from surveynav.dataset import write_dataset
    from surveynav.outputs.sbet import read_smrmsg
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario
    from surveynav.solution_io import read_solutions_csv

    folder = tmp_path / "ds"
    write_dataset(simulate(load_scenario("short"), seed=5), folder)
    flags = ["--interval", "1", "--no-progress", "--gnss-outages", "100:120", "--no-odometer"]
    rms = {}
    for method in ("forward", "rts"):
        sbet, smrmsg = tmp_path / f"sbet_{method}.out", tmp_path / f"smrmsg_{method}.out"
        for fmt, out in (("sbet", sbet), ("smrmsg", smrmsg), ("csv", tmp_path / f"{method}.csv")):
            assert main(["export", str(folder), "--format", fmt, "--method", method,
                         "--out", str(out), *flags]) == 0
        rec, acc = read_sbet(sbet), read_smrmsg(smrmsg)
        assert smrmsg.stat().st_size == 80 * len(acc) and len(acc) == len(rec) > 50
        assert np.array_equal(acc["time"], rec["time"])
        sols = read_solutions_csv(tmp_path / f"{method}.csv")
        assert len(sols) == len(acc)
        for s, r in zip(sols[::10], acc[::10]):
            # (the CSV has 4 decimals of m and m/s)
            assert (r["north_position_rms"], r["east_position_rms"], r["down_position_rms"]) == \
                pytest.approx(s.sigma_pos_ned, abs=5.1e-5)
            assert r["north_velocity_rms"] == pytest.approx(s.sigma_vel_ned[0], abs=5.1e-5)
            assert r["heading_rms"] == pytest.approx(math.degrees(s.sigma_att[2]) * 60, rel=1e-4)
        rms[method] = acc
    # the largest horizontal sigma is the free-inertial outage's: halved at least by smoothing
    fwd, rts = (np.hypot(rms[m]["north_position_rms"], rms[m]["east_position_rms"]).max()
                for m in ("forward", "rts"))
    assert rts < fwd / 2


def test_export_nmea_log_of_a_data_set(tmp_path):
    """An NMEA 0183 log of the post-processed trajectory: every sentence parses with a good
    checksum (pynmeagps), GGA carries the exported positions and UTC times of the CSV export of
    the same flags, the receiver's quality (DGPS) while aided and 6 in a GNSS outage."""
    import math

    import pynmeagps

    from surveynav.dataset import write_dataset
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario
    from surveynav.solution_io import read_solutions_csv

    folder = tmp_path / "ds"
    write_dataset(simulate(load_scenario("short"), seed=5), folder)
    flags = ["--interval", "1", "--no-progress", "--method", "rts", "--gnss-outages", "100:120"]
    assert main(["export", str(folder), "--format", "nmea", "--out", str(tmp_path / "t.nmea"),
                 *flags]) == 0
    assert main(["export", str(folder), "--format", "csv", "--out", str(tmp_path / "t.csv"),
                 *flags]) == 0
    raw = (tmp_path / "t.nmea").read_bytes()
    assert raw.endswith(b"\r\n")
    msgs = [pynmeagps.NMEAReader.parse(line, validate=pynmeagps.VALCKSUM)
            for line in raw.split(b"\r\n")[:-1]]
    ggas = [m for m in msgs if m.msgID == "GGA"]
    sols = read_solutions_csv(tmp_path / "t.csv")
    rows = [line.split(",") for line in (tmp_path / "t.csv").read_text().splitlines()[1:]]
    assert len(ggas) == len(sols) > 50 and len(msgs) == 6 * len(ggas)
    for gga, sol, row in zip(ggas, sols, rows):
        assert gga.lat == pytest.approx(math.degrees(sol.lat), abs=2e-9)
        assert gga.lon == pytest.approx(math.degrees(sol.lon), abs=2e-9)
        assert gga.time.strftime("%H:%M:%S") == row[23][11:19]  # the CSV's utc column
    qualities = {(s.mode.value, g.quality) for s, g in zip(sols, ggas)}
    assert ("DGPS_INS", 2) in qualities and ("INS_VMS", 6) in qualities, qualities
    assert all(q == 6 for m, q in qualities if m != "DGPS_INS")
