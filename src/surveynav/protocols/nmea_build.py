"""NMEA 0183 sentence builders: numbers in, checksummed sentences (bytes, CR LF ended) out.

Used by the receiver stand-in (simulated GNSS on a pty) and by the fused-solution NMEA output.
We format the fields ourselves rather than through pynmeagps' NMEAMessage because survey output
needs a chosen number of decimals of a minute (pynmeagps offers 5 or, in its high-precision mode,
7, and rounds through floats); the tests parse every built sentence back with pynmeagps.

Angles at this boundary are degrees (named ``_deg``), speeds m/s, heights m, times UTC datetimes.
"""

from __future__ import annotations

import datetime as _dt
import math
from typing import Sequence

from ..types import FixQuality, GnssFix
from .nmea import DEFAULT_LEAP_SECONDS, KNOT, gps_to_utc, nmea_checksum

SURVEY_MINUTE_DECIMALS = 7  # 1e-7 arc minute is 0.2 mm of latitude: below any survey error budget
TIME_DECIMALS = 2  # receivers send hhmmss.ss; 10 ms resolves epochs up to 50 Hz


def sentence(talker: str, msg_id: str, fields: Sequence[object]) -> bytes:
    """``$<talker><msg_id>,<fields...>*<checksum>\\r\\n``; None fields are left empty."""
    body = ",".join([talker + msg_id, *("" if f is None else str(f) for f in fields)]).encode()
    return b"$" + body + b"*" + nmea_checksum(body) + b"\r\n"


def _round_time(utc: _dt.datetime, decimals: int) -> _dt.datetime:
    """Round to the sentence's time resolution first, so 23:59:59.999 becomes the next day."""
    step = 10 ** (6 - decimals)
    micros = round(utc.microsecond / step) * step
    return utc.replace(microsecond=0) + _dt.timedelta(microseconds=micros)


def fmt_time(utc: _dt.datetime, decimals: int = TIME_DECIMALS) -> str:
    """hhmmss.ss of a UTC datetime."""
    utc = _round_time(utc, decimals)
    text = utc.strftime("%H%M%S")
    if decimals > 0:
        text += "." + f"{utc.microsecond:06d}"[:decimals]
    return text


def fmt_angle(deg: float, width: int, hemis: str, decimals: int) -> tuple[str, str]:
    """(dddmm.mmmmmmm, hemisphere); integer arithmetic so 59.99999999' never prints as 60'."""
    scale = 10**decimals
    units = round(abs(deg) * 60.0 * scale)
    whole, minutes = divmod(units, 60 * scale)
    mins_int, mins_frac = divmod(minutes, scale)
    text = f"{whole:0{width}d}{mins_int:02d}"
    if decimals > 0:
        text += f".{mins_frac:0{decimals}d}"
    return text, hemis[0] if deg >= 0.0 else hemis[1]


def _f(value: float | None, decimals: int) -> str | None:
    return None if value is None else f"{value:.{decimals}f}"


def build_gga(
    utc: _dt.datetime, lat_deg: float, lon_deg: float, alt_msl: float, *,
    geoid_sep: float = 0.0, quality: FixQuality = FixQuality.GPS, num_sats: int = 0,
    hdop: float | None = None, age: float | None = None, station: int | None = None,
    talker: str = "GP", minute_decimals: int = SURVEY_MINUTE_DECIMALS,
    time_decimals: int = TIME_DECIMALS,
) -> bytes:
    lat, ns = fmt_angle(lat_deg, 2, "NS", minute_decimals)
    lon, ew = fmt_angle(lon_deg, 3, "EW", minute_decimals)
    fields = [fmt_time(utc, time_decimals), lat, ns, lon, ew, int(quality), f"{num_sats:02d}",
              _f(hdop, 1), f"{alt_msl:.3f}", "M", f"{geoid_sep:.3f}", "M", _f(age, 1),
              None if station is None else f"{station:04d}"]
    return sentence(talker, "GGA", fields)


def build_rmc(
    utc: _dt.datetime, lat_deg: float, lon_deg: float, *, speed: float = 0.0,
    course_deg: float | None = None, valid: bool = True, mode: str = "D",
    talker: str = "GP", minute_decimals: int = SURVEY_MINUTE_DECIMALS,
    time_decimals: int = TIME_DECIMALS,
) -> bytes:
    """RMC (NMEA 2.3 with mode); ``speed`` in m/s, sent in knots."""
    lat, ns = fmt_angle(lat_deg, 2, "NS", minute_decimals)
    lon, ew = fmt_angle(lon_deg, 3, "EW", minute_decimals)
    date = _round_time(utc, time_decimals).strftime("%d%m%y")
    fields = [fmt_time(utc, time_decimals), "A" if valid else "V", lat, ns, lon, ew,
              f"{speed / KNOT:.3f}", _f(course_deg, 3), date, None, None, mode if valid else "N"]
    return sentence(talker, "RMC", fields)


def build_no_fix(utc: _dt.datetime | None, *, talker: str = "GP",
                 time_decimals: int = TIME_DECIMALS) -> list[bytes]:
    """GGA with quality 0 and RMC with status V, no position, as a receiver sends them before
    its first fix; the time fields empty while UTC is unknown (``utc`` None)."""
    time_ = None if utc is None else fmt_time(utc, time_decimals)
    date = None if utc is None else _round_time(utc, time_decimals).strftime("%d%m%y")
    gga = sentence(talker, "GGA", [time_, None, None, None, None, 0, "00", None, None, None,
                                   None, None, None, None])
    rmc = sentence(talker, "RMC", [time_, "V", None, None, None, None, None, None, date, None,
                                   None, "N"])
    return [gga, rmc]


