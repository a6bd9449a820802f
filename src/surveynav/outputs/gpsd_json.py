"""gpsd client-protocol messages (JSON objects) built from surveynav records. Pure, no sockets.

Field names, classes and units follow gpsd's ``gpsd_json(5)`` (protocol 3.14, gpsd 3.22): degrees,
metres, m/s, ISO 8601 UTC time. Error figures (``ep*``) are 95 % values derived from the filter's
covariance (see :func:`surveynav.outputs.live_common.accuracy`).
"""

from __future__ import annotations

import enum
import math

from ..types import GnssFix, NavMode, Solution
from .gpstime import LEAP_SECONDS, iso_utc
from .live_common import accuracy, differential, is_dead_reckoning, track_deg

# cgps warns unless "release" names the gpsd release it was built against; we speak 3.22's
# protocol, so we say so, and name ourselves in "rev".
RELEASE = "3.22"
REVISION = "surveynav"
PROTO_MAJOR = 3
PROTO_MINOR = 14


class GpsdMode(enum.IntEnum):
    """TPV ``mode``."""

    NOT_SEEN = 0
    NO_FIX = 1
    FIX_2D = 2
    FIX_3D = 3


class GpsdStatus(enum.IntEnum):
    """TPV ``status`` (gpsd's STATUS_* values)."""

    UNKNOWN = 0
    GPS = 1
    DGPS = 2
    RTK_FIX = 3
    RTK_FLT = 4
    DR = 5  # dead reckoning only
    GNSSDR = 6  # GNSS aided dead reckoning


def tpv_status(sol: Solution, fix: GnssFix | None) -> GpsdStatus:
    """Status of a fused solution: 2 DGPS-aided, 6 other GNSS aiding, 5 dead reckoning only."""
    if is_dead_reckoning(sol):
        return GpsdStatus.DR
    return GpsdStatus.DGPS if differential(fix) else GpsdStatus.GNSSDR


def version(release: str = RELEASE) -> dict:
    """The banner sent on connect and the reply to ``?VERSION``."""
    return {"class": "VERSION", "release": release, "rev": REVISION,
            "proto_major": PROTO_MAJOR, "proto_minor": PROTO_MINOR}


def devices(path: str, activated: str | None) -> dict:
    """``DEVICES`` listing the one virtual device (the fused navigation solution)."""
    dev = {"class": "DEVICE", "path": path, "driver": "surveynav", "flags": 1}
    if activated is not None:
        dev["activated"] = activated
    return {"class": "DEVICES", "devices": [dev]}


def _r(value: float, digits: int) -> float:
    return round(float(value), digits)


def no_fix_tpv(t: float | None, *, device: str, week: int = 0,
               leap_seconds: int = LEAP_SECONDS) -> dict:
    """``TPV`` with no position (``mode`` 1), as gpsd sends while its receiver has no fix: the
    filter aligning, or no solution at all (the IMU silent); ``time`` only when GPS time is known
    (``t``, GPS s)."""
    msg: dict = {"class": "TPV", "device": device}
    if t is not None:
        msg["time"] = iso_utc(t, week=week, leap_seconds=leap_seconds)
    msg.update(mode=int(GpsdMode.NO_FIX), status=int(GpsdStatus.UNKNOWN))
    return msg


