"""IRIG 106 Chapter 10 1553 F1 parser and the INS map: layout, map validation, capture, bad input."""

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from surveynav.errors import ConfigError
from surveynav.protocols import ch10_1553 as c10
from surveynav.sim import imu_encode
from surveynav.types import ImuSample
from helpers import feed_in_chunks, imu_capture_output, read_expected_jsonl

ROOT = Path(__file__).parents[2]
DATA = ROOT / "tests" / "data" / "ch10"
MAP = c10.load_ins_map(str(ROOT / "drivers" / "ins-1553.toml"))
SAMPLES = [ImuSample(0.01 * i, (1e-3 * i, -2e-3, 3e-4), (0.01, 0.02 * i, -0.098), i) for i in range(30)]


def packet(i, s=None, **kw):
    msgs = imu_encode.ch10_messages(s or SAMPLES[i], i, MAP, 1000 * i, spacing_ticks=1)
    return imu_encode.encode_packet(msgs, channel_id=kw.get("channel", 3), sequence=i, rtc=1000 * i)


PACKETS = [packet(i) for i in range(len(SAMPLES))]


def test_header_layout_and_checksum():
    raw = PACKETS[2]
    assert raw[:2] == b"\x25\xeb" and raw[15] == 0x19 and len(raw) % 4 == 0
    h = c10.parse_header(raw)
    assert (h.channel_id, h.packet_length, h.sequence, h.rtc) == (3, len(raw), 2, 2000)
    assert sum(int.from_bytes(raw[i:i + 2], "little") for i in range(0, 22, 2)) & 0xFFFF == \
        int.from_bytes(raw[22:24], "little")
    assert c10.parse_header(raw[:22] + b"\0\0") is None


def test_command_word_and_data_words():
    m = c10.parse_1553_body(PACKETS[0][24:])[1]
    assert m.key() == (6, 1, True) and len(m.data_words()) == 12


def test_decodes_increments_with_scaling_and_ipts_time():
    p = c10.Ch10Parser(MAP)
    (raw, rec), = feed_in_chunks(p, PACKETS[4])
    assert raw == PACKETS[4] and rec.counter == 4
    assert rec.time_ns == 4000 * 100  # the increments message's time stamp, 100 ns ticks
    lsb_angle, lsb_vel = 2.0 ** -33, 2.0 ** -24
    for got, want in zip(rec.dtheta, SAMPLES[4].dtheta):
        assert abs(got - want) <= lsb_angle
    for got, want in zip(rec.dvel, SAMPLES[4].dvel):
        assert abs(got - want) <= lsb_vel


def test_negative_values_and_word_order():
    f = c10.FieldMap(c10.Quantity.DVEL_X, 0, 2, True, 0.5, msw_first=False)
    words = f.encode(-3.0)
    assert words == [0xFFFA, 0xFFFF] and f.decode(tuple(words)) == -3.0


def test_udp_datagrams_and_loss():
    p = c10.Ch10UdpParser(MAP)
    got = []
    for seq in (0, 1, 3):
        got += list(p.feed(imu_encode.encode_udp(PACKETS[seq], seq)))
    assert [r.counter for _, r in got] == [0, 1, 3] and p.datagrams_lost == 1
    assert got[-1][1].missed == 1 and p.packets.packets_lost == 1
    list(p.feed(b"\x02\x00\x00\x00" + PACKETS[4]))  # wrong transfer header version
    assert p.stats.bad_frames == 1


def test_a_datagram_never_leaves_half_a_packet_for_the_next():
    """Full-packet datagrams: a header claiming more bytes than the datagram holds (here 512
    KiB, checksum right, no body; also a packet cut short) is one bad frame, and the very next
    datagram decodes, instead of being swallowed into the claimed packet."""
    import struct

    p = c10.Ch10UdpParser(MAP)
    header = bytearray(PACKETS[0][:24])
    struct.pack_into("<I", header, 4, 524288)  # packet length
    header[22:24] = struct.pack("<H", sum(struct.unpack("<11H", header[:22])) & 0xFFFF)
    assert list(p.feed(imu_encode.encode_udp(bytes(header), 0))) == []
    assert list(p.feed(imu_encode.encode_udp(PACKETS[1][:40], 1))) == []  # cut short
    got = list(p.feed(imu_encode.encode_udp(PACKETS[2], 2)))
    assert [r.counter for _, r in got] == [2] and p.stats.bad_frames == 2


def test_other_channels_and_bus_errors_are_counted():
    p = c10.Ch10Parser(MAP)
    msgs = imu_encode.ch10_messages(SAMPLES[1], 1, MAP, 10, spacing_ticks=1)
    msgs[1] = c10.BusMessage(msgs[1].ipts, 1 << 9, 0, msgs[1].words)  # response timeout
    data = packet(0, channel=9) + imu_encode.encode_packet(msgs, channel_id=3, sequence=1, rtc=10)
    assert feed_in_chunks(p, data) == []
    assert (p.other_packets, p.bus_errors, p.stats.bad_frames) == (1, 1, 0)


