"""Trajectory files: SBET byte layout and round trip, GeoJSON and KML well-formed, CSV header."""

from __future__ import annotations

import csv
import json
import math
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from surveynav.outputs.geo_formats import GX_NS, KML_NS, write_geojson, write_kml
from surveynav.outputs.sbet import (RECORD_BYTES, read_sbet, true_heading, velocity_ned,
                                    write_sbet)
from surveynav.outputs.traj_csv import SOLUTION_COLUMNS, write_trajectory_csv

from .conftest import T0, make_solution


@pytest.fixture
def track():
    return [make_solution(T0 + 0.1 * k) for k in range(50)]


def test_sbet_byte_layout(tmp_path, track):
    path = tmp_path / "sbet.out"
    assert write_sbet(path, track[:2]) == 2
    data = path.read_bytes()
    assert RECORD_BYTES == 136 and len(data) == 2 * 136
    first = struct.unpack("<17d", data[:136])
    sol = track[0]
    assert first[0] == pytest.approx(3600.0)  # seconds of the GPS week
    assert first[1:4] == pytest.approx((sol.lat, sol.lon, sol.h))
    assert first[7:9] == pytest.approx((sol.roll, sol.pitch))
    assert first[10] == pytest.approx(-sol.wander_angle)
    assert first[9] - first[10] == pytest.approx(sol.heading)  # Applanix: true = platform - wander
    speed = math.hypot(first[4], first[5])
    assert speed == pytest.approx(10.0) and first[6] == pytest.approx(-0.1)
    # specific force (0.1, 0, -9.8) with gravity removed; rates as given
    assert first[11] == pytest.approx(0.1 - 9.797 * math.sin(sol.pitch), abs=0.01)
    assert abs(first[13]) < 0.05
    assert first[14:17] == pytest.approx(sol.rate_body)


def test_sbet_round_trip(tmp_path, track):
    path = tmp_path / "sbet.out"
    write_sbet(path, track)
    rec = read_sbet(path)
    assert len(rec) == len(track)
    np.testing.assert_allclose(rec["latitude"], [s.lat for s in track], rtol=0, atol=1e-15)
    np.testing.assert_allclose(true_heading(rec), [s.heading for s in track], atol=1e-12)
    np.testing.assert_allclose(velocity_ned(rec), [s.vel_ned for s in track], atol=1e-12)
    (tmp_path / "bad.out").write_bytes(b"\0" * 100)
    with pytest.raises(ValueError):
        read_sbet(tmp_path / "bad.out")


def test_geojson_linestring(tmp_path, track):
    path = tmp_path / "t.geojson"
    write_geojson(path, track)
    doc = json.loads(path.read_text())
    geom = doc["features"][0]["geometry"]
    assert doc["type"] == "FeatureCollection" and geom["type"] == "LineString"
    lon, lat, h = geom["coordinates"][0]
    assert (lat, lon) == pytest.approx((math.degrees(track[0].lat), math.degrees(track[0].lon)))
    assert len(geom["coordinates"]) == len(track)


def test_kml_track(tmp_path, track):
    path = tmp_path / "t.kml"
    write_kml(path, track)
    root = ET.parse(path).getroot()
    ns = {"k": KML_NS, "gx": GX_NS}
    whens = root.findall(".//gx:Track/k:when", ns)
    coords = root.findall(".//gx:Track/gx:coord", ns)
    assert len(whens) == len(coords) == len(track)
    assert whens[0].text == "2026-01-04T00:59:42.000Z"
    lon, lat, _ = map(float, coords[0].text.split())
    assert lat == pytest.approx(math.degrees(track[0].lat))
    line = root.find(".//k:LineString/k:coordinates", ns).text.split()
    assert len(line) == len(track)


def test_csv_header_and_units(tmp_path, track):
    path = tmp_path / "t.csv"
    assert write_trajectory_csv(path, track) == len(track)
    rows = list(csv.DictReader(path.open()))
    assert tuple(rows[0])[:len(SOLUTION_COLUMNS)] == SOLUTION_COLUMNS
    assert float(rows[0]["lat_deg"]) == pytest.approx(math.degrees(track[0].lat), abs=1e-10)
    assert rows[0]["mode"] == "DGPS_INS" and rows[0]["gps_week"] == "2400"


