"""IRIG 106 Chapter 10 Time Data Format 1 packets (data type 0x11) -> :class:`Ch10Time`.

Time Data Format 1 packets (data type 0x11) tie the counter to absolute time: the packet header's
RTC is latched at the second the packet carries (the bridge's 1PPS). CSDW: b9 date format (0 day of
year, 1 month/year), b8 leap year, b7-4 time format (0 IRIG-B, 4 UTC from GPS, 5 native GPS
time), b3-0 time source. Body, BCD digits low nibble first in 16-bit words: tens/hundreds of ms,
seconds, tens of seconds | minutes, tens of minutes, hours, tens of hours | day (and, in the
month/year format, month | year). They come out as :class:`Ch10Time` records.

Split from :mod:`.ch10_1553`, whose parser calls :func:`parse_time_body`.
"""

from __future__ import annotations

import datetime as _dt
import struct
from dataclasses import dataclass

DATA_TYPE_TIME_F1 = 0x11
TIME_FORMAT_UTC_FROM_GPS = 4
TIME_FORMAT_GPS = 5
GPS_EPOCH = _dt.datetime(1980, 1, 6)


@dataclass(frozen=True, slots=True)
class Ch10Time:
    """A Chapter 10 time packet: the bridge's counter at a whole second of absolute time."""

    rtc_ns: int  # the packet header's RTC, in ns
    time: _dt.datetime  # naive; UTC or GPS time scale as ``time_format`` says
    time_format: int  # 4 = UTC from GPS, 5 = native GPS time, 0-2 = IRIG-B/A/G
    source: int  # 0 internal, 1 external, 15 none

    def gps_ns(self, leap_seconds: int) -> int:
        """GPS time (ns since 1980-01-06) of the latched second; UTC formats add ``leap_seconds``."""
        delta = self.time - GPS_EPOCH
        ns = (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000
        return ns if self.time_format == TIME_FORMAT_GPS else ns + leap_seconds * 1_000_000_000


def _bcd(word: int, *widths: int) -> list[int]:
    out, shift = [], 0
    for w in widths:
        out.append((word >> shift) & ((1 << w) - 1))
        shift += 4
    if max(out) > 9:
        raise ValueError(f"not a BCD digit in {word:#06x}")
    return out


def parse_time_body(body: bytes, rtc_ns: int, year: int | None = None,
                    near: _dt.date | None = None) -> Ch10Time | None:
    """CSDW + BCD time words -> Ch10Time; ValueError when the digits are not a valid time.

    The day-of-year format does not carry the year: it is taken from ``year``, else from
    ``near`` (a date the packet is known to be close to, e.g. the host's: of the years around
    it, the one that puts the day nearest, so that day 365 read on 1 January is last year's);
    without either the packet cannot be dated (None).
    """
    if len(body) < 10:
        raise ValueError("time packet too short")
    csdw = int.from_bytes(body[:4], "little")
    w = struct.unpack_from("<3H", body, 4)
    tms, hms, sec, tsec = _bcd(w[0], 4, 4, 4, 3)
    mins, tmins, hours, thours = _bcd(w[1], 4, 3, 4, 2)
    if csdw & 0x200:  # month/year format
        if len(body) < 12:
            raise ValueError("time packet too short")
        day, tday, month, tmonth = _bcd(w[2], 4, 2, 4, 1)
        y = _bcd(struct.unpack_from("<H", body, 10)[0], 4, 4, 4, 2)
        date = _dt.date(y[0] + 10 * y[1] + 100 * y[2] + 1000 * y[3], month + 10 * tmonth, day + 10 * tday)
    elif year is None and near is None:
        return None
    else:
        day, tday, hday = _bcd(w[2], 4, 4, 2)
        doy = day + 10 * tday + 100 * hday
        if year is None:
            dates = [d for y in (near.year - 1, near.year, near.year + 1)
                     if (d := _dt.date(y, 1, 1) + _dt.timedelta(days=doy - 1)).year == y]
            if not dates:
                raise ValueError("day of year past the end of the year")
            date = min(dates, key=lambda d: abs((d - near).days))
        else:
            date = _dt.date(year, 1, 1) + _dt.timedelta(days=doy - 1)
            if date.year != year:
                raise ValueError("day of year past the end of the year")
    t = _dt.datetime(date.year, date.month, date.day, hours + 10 * thours, mins + 10 * tmins,
                     sec + 10 * tsec, (tms * 10 + hms * 100) * 1000)
    return Ch10Time(rtc_ns, t, (csdw >> 4) & 0xF, csdw & 0xF)
