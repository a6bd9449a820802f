"""The GeoJSON and KML exports as a GIS reads them: GDAL (QGIS, ArcGIS Pro and most GIS tools
read vector files through it) converts each file to GeoJSON with ``ogr2ogr``, and the
coordinates and times it reads must be the solutions'. Needs Debian's gdal-bin (.ci/run
installs it); skipped where ``ogr2ogr`` is absent."""

from __future__ import annotations

import json
import math
import shutil
import subprocess

import pytest

from surveynav.outputs.geo_formats import write_geojson, write_kml
from surveynav.outputs.gpstime import iso_utc

from .conftest import T0, make_solution

pytestmark = pytest.mark.skipif(shutil.which("ogr2ogr") is None,
                                reason="ogr2ogr (Debian gdal-bin) not installed")

WEEK = 2400


@pytest.fixture
def track():
    # a turning track so that a reader swapping or rounding coordinates cannot match by luck
    return [make_solution(T0 + k, track_deg=30.0 + 2.0 * k) for k in range(40)]


def _gdal_read(path) -> dict:
    out = subprocess.run(["ogr2ogr", "-f", "GeoJSON", "/vsistdout/", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def _assert_same_line(coords, track, *, heights: bool = True):
    assert len(coords) == len(track)
    for (lon, lat, h), sol in zip(coords, track):
        assert lon == pytest.approx(math.degrees(sol.lon), abs=2e-9)
        assert lat == pytest.approx(math.degrees(sol.lat), abs=2e-9)
        if heights:
            assert h == pytest.approx(sol.h, abs=1e-3)


def _utc_seconds(iso: str) -> str:
    # GDAL writes whole seconds without the fraction when it is zero: compare to the second
    return iso[:19]


def test_gdal_reads_the_geojson_line_with_its_coordinates_and_times(tmp_path, track):
    path = tmp_path / "t.geojson"
    write_geojson(path, track, week=WEEK)
    doc = _gdal_read(path)
    assert len(doc["features"]) == 1
    feature = doc["features"][0]
    assert feature["geometry"]["type"] == "LineString"
    _assert_same_line(feature["geometry"]["coordinates"], track)
    props = feature["properties"]
    assert _utc_seconds(props["start_time"]) == _utc_seconds(iso_utc(track[0].t, week=WEEK))
    assert _utc_seconds(props["end_time"]) == _utc_seconds(iso_utc(track[-1].t, week=WEEK))
    assert props["points"] == len(track)


def test_gdal_reads_the_kml_track_and_line(tmp_path, track):
    path = tmp_path / "t.kml"
    write_kml(path, track, week=WEEK)
    doc = _gdal_read(path)
    by_name = {f["properties"]["Name"]: f for f in doc["features"]}
    assert set(by_name) == {"surveynav track", "surveynav line"}
    timed = by_name["surveynav track"]
    _assert_same_line(timed["geometry"]["coordinates"], track)
    assert _utc_seconds(timed["properties"]["begin"]) == _utc_seconds(iso_utc(track[0].t, week=WEEK))
    assert _utc_seconds(timed["properties"]["end"]) == _utc_seconds(iso_utc(track[-1].t, week=WEEK))
    line = by_name["surveynav line"]
    assert line["geometry"]["type"] == "LineString"
    assert line["properties"]["altitudeMode"] == "clampToGround"
    _assert_same_line(line["geometry"]["coordinates"], track)
