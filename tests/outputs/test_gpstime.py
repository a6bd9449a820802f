"""GPS time -> UTC: the leap seconds in force at the date, the week of seconds-of-week stamps."""

from __future__ import annotations

import datetime as dt

import pytest

from surveynav.outputs.gpstime import GPS_EPOCH, LEAP_SECONDS, gps_to_utc, iso_utc, leap_seconds_at

UTC = dt.timezone.utc


def _gps_s(utc: dt.datetime, leap: int) -> float:
    return (utc - GPS_EPOCH).total_seconds() + leap


@pytest.mark.parametrize("utc, leap", [
    (dt.datetime(1980, 1, 6, tzinfo=UTC), 0),
    (dt.datetime(1981, 6, 30, 23, 59, 59, tzinfo=UTC), 0),
    (dt.datetime(1981, 7, 1, tzinfo=UTC), 1),
    (dt.datetime(2002, 6, 13, tzinfo=UTC), 13),  # the paper's drive (week 1170)
    (dt.datetime(2008, 12, 31, 23, 59, 59, tzinfo=UTC), 14),
    (dt.datetime(2009, 1, 1, tzinfo=UTC), 15),
    (dt.datetime(2016, 12, 31, 23, 59, 59, tzinfo=UTC), 17),
    (dt.datetime(2017, 1, 1, tzinfo=UTC), 18),
    (dt.datetime(2026, 12, 12, tzinfo=UTC), 18),
])
def test_leap_seconds_in_force_at_the_date(utc, leap):
    t = _gps_s(utc, leap)
    assert leap_seconds_at(t) == leap
    assert gps_to_utc(t) == utc


def test_week_and_explicit_leap_seconds():
    # week 1170 day 4 begins 2002-06-13 00:00:00 GPS, 13 s before midnight UTC ends
    assert iso_utc(345648.02, week=1170) == "2002-06-13T00:00:35.020Z"
    # a receiver's own value (the daemon's [gnss] leap_seconds) is used as given
    assert iso_utc(345648.02, week=1170, leap_seconds=LEAP_SECONDS) == "2002-06-13T00:00:30.020Z"
