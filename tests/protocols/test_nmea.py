"""NMEA parser: epoch assembly, recorded capture, bad input (hypothesis)."""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from surveynav.protocols.nmea import (
    VERTICAL_VEL_SIGMA, NmeaParser, NmeaSentence, decode_json, gps_to_utc, utc_to_gps,
)
from surveynav.protocols.nmea_build import sentence
from surveynav.types import FixQuality, GnssFix
from helpers import read_expected_jsonl

DATA = Path(__file__).parent.parent / "data" / "nmea"


def s(body: str) -> bytes:
    talker_id, _, fields = body.partition(",")
    return sentence(talker_id[:2], talker_id[2:], fields.split(","))


def epoch(hhmmss: str) -> bytes:
    return (
        s(f"GNRMC,{hhmmss},A,3540.0000000,N,13945.0000000,E,1.944,90.0,111226,,,D")
        + s("GNVTG,90.0,T,,M,1.944,N,3.600,K,D")
        + s(f"GNGGA,{hhmmss},3540.0000000,N,13945.0000000,E,2,14,0.8,12.500,M,36.700,M,3.5,0042")
        + s("GPGSA,A,3,01,03,,,,,,,,,,,1.6,0.8,1.4")
        + s("GLGSA,A,3,65,70,,,,,,,,,,,1.6,0.8,1.4")
        + s(f"GNGST,{hhmmss},0.5,0.30,0.20,0.0,0.25,0.20,0.60")
    )


GOOD_EPOCH = epoch("101500.20")


def fixes_of(parser: NmeaParser, data: bytes) -> list[GnssFix]:
    out = [r for _, r in parser.feed(data)] + [r for _, r in parser.flush()]
    return [r for r in out if isinstance(r, GnssFix)]


def test_epoch_of_mixed_talkers_becomes_one_fix() -> None:
    (fix,) = fixes_of(NmeaParser(), GOOD_EPOCH)
    assert math.degrees(fix.lat) == pytest.approx(35 + 40 / 60, abs=1e-12)
    assert math.degrees(fix.lon) == pytest.approx(139.75, abs=1e-12)
    assert fix.h == pytest.approx(12.5 + 36.7) and fix.alt_msl == 12.5
    assert fix.quality is FixQuality.DGPS and fix.num_sats == 14
    assert (fix.pdop, fix.hdop, fix.vdop) == (1.6, 0.8, 1.4)
    assert fix.correction_age == 3.5 and fix.station_id == 42
    assert fix.sigma_ned == (0.25, 0.20, 0.60)
    assert fix.vel_ned == pytest.approx((0.0, 1.0, 0.0), abs=1e-9)  # 3.6 km/h due east
    assert fix.sigma_vel_ned[2] == VERTICAL_VEL_SIGMA
    assert fix.utc == dt.datetime(2026, 12, 11, 10, 15, 0, 200000, tzinfo=dt.timezone.utc)
    assert fix.t == pytest.approx(utc_to_gps(fix.utc, 18), abs=1e-9)


def test_feed_yields_sentences_then_the_fix_when_the_next_time_arrives() -> None:
    parser = NmeaParser()
    first = list(parser.feed(GOOD_EPOCH))
    assert [type(r) for _, r in first] == [NmeaSentence] * 6  # epoch still open
    assert first[2][0].startswith(b"$GNGGA") and first[2][0].endswith(b"\r\n")
    nxt = list(parser.feed(s("GNRMC,101500.40,A,3540.0,N,13945.0,E,0.0,,111226,,,D")))
    assert isinstance(nxt[0][1], GnssFix) and nxt[0][0] == b""
    assert isinstance(nxt[1][1], NmeaSentence) and nxt[1][1].msg_id == "RMC"


def test_end_sentence_closes_the_epoch_at_once_and_late_sentences_are_counted() -> None:
    parser = NmeaParser(end_sentence="GST")
    out = list(parser.feed(GOOD_EPOCH))
    assert isinstance(out[-1][1], GnssFix)
    list(parser.feed(s("GNZDA,101500.20,11,12,2026,00,00")))
    assert parser.late_sentences == 1 and parser.epochs == 1


