"""GPS time (the one time base, see :mod:`surveynav.conventions`) -> the UTC that outputs print.

Live solutions carry seconds since the GPS epoch; recorded data sets may carry seconds of the GPS
week. Outputs that need a calendar date (gpsd ``time``, NMEA RMC/ZDA) call :func:`gps_to_utc`,
which takes the GPS week from the caller when the time stamp is only seconds of the week.
"""

from __future__ import annotations

import datetime as _dt

from ..types import SECONDS_PER_WEEK

GPS_EPOCH = _dt.datetime(1980, 1, 6, tzinfo=_dt.timezone.utc)
# GPS - UTC since 2017-01-01; no leap second has been announced since (IERS Bulletin C).
LEAP_SECONDS = 18


# Time stamps below this are seconds from the start of a GPS week (a data set's seconds of the
# week, past 604800 where the set runs over the end of its week: surveynav.dataset unwraps
# them), not seconds since 1980 (which are over 1.4e9 for any data of this century).
RELATIVE_MAX_S = 52 * SECONDS_PER_WEEK


def is_seconds_of_week(t: float) -> bool:
    """True if ``t`` (s) is seconds from the start of a GPS week (of a data set; may run past
    the week's end) rather than seconds since 1980."""
    return 0.0 <= t < RELATIVE_MAX_S


def gps_to_utc(t: float, *, week: int = 0, leap_seconds: int = LEAP_SECONDS) -> _dt.datetime:
    """UTC date-time of a GPS time stamp.

    Parameters
    ----------
    t : float
        GPS time, s: since the GPS epoch, or seconds of the week when below one week.
    week : int
        GPS week added when ``t`` is seconds of the week (0 keeps 1980 dates for old data sets).
    leap_seconds : int
        GPS - UTC, s.
    """
    if is_seconds_of_week(t):
        t = t + week * SECONDS_PER_WEEK
    # Whole seconds and microseconds apart: timedelta(seconds=<1.4e9 float>) would round them.
    whole = int(t // 1)
    micros = round((t - whole) * 1e6)
    return GPS_EPOCH + _dt.timedelta(seconds=whole - leap_seconds, microseconds=micros)


def seconds_of_week(t: float) -> float:
    """Seconds of the GPS week (s) of a GPS time stamp of either kind."""
    return t % SECONDS_PER_WEEK


def iso_utc(t: float, *, week: int = 0, leap_seconds: int = LEAP_SECONDS) -> str:
    """ISO 8601 UTC with milliseconds and a ``Z``, as gpsd writes ``time`` (e.g. 2026-01-02T03:04:05.678Z)."""
    utc = gps_to_utc(t, week=week, leap_seconds=leap_seconds)
    return utc.strftime("%Y-%m-%dT%H:%M:%S.") + f"{utc.microsecond // 1000:03d}Z"
