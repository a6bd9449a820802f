"""``surveynav export``: one entry point over the trajectory file writers."""

from __future__ import annotations

import enum
import math
from pathlib import Path
from typing import Sequence

from ..types import GnssFix, NavMode, Solution
from .geo_formats import write_geojson, write_kml
from .nmea_out import write_nmea_file
from .sbet import write_sbet, write_smrmsg
from .traj_csv import write_trajectory_csv


class ExportFormat(enum.Enum):
    CSV = "csv"  # header with units (traj_csv)
    GEOJSON = "geojson"  # FeatureCollection with one LineString
    KML = "kml"  # gx:Track with times, plus a LineString
    SBET = "sbet"  # Applanix binary, 17 float64 per record
    SMRMSG = "smrmsg"  # the SBET's accuracy file (POSPac smrmsg), 10 float64 per record
    NMEA = "nmea"  # NMEA 0183 log: GGA, RMC, VTG, GST, HDT, ZDA per solution


def decimate(solutions: Sequence[Solution], interval_s: float) -> list[Solution]:
    """One solution per ``interval_s`` seconds of GPS time (all when 0): the first at or after
    each whole multiple of it, as the live outputs' rate does, so that 1 s lands on the 1 Hz
    GNSS epochs and a gap in the record does not shift the rest; aligning ones are dropped."""
    out: list[Solution] = []
    last = None
    for sol in solutions:
        if sol.mode is NavMode.ALIGNING:
            continue
        if interval_s <= 0.0:
            out.append(sol)
            continue
        slot = math.floor(sol.t / interval_s + 1e-6)  # 1e-6 of a period: float round-off
        if slot != last:
            out.append(sol)
            last = slot
    return out


def write_trajectory(fmt: str | ExportFormat, path: Path, solutions: Sequence[Solution], *,
                     week: int = 0, fixes: Sequence[GnssFix] = ()) -> int:
    """Write ``solutions`` in ``fmt``; returns the number of points written. ``fixes`` (the
    receiver's, time-ordered) fill NMEA's GGA fields that come from the receiver."""
    fmt = ExportFormat(fmt)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt is ExportFormat.NMEA:
        return write_nmea_file(path, solutions, fixes, week=week)
    if fmt is ExportFormat.CSV:
        return write_trajectory_csv(path, solutions, week=week)
    if fmt is ExportFormat.SBET:
        return write_sbet(path, solutions)
    if fmt is ExportFormat.SMRMSG:
        return write_smrmsg(path, solutions)
    if fmt is ExportFormat.GEOJSON:
        write_geojson(path, solutions, name=path.stem, week=week)
    else:
        write_kml(path, solutions, name=path.stem, week=week)
    return len(solutions)