def test_a_repeated_sentence_is_decoded_once_and_counted_each_time() -> None:
    """The GSA and VTG of these epochs repeat: their decoding is reused, with the same fixes."""
    data = epoch("101500.20") + epoch("101500.40") + epoch("101500.60")
    cached = NmeaParser()
    sentences = [r for _, r in cached.feed(data) if isinstance(r, NmeaSentence)]
    gsa = [r.message for r in sentences if r.msg_id == "GSA" and r.talker == "GP"]
    assert len(gsa) == 3 and gsa[0] is gsa[1] is gsa[2]
    assert cached.stats.frames == 18
    fresh = [fixes_of(NmeaParser(), epoch(t))[0] for t in ("101500.20", "101500.40", "101500.60")]
    assert fixes_of(cached, b"") == fresh[2:] and fixes_of(NmeaParser(), data) == fresh


def test_gga_without_a_known_date_is_dropped_until_rmc_or_zda_gives_one() -> None:
    gga = s("GPGGA,101500.00,3540.0,N,13945.0,E,1,08,1.0,10.0,M,30.0,M,,")
    parser = NmeaParser()
    assert fixes_of(parser, gga) == [] and parser.epochs_dropped == 1
    parser = NmeaParser(default_date=dt.date(2026, 12, 11))
    assert len(fixes_of(parser, gga)) == 1


def test_gga_without_position_gives_no_fix_and_rmc_only_gives_none() -> None:
    parser = NmeaParser()
    data = s("BDGGA,101500.00,,,,,0,00,99.9,,M,,M,,") + s(
        "GARMC,101501.00,A,3540.0,N,13945.0,E,0.0,,111226,,,A")
    assert fixes_of(parser, data) == [] and parser.epochs_dropped == 2


def test_gps_time_round_trip_and_known_value() -> None:
    # 2017-01-01T00:00:00 UTC, just after the 18th leap second, is GPS 1167264018 s
    utc = dt.datetime(2017, 1, 1, tzinfo=dt.timezone.utc)
    assert utc_to_gps(utc, 18) == 1167264018.0
    assert gps_to_utc(1167264018.25, 18) == utc + dt.timedelta(microseconds=250000)


def test_recorded_capture_gives_the_expected_fixes() -> None:
    capture = (DATA / "mixed_talkers.nmea").read_bytes().splitlines(True)
    assert capture[0].startswith(b"# Source:")
    data = b"".join(line for line in capture if not line.startswith(b"#"))
    expected = read_expected_jsonl(DATA / "mixed_talkers.expected.jsonl")
    parser = NmeaParser()
    got = [json.loads(json.dumps(decode_json(f), sort_keys=True)) for f in fixes_of(parser, data)]
    assert got == expected[:-1]
    stats = {"type": "stats", **parser.stats.as_dict(), "epochs": parser.epochs}
    assert stats == expected[-1]


def test_decode_json_has_the_keys_decode_prints() -> None:
    (fix,) = fixes_of(NmeaParser(), GOOD_EPOCH)
    out = decode_json(fix)
    for key in ("type", "utc", "t_gps", "lat", "lon", "alt_msl", "fix_quality", "num_sats",
                "pdop", "hdop"):
        assert key in out
    assert out["utc"] == "2026-12-11T10:15:00.200000Z" and out["type"] == "gnss_fix"


# -- bad input ------------------------------------------------------------------------------
GOOD_COUNT = 6  # sentences in GOOD_EPOCH


def _corrupt(data: bytes, index: int, flip: int) -> bytes:
    index %= len(data)
    return data[:index] + bytes([data[index] ^ (flip or 1)]) + data[index + 1 :]


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=600), st.integers(1, 400))
def test_random_bytes_never_raise_and_the_next_good_epoch_is_found(junk: bytes, cut: int) -> None:
    parser = NmeaParser()
    out = list(parser.feed(junk))
    out += list(parser.feed(b"\r\n" + GOOD_EPOCH[:cut]))  # a truncated epoch
    out += list(parser.feed(GOOD_EPOCH))
    out += list(parser.flush())
    sentences = [r for _, r in out if isinstance(r, NmeaSentence)]
    assert len(sentences) >= GOOD_COUNT
    assert any(isinstance(r, GnssFix) for _, r in out)
    assert parser.stats.bytes == len(junk) + 2 + min(cut, len(GOOD_EPOCH)) + len(GOOD_EPOCH)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 255), st.sampled_from([1, 3, 17]))