def test_map_errors_name_file_key_and_value(tmp_path):
    text = (ROOT / "drivers" / "ins-1553.toml").read_text()
    bad = tmp_path / "ins.toml"
    bad.write_text(text.replace("rt_address = 6", "rt_adress = 6", 1))
    with pytest.raises(ConfigError) as err:
        c10.load_ins_map(str(bad))
    assert "ins.toml" in str(err.value) and "message[0]" in str(err.value)
    bad.write_text(text.replace('quantity = "dvel_z"', 'quantity = "dvel_q"'))
    with pytest.raises(ConfigError, match="dvel_q"):
        c10.load_ins_map(str(bad))
    bad.write_text(text.replace("word = 10", "word = 11"))
    with pytest.raises(ConfigError, match="word_count"):
        c10.load_ins_map(str(bad))


def test_generated_capture_matches_expected_output():
    got = imu_capture_output(c10.Ch10Parser(MAP), (DATA / "capture.ch10").read_bytes(), chunk=13)
    assert got == read_expected_jsonl(DATA / "capture.expected.jsonl")


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=800), st.integers(1, 64))
def test_random_bytes_never_raise(data, chunk):
    p = c10.Ch10Parser(MAP)
    feed_in_chunks(p, data, chunk)
    assert p.stats.bytes == len(data)
    u = c10.Ch10UdpParser(MAP)
    list(u.feed(data))


@settings(max_examples=100, deadline=None)
@given(garbage=st.binary(max_size=300), cut=st.integers(1, len(PACKETS[0]) - 1),
       flip=st.integers(0, len(PACKETS[0]) - 1), chunk=st.integers(1, 100))
def test_resynchronizes_after_garbage_truncation_and_corruption(garbage, cut, flip, chunk):
    bad = bytearray(PACKETS[1])
    bad[flip] ^= 0x5A
    stream = garbage + PACKETS[0][:cut] + bytes(bad) + b"".join(PACKETS[2:])
    p = c10.Ch10Parser(MAP)
    got = {raw for raw, _ in feed_in_chunks(p, stream, chunk)}
    # A corrupted data word still frames (Chapter 10 has no data checksum here) and decodes to
    # other numbers; everything else is caught. A false header claiming a long packet can swallow
    # the packets it spans (its 16-bit checksum passes by chance 1 in 65536), then all decode.
    assert PACKETS[-1] in got
    if 2 <= flip < c10.HEADER_LEN:
        assert bytes(bad) not in got and p.stats.bad_frames + p.stats.skipped_bytes >= 1
    if c10.SYNC not in garbage and b"\xeb" not in garbage[-1:]:
        assert set(PACKETS[2:]) <= got


def test_mounting_matrix_and_its_checks():
    from surveynav.config import TomlSection
    from surveynav.protocols.imu_frames import Mounting, mounting_from_toml

    m = mounting_from_toml(TomlSection("x.toml", "mounting", {"matrix": [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}))
    e = Mounting.from_euler_deg(0.0, 0.0, 90.0)
    assert all(abs(a - b) < 1e-12 for ra, rb in zip(m.mat_bs, e.mat_bs) for a, b in zip(ra, rb))
    r = Mounting.from_euler_deg(180.0, 0.0, 0.0).apply((1.0, 2.0, 3.0))  # Xsens x-fwd/y-left/z-up
    assert all(abs(a - b) < 1e-12 for a, b in zip(r, (1.0, -2.0, -3.0)))
    for bad in ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], [[1, 0, 0], [0, 2, 0], [0, 0, 1]], [[1, 0], [0, 1]]):
        with pytest.raises(ConfigError, match="mounting.matrix"):
            mounting_from_toml(TomlSection("x.toml", "mounting", {"matrix": bad}))
    with pytest.raises(ConfigError, match="not both"):
        mounting_from_toml(TomlSection("x.toml", "mounting", {"matrix": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                                              "yaw_deg": 3.0}))


def test_record_to_sample():
    (_, rec), = feed_in_chunks(c10.Ch10Parser(MAP), PACKETS[6])
    s = rec.to_sample(1234.5)
    assert (s.t, s.dtheta, s.dvel, s.counter) == (1234.5, rec.dtheta, rec.dvel, 6)