def tpv(sol: Solution, fix: GnssFix | None, *, device: str, geoid_sep_m: float | None,
        week: int = 0, leap_seconds: int = LEAP_SECONDS) -> dict:
    """``TPV`` of one solution; ``mode`` 1 (no position) while the filter aligns.

    ``geoid_sep_m`` None (unknown): ``altMSL`` and ``geoidSep`` are left out (both are optional in
    gpsd_json(5)) rather than sent as the ellipsoidal height and 0.
    """
    if sol.mode is NavMode.ALIGNING:
        return no_fix_tpv(sol.t, device=device, week=week, leap_seconds=leap_seconds)
    msg: dict = {"class": "TPV", "device": device,
                 "time": iso_utc(sol.t, week=week, leap_seconds=leap_seconds)}
    acc = accuracy(sol)
    vn, ve, vd = sol.vel_ned
    msg.update(
        mode=int(GpsdMode.FIX_3D), status=int(tpv_status(sol, fix)), ept=0.005,
        # 9 decimals of a degree: 0.1 mm, below any survey need.
        lat=_r(math.degrees(sol.lat), 9), lon=_r(math.degrees(sol.lon), 9),
        altHAE=_r(sol.h, 4),
    )
    if geoid_sep_m is not None:
        msg.update(altMSL=_r(sol.h - geoid_sep_m, 4), geoidSep=_r(geoid_sep_m, 3))
    msg.update(
        velN=_r(vn, 4), velE=_r(ve, 4), velD=_r(vd, 4),
        speed=_r(math.hypot(vn, ve), 4), track=_r(track_deg(sol), 4), climb=_r(-vd, 4),
        epx=_r(acc.epx, 3), epy=_r(acc.epy, 3), eph=_r(acc.eph, 3), epv=_r(acc.epv, 3),
        eps=_r(acc.eps, 3), epc=_r(acc.epc, 3), epd=_r(acc.epd, 4),
    )
    # the corrections' age and station describe a DGPS-aided fix only (as gpsd, and as our GGA,
    # which leaves them empty while dead reckoning)
    if fix is not None and msg["status"] == GpsdStatus.DGPS:
        if fix.correction_age is not None:
            msg["dgpsAge"] = _r(fix.correction_age, 1)
        if fix.station_id is not None:
            msg["dgpsSta"] = int(fix.station_id)
    return msg


def att(sol: Solution, *, device: str, week: int = 0, leap_seconds: int = LEAP_SECONDS) -> dict:
    """``ATT``: roll, pitch, heading (deg true) of the vehicle body."""
    return {"class": "ATT", "device": device,
            "time": iso_utc(sol.t, week=week, leap_seconds=leap_seconds),
            "heading": _r(math.degrees(sol.heading) % 360.0, 4),
            "pitch": _r(math.degrees(sol.pitch), 4), "roll": _r(math.degrees(sol.roll), 4)}


def sky(fix: GnssFix, *, device: str, week: int = 0, leap_seconds: int = LEAP_SECONDS) -> dict:
    """``SKY`` with the DOPs and satellite count the receiver reported."""
    msg: dict = {"class": "SKY", "device": device,
                 "time": iso_utc(fix.t, week=week, leap_seconds=leap_seconds)}
    for key in ("hdop", "vdop", "pdop"):
        value = getattr(fix, key)
        if value is not None:
            msg[key] = _r(value, 2)
    if fix.num_sats is not None:
        msg["nSat"] = int(fix.num_sats)
        msg["uSat"] = int(fix.num_sats)
    msg["satellites"] = []  # the receiver's per-satellite view is not part of a GnssFix
    return msg


def gst(sol: Solution, *, device: str, week: int = 0, leap_seconds: int = LEAP_SECONDS) -> dict:
    """``GST``: 1-sigma position errors of the fused solution (m): ``lat``/``lon``/``alt`` are the
    north, east and vertical sigmas, ``rms`` their root sum of squares (as our NMEA GST)."""
    sn, se, sd = sol.sigma_pos_ned
    return {"class": "GST", "device": device,
            "time": iso_utc(sol.t, week=week, leap_seconds=leap_seconds),
            "rms": _r(math.sqrt(sn**2 + se**2 + sd**2), 3), "lat": _r(sn, 3),
            "lon": _r(se, 3), "alt": _r(sd, 3)}


def watch(enable: bool, json_: bool, nmea: bool) -> dict:
    """The ``WATCH`` object echoing a client's current watch settings."""
    return {"class": "WATCH", "enable": enable, "json": json_, "nmea": nmea, "raw": 0,
            "scaled": False, "timing": False, "split24": False, "pps": False}


def error(message: str) -> dict:
    """``ERROR`` reply to a request we do not understand."""
    return {"class": "ERROR", "message": message}