def test_a_corrupted_byte_costs_at_most_two_sentences(index: int, flip: int, chunk: int) -> None:
    data = _corrupt(GOOD_EPOCH, index, flip) + GOOD_EPOCH
    parser = NmeaParser()
    good = 0
    for i in range(0, len(data), chunk):  # fed in pieces, as a serial port delivers
        good += sum(isinstance(r, NmeaSentence) for _, r in parser.feed(data[i : i + chunk]))
    assert good >= 2 * GOOD_COUNT - 2
    assert good == 2 * GOOD_COUNT or parser.stats.bad_frames >= 1


def test_bad_checksum_and_missing_checksum_are_counted() -> None:
    bad = GOOD_EPOCH.replace(b"*", b"*F", 1)[: GOOD_EPOCH.index(b"\n") + 2]
    parser = NmeaParser()
    list(parser.feed(b"$GPGGA,1,2,3\r\n" + s("GPZDA,1,2")[:-4] + b"00\r\n" + bad))
    assert parser.stats.frames == 0 and parser.stats.bad_frames == 3


@settings(max_examples=150, deadline=None)
@given(st.lists(st.binary(max_size=40), min_size=7, max_size=7))
def test_garbage_between_sentences_loses_none_of_them(gaps: list[bytes]) -> None:
    lines = GOOD_EPOCH.splitlines(True)
    data = b"".join(gap + line for gap, line in zip(gaps, lines)) + gaps[-1]
    parser = NmeaParser()
    out = list(parser.feed(data)) + list(parser.flush())
    assert [raw for raw, r in out if isinstance(r, NmeaSentence)] == lines
    assert sum(isinstance(r, GnssFix) for _, r in out) == 1


FIELD_TEXT = st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126,
                                             blacklist_characters="$*,\r\n"), max_size=12)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 5), st.integers(1, 20), FIELD_TEXT)
def test_nonsense_fields_with_good_checksums_never_raise(line_no: int, field_no: int, text: str):
    lines = GOOD_EPOCH.splitlines(True)
    body = lines[line_no][1:].split(b"*")[0].split(b",")
    body[field_no % len(body) or 1] = text.encode()
    talker_id, *fields = body
    lines[line_no] = sentence(talker_id[:2].decode(), talker_id[2:].decode(),
                              [f.decode() for f in fields])
    parser = NmeaParser()
    out = list(parser.feed(b"".join(lines) + epoch("101500.40")))
    out += list(parser.flush())
    fixes = [r for _, r in out if isinstance(r, GnssFix)]
    assert fixes and fixes[-1].utc.microsecond == 400000  # the clean epoch after it is intact
    assert parser.stats.frames + parser.stats.bad_frames >= 12


def test_long_runs_of_dollars_and_unterminated_lines_are_bounded() -> None:
    parser = NmeaParser()
    out = list(parser.feed(b"$" * 20_000 + b"$GPGGA," + b"9" * 5000 + GOOD_EPOCH))
    assert sum(isinstance(r, NmeaSentence) for _, r in out) == GOOD_COUNT
    assert len(parser._buf) < 200 and parser.stats.bad_frames >= 20_000


@pytest.mark.parametrize("field, value", [
    (4, "99900.0000000"),  # longitude 999 deg
    (9, "1e300"),  # altitude
    (9, "nan"),
    (9, "-9e99"),
])
def test_an_impossible_position_is_a_bad_frame_not_a_fix(field, value) -> None:
    """Checksummed, well-formed and impossible (a broken receiver): no fix comes of the epoch
    (a longitude past 180 deg, a height of 1e300 m or NaN), and it is counted."""
    def gga(hhmmss: str, **change) -> bytes:
        fields = (f"GNGGA,{hhmmss},3540.0000000,N,13945.0000000,E,2,14,0.8,12.500,M,36.700,M,"
                  "3.5,0042").split(",")
        for k, v in change.items():
            fields[int(k[1:])] = v
        return s(",".join(fields))

    bad = s("GNRMC,101500.20,A,3540.0000000,N,13945.0000000,E,1.944,90.0,111226,,,D") + gga(
        "101500.20", **{f"f{field}": value})
    parser = NmeaParser()
    fixes = fixes_of(parser, epoch("101459.20") + bad + epoch("101501.20"))
    assert len(fixes) == 2 and all(abs(f.h - 49.2) < 1e-6 for f in fixes)
    if value in ("1e300", "-9e99"):  # (pynmeagps already drops a "nan" altitude field)
        assert parser.stats.bad_frames == 1
