"""GPS time (the one time base, see :mod:`surveynav.conventions`) -> the UTC that outputs print.

Live solutions carry seconds since the GPS epoch; recorded data sets may carry seconds of the GPS
week. Outputs that need a calendar date (gpsd ``time``, NMEA RMC/ZDA) call :func:`gps_to_utc`,
which takes the GPS week from the caller when the time stamp is only seconds of the week.
"""

from __future__ import annotations

import bisect
import datetime as _dt

from ..types import SECONDS_PER_WEEK

GPS_EPOCH = _dt.datetime(1980, 1, 6, tzinfo=_dt.timezone.utc)
# GPS - UTC since 2017-01-01; no leap second has been announced since (IERS Bulletin C). The
# daemon takes it from [gnss] leap_seconds (what its receiver's NMEA is read with); offline
# outputs of older data take it from the table below by date.
LEAP_SECONDS = 18

# (UTC date from which GPS - UTC is n s): the leap seconds since the GPS epoch (IERS).
_LEAP_STEPS = ((1981, 7, 1), (1982, 7, 1), (1983, 7, 1), (1985, 7, 1), (1988, 1, 1), (1990, 1, 1),
               (1991, 1, 1), (1992, 7, 1), (1993, 7, 1), (1994, 7, 1), (1996, 1, 1), (1997, 7, 1),
               (1999, 1, 1), (2006, 1, 1), (2009, 1, 1), (2012, 7, 1), (2015, 7, 1), (2017, 1, 1))
# the GPS time (s since the epoch) at which each step took effect: that UTC midnight plus n
_LEAP_GPS_S = [(_dt.datetime(*d, tzinfo=_dt.timezone.utc) - GPS_EPOCH).total_seconds() + n
               for n, d in enumerate(_LEAP_STEPS, start=1)]
assert len(_LEAP_GPS_S) == LEAP_SECONDS


def leap_seconds_at(t_gps_s: float) -> int:
    """GPS - UTC (s) at a GPS time (s since the GPS epoch): 0 in 1980, 13 in 1999-2005, 18 since
    2017."""
    return bisect.bisect_right(_LEAP_GPS_S, t_gps_s)


# Time stamps below this are seconds from the start of a GPS week (a data set's seconds of the
# week, past 604800 where the set runs over the end of its week: surveynav.dataset unwraps
# them), not seconds since 1980 (which are over 1.4e9 for any data of this century).
RELATIVE_MAX_S = 52 * SECONDS_PER_WEEK


def is_seconds_of_week(t: float) -> bool:
    """True if ``t`` (s) is seconds from the start of a GPS week (of a data set; may run past
    the week's end) rather than seconds since 1980."""
    return 0.0 <= t < RELATIVE_MAX_S


def gps_to_utc(t: float, *, week: int = 0, leap_seconds: int | None = None) -> _dt.datetime:
    """UTC date-time of a GPS time stamp.

    Parameters
    ----------
    t : float
        GPS time, s: since the GPS epoch, or seconds of the week when below one week.
    week : int
        GPS week added when ``t`` is seconds of the week (0 keeps 1980 dates for old data sets).
    leap_seconds : int or None
        GPS - UTC, s; None: the value in force at ``t`` (:func:`leap_seconds_at`).
    """
    if is_seconds_of_week(t):
        t = t + week * SECONDS_PER_WEEK
    if leap_seconds is None:
        leap_seconds = leap_seconds_at(t)
    # Whole seconds and microseconds apart: timedelta(seconds=<1.4e9 float>) would round them.
    whole = int(t // 1)
    micros = round((t - whole) * 1e6)
    return GPS_EPOCH + _dt.timedelta(seconds=whole - leap_seconds, microseconds=micros)


def seconds_of_week(t: float) -> float:
    """Seconds of the GPS week (s) of a GPS time stamp of either kind."""
    return t % SECONDS_PER_WEEK


def iso_utc(t: float, *, week: int = 0, leap_seconds: int | None = None) -> str:
    """ISO 8601 UTC with milliseconds and a ``Z``, as gpsd writes ``time`` (e.g. 2026-01-02T03:04:05.678Z)."""
    utc = gps_to_utc(t, week=week, leap_seconds=leap_seconds)
    return utc.strftime("%Y-%m-%dT%H:%M:%S.") + f"{utc.microsecond // 1000:03d}Z"
