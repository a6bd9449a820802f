"""Xsens MTData2/Xbus parser: decoding, mounting, counters, a generated capture, and bad input."""

import math
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from surveynav.protocols import xsens
from surveynav.protocols.imu_frames import Mounting
from surveynav.sim import imu_encode
from surveynav.types import ImuSample
from helpers import feed_in_chunks, imu_capture_output, read_expected_jsonl

DATA = Path(__file__).parents[1] / "data" / "xsens"
SAMPLES = [ImuSample(0.01 * i, (1e-3 * i, -2e-3, 3e-4), (0.01, 0.02 * i, -0.098), i) for i in range(40)]
FRAMES = [imu_encode.xsens_mtdata2(s, i, 100 * i) for i, s in enumerate(SAMPLES)]


def test_decodes_increments_counter_and_time():
    out = feed_in_chunks(xsens.XsensParser(), b"".join(FRAMES[:3]))
    assert [r.counter for _, r in out] == [0, 1, 2]
    raw, rec = out[2]
    assert raw == FRAMES[2]
    assert rec.time_ns == 200 * xsens.SAMPLE_TIME_FINE_NS
    for got, want in zip(rec.dtheta + rec.dvel, SAMPLES[2].dtheta + SAMPLES[2].dvel):
        assert math.isclose(got, want, rel_tol=1e-6, abs_tol=1e-9)


def test_mounting_rotates_sensor_to_body():
    # sensor x along body y: a body-frame increment survives encode (b->s) and decode (s->b)
    mount = Mounting.from_euler_deg(0.0, 0.0, 90.0)
    frame = imu_encode.xsens_mtdata2(SAMPLES[5], 5, 0, mounting=mount)
    sensor = next(xsens.XsensParser().feed(frame))[1]
    body = next(xsens.XsensParser(mount).feed(frame))[1]
    assert math.isclose(sensor.dvel[0], SAMPLES[5].dvel[1], rel_tol=1e-6)  # body y seen on sensor x
    assert all(math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9) for a, b in zip(body.dvel, SAMPLES[5].dvel))


def test_missing_samples_counted_across_wrap():
    p = xsens.XsensParser()
    frames = [imu_encode.xsens_mtdata2(SAMPLES[0], c, 0) for c in (65533, 65534, 1, 2)]
    assert [r.missed for _, r in feed_in_chunks(p, b"".join(frames))] == [0, 0, 2, 0]
    assert p.counter.missed_total == 2


def test_extended_length_frame():
    data = b"".join(imu_encode.xsens_mtdata2(SAMPLES[1], 1, 0)[4:-1] for _ in range(6))
    frame = imu_encode.xbus_frame(xsens.MID_MTDATA2, data)  # > 254 bytes: LEN = 0xFF + 2 bytes
    assert frame[3] == 0xFF
    p = xsens.XsensParser()
    assert len(feed_in_chunks(p, frame)) == 1 and p.stats.bad_frames == 0


def test_other_messages_are_not_errors():
    p = xsens.XsensParser()
    feed_in_chunks(p, imu_encode.xbus_frame(0x3E, b"") + FRAMES[0])  # WakeUp, then data
    assert (p.other_messages, p.stats.frames, p.stats.bad_frames) == (1, 2, 0)


def test_generated_capture_matches_expected_output():
    got = imu_capture_output(xsens.XsensParser(), (DATA / "capture.bin").read_bytes(), chunk=7)
    assert got == read_expected_jsonl(DATA / "capture.expected.jsonl")


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=800), st.integers(1, 64))
def test_random_bytes_never_raise(data, chunk):
    p = xsens.XsensParser()
    feed_in_chunks(p, data, chunk)
    assert p.stats.bytes == len(data)


@settings(max_examples=100, deadline=None)
@given(garbage=st.binary(max_size=300), cut=st.integers(1, len(FRAMES[0]) - 1),
       flip=st.integers(1, len(FRAMES[0]) - 1), chunk=st.integers(1, 100))
def test_resynchronizes_after_garbage_truncation_and_bad_checksum(garbage, cut, flip, chunk):
    bad = bytearray(FRAMES[1])
    bad[flip] ^= 0x5A
    stream = garbage + FRAMES[0][:cut] + bytes(bad) + b"".join(FRAMES[2:])
    p = xsens.XsensParser()
    got = {raw for raw, _ in feed_in_chunks(p, stream, chunk)}
    assert bytes(bad) not in got
    assert p.stats.bad_frames + p.stats.skipped_bytes >= 1  # a broken BID is skipped, not framed
    # A false header in the garbage may claim up to MAX_PAYLOAD bytes and swallow the frames it
    # spans; the 8-bit checksum can also pass by chance once. After that every frame decodes.
    swallowed = math.ceil((xsens.MAX_PAYLOAD + 7) / len(FRAMES[0])) + 1
    assert FRAMES[-1] in got
    assert len(got & set(FRAMES[2:])) >= len(FRAMES) - 2 - swallowed
    if xsens.PREAMBLE not in garbage:
        assert len(got & set(FRAMES[2:])) >= len(FRAMES) - 3


def test_serial_schedule_for_the_pty_standin():
    sched = imu_encode.serial_schedule(SAMPLES[:5], "xsens")
    assert [round(t, 9) for t, _ in sched] == [0.0, 0.01, 0.02, 0.03, 0.04]
    out = feed_in_chunks(xsens.XsensParser(), b"".join(f for _, f in sched))
    assert [r.time_ns for _, r in out] == [0, 10_000_000, 20_000_000, 30_000_000, 40_000_000]


def test_ned_or_nwu_output_is_counted_not_read_on_the_wrong_axes():
    """XDI bits 2-3 are the coordinate system: DeltaQ/DeltaV marked NED (0x4) or NWU (0x8) are
    counted as other_coordinates (the driver expects the default ENU sensor-frame increments),
    while the precision bits 0-1 alone pick float32 or float64."""
    import struct

    def frame(dq_xdi: int, dv_xdi: int, code: str = "f") -> bytes:
        packets = [(dq_xdi, struct.pack(f">4{code}", 1.0, 0.0, 0.0, 0.0)),
                   (dv_xdi, struct.pack(f">3{code}", 0.0, 0.0, -0.098))]
        data = b"".join(struct.pack(">HB", x, len(p)) + p for x, p in packets)
        return imu_encode.xbus_frame(xsens.MID_MTDATA2, data)

    p = xsens.XsensParser()
    ok = feed_in_chunks(p, frame(xsens.XDI_DELTA_Q | 0x3, xsens.XDI_DELTA_V | 0x3, "d"))
    assert len(ok) == 1 and math.isclose(ok[0][1].dvel[2], -0.098)
    for bits in (0x4, 0x8):
        assert feed_in_chunks(p, frame(xsens.XDI_DELTA_Q | bits, xsens.XDI_DELTA_V | bits)) == []
    assert p.other_coordinates == 2 and p.incomplete == 2 and p.stats.bad_frames == 0
