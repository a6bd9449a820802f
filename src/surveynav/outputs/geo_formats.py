"""GeoJSON and KML views of a trajectory, for a quick look in any GIS or Google Earth.

Coordinates are WGS84 degrees (RFC 7946 / KML 2.2 order: longitude, latitude, height). Heights
are ellipsoidal; KML's ``absolute`` altitude means above mean sea level, so the KML track is
clamped to the ground unless ``absolute=True`` is asked for (then off by the geoid separation).
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

from ..errors import DatasetError
from ..types import Solution
from .gpstime import iso_utc

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"
# 1e-9 deg is 0.1 mm: more digits would only make the files bigger.
DIGITS = 9


def _coord(sol: Solution) -> list[float]:
    return [round(math.degrees(sol.lon), DIGITS), round(math.degrees(sol.lat), DIGITS),
            round(sol.h, 3)]


def to_geojson(solutions: Sequence[Solution], *, name: str = "surveynav", week: int = 0) -> dict:
    """A FeatureCollection with one LineString feature for the whole trajectory."""
    if len(solutions) < 2:
        raise DatasetError(f"{len(solutions)} solution(s): a LineString needs at least two")
    modes = sorted({s.mode.value for s in solutions})
    feature = {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": [_coord(s) for s in solutions]},
        "properties": {
            "name": name, "start_time": iso_utc(solutions[0].t, week=week),
            "end_time": iso_utc(solutions[-1].t, week=week), "points": len(solutions),
            "height": "ellipsoidal WGS84, m", "modes": modes,
        },
    }
    return {"type": "FeatureCollection", "features": [feature]}


def write_geojson(path: str | Path, solutions: Sequence[Solution], **kwargs) -> None:
    Path(path).write_text(json.dumps(to_geojson(solutions, **kwargs), separators=(",", ":")))


def to_kml(solutions: Sequence[Solution], *, name: str = "surveynav", week: int = 0,
           absolute: bool = False) -> ET.ElementTree:
    """A KML document holding the trajectory twice: a timed ``gx:Track`` and a ``LineString``
    (the plain form that readers without Google's extensions understand)."""
    ET.register_namespace("", KML_NS)
    ET.register_namespace("gx", GX_NS)
    k, gx = f"{{{KML_NS}}}", f"{{{GX_NS}}}"
    root = ET.Element(k + "kml")
    doc = ET.SubElement(root, k + "Document")
    ET.SubElement(doc, k + "name").text = name
    altitude_mode = "absolute" if absolute else "clampToGround"
    track_pm = ET.SubElement(doc, k + "Placemark")
    ET.SubElement(track_pm, k + "name").text = f"{name} track"
    track = ET.SubElement(track_pm, gx + "Track")
    ET.SubElement(track, k + "altitudeMode").text = altitude_mode
    for sol in solutions:
        ET.SubElement(track, k + "when").text = iso_utc(sol.t, week=week)
    for sol in solutions:
        ET.SubElement(track, gx + "coord").text = " ".join(f"{v}" for v in _coord(sol))
    line_pm = ET.SubElement(doc, k + "Placemark")
    ET.SubElement(line_pm, k + "name").text = f"{name} line"
    line = ET.SubElement(line_pm, k + "LineString")
    ET.SubElement(line, k + "altitudeMode").text = altitude_mode
    ET.SubElement(line, k + "coordinates").text = " ".join(
        ",".join(f"{v}" for v in _coord(sol)) for sol in solutions)
    return ET.ElementTree(root)


def write_kml(path: str | Path, solutions: Sequence[Solution], **kwargs) -> None:
    tree = to_kml(solutions, **kwargs)
    tree.write(path, encoding="utf-8", xml_declaration=True)