def test_exported_csv_reads_back_and_gives_the_same_sbet(tmp_path, track):
    """`export --format csv` is readable by the solution CSV reader, with the wander angle,
    biases, specific force and rates, so an SBET made from it matches one made from the run."""
    from dataclasses import replace

    from surveynav.outputs.sbet import sbet_record
    from surveynav.solution_io import read_solutions_csv

    track = [replace(s, accel_bias=(1e-3, -2e-3, 5e-4), gyro_bias=(1e-6, -3e-6, 2e-6))
             for s in track]
    path = tmp_path / "export.csv"
    write_trajectory_csv(path, track, week=2400)
    back = read_solutions_csv(path)
    assert len(back) == len(track)
    for orig, got in zip(track[::7], back[::7]):
        assert got.wander_angle == pytest.approx(orig.wander_angle, abs=1e-9)
        assert got.accel_bias == pytest.approx(orig.accel_bias, abs=1e-7)
        assert got.gyro_bias == pytest.approx(orig.gyro_bias, abs=1e-10)
        assert got.accel_body == pytest.approx(orig.accel_body, abs=1e-6)
        assert got.rate_body == pytest.approx(orig.rate_body, abs=1e-9)
        assert got.mode is orig.mode and got.lat == pytest.approx(orig.lat, abs=1e-11)
        # the SBET records agree to the CSV's precision (velocities to 0.1 mm/s)
        np.testing.assert_allclose(sbet_record(got), sbet_record(orig), rtol=0, atol=1e-4)


def test_a_csv_with_other_columns_is_refused(tmp_path):
    from surveynav.errors import DatasetError
    from surveynav.solution_io import read_solutions_csv

    path = tmp_path / "other.csv"
    path.write_text("t,lat,lon\n1,2,3\n")
    with pytest.raises(DatasetError, match="header differs"):
        read_solutions_csv(path)


def test_sbet_from_a_solution_csv_without_specific_force(tmp_path, track):
    """A `process --out` CSV has neither wander angle nor specific force: the SBET then has
    wander 0 with x/y north/east (consistent: true heading = platform heading), and zero body
    acceleration instead of gravity alone."""
    from surveynav.outputs.sbet import sbet_record
    from surveynav.solution_io import read_solutions_csv, write_solutions_csv

    path = tmp_path / "solution.csv"
    write_solutions_csv(path, track)
    sol = read_solutions_csv(path)[3]
    rec = sbet_record(sol)
    assert rec[10] == 0.0 and rec[9] == pytest.approx(track[3].heading, abs=1e-8)
    assert rec[4:6] == pytest.approx(track[3].vel_ned[:2], abs=1e-4)
    assert rec[11:14] == (0.0, 0.0, 0.0)


def test_export_interval_keeps_whole_multiples_of_gps_time():
    """--interval S keeps the first solution at or after each multiple of S seconds of GPS time,
    whatever the first epoch, and a gap does not shift the points after it."""
    from surveynav.outputs.export import decimate
    from surveynav.types import NavMode

    from .conftest import make_solution

    t0 = 345648.02
    ts = [round(t0 + 0.01 * k, 2) for k in range(300) if not 95 <= k < 137]  # 345648.97-.38 lost
    sols = [make_solution(t) for t in ts]
    kept = [s.t for s in decimate(sols, 1.0)]
    assert kept == [345648.02, 345649.39, 345650.0, 345651.0]  # back on the second after the gap
    kept = [s.t for s in decimate(sols, 0.5)]
    assert kept[:5] == [345648.02, 345648.5, 345649.39, 345649.5, 345650.0]
    assert len(decimate(sols, 0.0)) == len(sols)
    aligning = [make_solution(t0 - 1.0, NavMode.ALIGNING)] + sols
    assert decimate(aligning, 1.0)[0].t == 345648.02