def with_secondary_header_and_checksum(raw: bytes, checksum_kind: int) -> bytes:
    """Rebuild a packet with a secondary header and a data checksum (8/16/32-bit sum of the body)."""
    h = c10.parse_header(raw)
    body = raw[24:]  # CSDW + messages + filler
    sec = (1234).to_bytes(8, "little") + b"\0\0"
    sec += (sum(int.from_bytes(sec[i:i + 2], "little") for i in range(0, 10, 2)) & 0xFFFF).to_bytes(2, "little")
    size = (0, 1, 2, 4)[checksum_kind]
    body += bytes(-(len(body) + size) % 4)  # filler, then the checksum ends the packet
    total = sum(int.from_bytes(body[i:i + size], "little") for i in range(0, len(body), size))
    tail = (total & ((1 << 8 * size) - 1)).to_bytes(size, "little")
    new = c10.PacketHeader(h.channel_id, 24 + 12 + len(body) + len(tail), h.data_length, h.sequence,
                           0x80 | checksum_kind, h.data_type, h.rtc)
    return imu_encode.encode_header(new) + sec + body + tail


@pytest.mark.parametrize("kind", [1, 2, 3])
def test_secondary_header_and_data_checksums(kind):
    good = with_secondary_header_and_checksum(PACKETS[3], kind)
    p = c10.Ch10Parser(MAP)
    assert [r.counter for _, r in feed_in_chunks(p, good)] == [3]
    bad = bytearray(good)
    bad[40] ^= 0x01  # a data word inside the body
    assert feed_in_chunks(p, bytes(bad)) == [] and p.stats.bad_frames == 1


def test_time_packets_month_year_day_of_year_and_bad_digits():
    import datetime as dt
    import struct

    when = dt.datetime(2026, 12, 12, 7, 8, 59, 120000)
    raw = imu_encode.encode_time_packet(when, 5_000)
    (_, rec), = feed_in_chunks(c10.Ch10Parser(MAP), raw)
    assert (rec.time, rec.rtc_ns, rec.time_format) == (when, 500_000, c10.TIME_FORMAT_GPS)
    assert rec.gps_ns(18) == ((when - c10.GPS_EPOCH) // dt.timedelta(microseconds=1)) * 1000
    # day-of-year format (what IRIG-B gives): day 346 of 2026 is 12 December
    body = bytearray(raw[24:])
    body[0:4] = struct.pack("<I", (c10.TIME_FORMAT_UTC_FROM_GPS << 4) | 1)
    body[8:10] = struct.pack("<H", 6 | (4 << 4) | (3 << 8))
    h = c10.parse_header(raw)
    day_raw = imu_encode.encode_header(h) + bytes(body)
    (_, rec), = feed_in_chunks(c10.Ch10Parser(MAP, year=2026), day_raw)
    assert rec.time == when and rec.gps_ns(18) - 18 * 10**9 == ((when - c10.GPS_EPOCH) // dt.timedelta(microseconds=1)) * 1000
    undated = c10.Ch10Parser(MAP)
    assert feed_in_chunks(undated, day_raw) == [] and undated.undated_time_packets == 1
    # dated by a nearby date instead (the daemon passes the host's): the nearest year wins, so
    # day 346 read on 3 January 2027 is still December 2026
    for near in (dt.date(2026, 10, 1), dt.date(2026, 12, 31), dt.date(2027, 1, 3)):
        (_, rec), = feed_in_chunks(c10.Ch10Parser(MAP, near=near), day_raw)
        assert rec.time == when, near
    body[4:6] = struct.pack("<H", 0x0F0F)  # 15 in a BCD digit
    bad = c10.Ch10Parser(MAP, year=2026)
    assert feed_in_chunks(bad, imu_encode.encode_header(h) + bytes(body)) == [] and bad.stats.bad_frames == 1


def test_decode_prints_time_packets(tmp_path, capsys):
    import datetime as dt

    from surveynav import cli

    path = tmp_path / "x.ch10"
    path.write_bytes(imu_encode.encode_time_packet(dt.datetime(2026, 1, 2, 3, 4, 5), 10) + PACKETS[0])
    assert cli.main(["decode", "ch10", str(path)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == ('{"type": "ch10_time", "rtc_ns": 1000, "time": "2026-01-02T03:04:05", '
                     '"time_format": 5, "source": 1}')


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([c10.DATA_TYPE_1553_F1, c10.DATA_TYPE_TIME_F1]), st.binary(max_size=120),
       st.integers(0, 255), st.sampled_from([None, 2026]))
def test_random_bodies_behind_valid_headers_never_raise(data_type, body, flags, year):
    body += bytes(-len(body) % 4)
    h = c10.PacketHeader(3, 24 + len(body), len(body), 0, flags, data_type, 77)
    p = c10.Ch10Parser(MAP, year=year)
    out = feed_in_chunks(p, imu_encode.encode_header(h) + body + PACKETS[5])
    assert p.stats.frames + p.stats.bad_frames >= 2
    assert out[-1][0] == PACKETS[5]