def build_vtg(speed: float, course_deg: float | None, *, mode: str = "D", talker: str = "GP") -> bytes:
    """VTG; ``speed`` in m/s. Magnetic course left empty (we have no declination model)."""
    fields = [_f(course_deg, 3), "T", None, "M", f"{speed / KNOT:.3f}", "N",
              f"{speed * 3.6:.3f}", "K", mode]
    return sentence(talker, "VTG", fields)


def build_gst(
    utc: _dt.datetime, sigma_lat: float, sigma_lon: float, sigma_alt: float, *,
    rms: float | None = None, sigma_major: float | None = None,
    sigma_minor: float | None = None, orient_deg: float | None = None,
    talker: str = "GP", time_decimals: int = TIME_DECIMALS,
) -> bytes:
    """GST; sigmas in m. The error ellipse defaults to the larger/smaller of lat/lon sigma."""
    major = max(sigma_lat, sigma_lon) if sigma_major is None else sigma_major
    minor = min(sigma_lat, sigma_lon) if sigma_minor is None else sigma_minor
    orient = (0.0 if sigma_lat >= sigma_lon else 90.0) if orient_deg is None else orient_deg
    fields = [fmt_time(utc, time_decimals), _f(rms, 3), f"{major:.3f}", f"{minor:.3f}",
              f"{orient:.1f}", f"{sigma_lat:.3f}", f"{sigma_lon:.3f}", f"{sigma_alt:.3f}"]
    return sentence(talker, "GST", fields)


def build_gsa(
    prns: Sequence[int], pdop: float | None, hdop: float | None, vdop: float | None, *,
    fix_type: int = 3, auto: bool = True, system_id: int | None = None, talker: str = "GP",
) -> bytes:
    """GSA; at most 12 PRNs (the field count is fixed); ``system_id`` is the NMEA 4.10 field."""
    sats = [f"{p:02d}" for p in list(prns)[:12]]
    sats += [None] * (12 - len(sats))
    fields = ["A" if auto else "M", fix_type, *sats, _f(pdop, 2), _f(hdop, 2), _f(vdop, 2)]
    if system_id is not None:
        fields.append(f"{system_id:X}")
    return sentence(talker, "GSA", fields)


def build_zda(utc: _dt.datetime, *, talker: str = "GP", time_decimals: int = TIME_DECIMALS) -> bytes:
    rounded = _round_time(utc, time_decimals)
    fields = [fmt_time(utc, time_decimals), f"{rounded.day:02d}", f"{rounded.month:02d}",
              f"{rounded.year:04d}", "00", "00"]
    return sentence(talker, "ZDA", fields)


def build_hdt(heading_deg: float, *, talker: str = "GP", decimals: int = 3) -> bytes:
    """HDT, true heading in [0, 360)."""
    heading = round(heading_deg % 360.0, decimals) % 360.0  # 359.9996 must print as 0.000
    return sentence(talker, "HDT", [f"{heading:.{decimals}f}", "T"])


def fix_to_nmea(
    fix: GnssFix, *, talker: str = "GP", leap_seconds: int = DEFAULT_LEAP_SECONDS,
    minute_decimals: int = SURVEY_MINUTE_DECIMALS, prns: Sequence[int] = (),
) -> bytes:
    """One epoch as a receiver would send it: RMC, VTG (with velocity), GGA, GSA (with DOPs),
    GST (with sigmas), ZDA. The geoid separation is ``h - alt_msl`` (0 when alt_msl is None)."""
    utc = fix.utc or gps_to_utc(fix.t, leap_seconds)
    lat, lon = math.degrees(fix.lat), math.degrees(fix.lon)
    alt = fix.h if fix.alt_msl is None else fix.alt_msl
    valid = fix.quality != FixQuality.INVALID
    out = []
    speed = course = None
    if fix.vel_ned is not None:
        speed = math.hypot(fix.vel_ned[0], fix.vel_ned[1])
        course = math.degrees(math.atan2(fix.vel_ned[1], fix.vel_ned[0])) % 360.0
    out.append(build_rmc(utc, lat, lon, speed=speed or 0.0, course_deg=course, valid=valid,
                         mode=_rmc_mode(fix.quality), talker=talker,
                         minute_decimals=minute_decimals))
    if speed is not None:
        out.append(build_vtg(speed, course, mode=_rmc_mode(fix.quality), talker=talker))
    out.append(build_gga(utc, lat, lon, alt, geoid_sep=fix.h - alt, quality=fix.quality,
                         num_sats=fix.num_sats or 0, hdop=fix.hdop, age=fix.correction_age,
                         station=fix.station_id, talker=talker, minute_decimals=minute_decimals))
    if fix.pdop is not None or fix.hdop is not None:
        out.append(build_gsa(prns, fix.pdop, fix.hdop, fix.vdop, fix_type=3 if valid else 1,
                             talker=talker))
    if fix.sigma_ned is not None:
        out.append(build_gst(utc, *fix.sigma_ned, talker=talker))
    out.append(build_zda(utc, talker=talker))
    return b"".join(out)


def _rmc_mode(quality: FixQuality) -> str:
    """NMEA 2.3 mode indicator for a GGA quality."""
    return {
        FixQuality.INVALID: "N", FixQuality.GPS: "A", FixQuality.DGPS: "D",
        FixQuality.PPS: "D", FixQuality.RTK_FIXED: "R", FixQuality.RTK_FLOAT: "F",
        FixQuality.DEAD_RECKONING: "E", FixQuality.MANUAL: "M", FixQuality.SIMULATION: "S",
    }[quality]
