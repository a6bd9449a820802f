"""Wheel data over CAN via DBC: unwrapping, direction, dropped/repeated frames, vehicle layouts."""

from pathlib import Path

import cantools
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from surveynav.config import TomlSection
from surveynav.errors import ConfigError
from surveynav.protocols import wheel_can as wc
from surveynav.sim.standin_can import encoder_frames
from surveynav.types import WheelTicks

DRIVERS = Path(__file__).parents[2] / "drivers"
ENC_DB = cantools.database.load_file(str(DRIVERS / "wheel-encoder.dbc"))
VW_DB = cantools.database.load_file(str(DRIVERS / "vehicle-vw-example.dbc"))


def run(parser, frames):
    return [r for f in frames for _, r in parser.feed_frame(f.arbitration_id, f.data, f.timestamp)]


def ticks(counts, t0=10.0):
    return [WheelTicks(t0 + 0.01 * i, c) for i, c in enumerate(counts)]


# forward, across the 16-bit wrap (the encoder starts near it), standstill, reverse, forward again
COUNTS = [0, 70, 140, 210, 210, 210, 150, 90, 30, 60, 135, 300]


def test_encoder_unwraps_signs_and_counts_direction_changes():
    p = wc.WheelCanParser(ENC_DB, wc.ENCODER_CONFIG)
    out = run(p, encoder_frames(ticks(COUNTS), ENC_DB, start_count=65_400))
    assert [r.count for r in out] == [c - COUNTS[0] for c in COUNTS[1:]]
    assert [r.t for r in out] == [t.t for t in ticks(COUNTS)[1:]]
    assert p.counters.wraps == 1 and p.counters.direction_changes == 2
    assert p.stats.frames == len(COUNTS) and p.stats.bad_frames == 0


def test_dropped_and_repeated_frames():
    frames = encoder_frames(ticks(COUNTS), ENC_DB)
    stream = frames[:3] + frames[5:8] + [frames[7]] + frames[8:]  # 2 dropped, 1 repeated
    p = wc.WheelCanParser(ENC_DB, wc.ENCODER_CONFIG)
    out = run(p, stream)
    assert (p.counters.dropped, p.counters.repeated) == (2, 1)
    assert out[-1].count == COUNTS[-1] and len(out) == len(stream) - 2


def test_fault_frames_are_counted_not_emitted():
    p = wc.WheelCanParser(ENC_DB, wc.ENCODER_CONFIG)
    out = run(p, encoder_frames(ticks(COUNTS), ENC_DB, faults=(4,)))
    assert p.counters.faults == 1 and len(out) == len(COUNTS) - 2 and out[-1].count == COUNTS[-1]


def test_up_down_counter_mode():
    cfg = wc.WheelCanConfig("WheelEncoder", ("PulseCount",), counter_mode=wc.CounterMode.UP_DOWN)
    spec = ENC_DB.get_message_by_name("WheelEncoder")
    raw = [65_530, 5, 65_534, 65_500]  # +11 across the wrap, -7 back across it, -34
    p = wc.WheelCanParser(ENC_DB, cfg)
    out = [r for i, v in enumerate(raw) for _, r in p.feed_frame(
        spec.frame_id, spec.encode({"PulseCount": v, "Direction": 0, "Status": 0, "RollingCounter": i}), i)]
    assert [r.count for r in out] == [11, 4, -30] and p.counters.wraps == 2


def vw_pulses(rl, rr, direction, counter):
    spec = VW_DB.get_message_by_name("WheelPulses")
    return spec.frame_id, spec.encode({"Checksum": 0, "Counter": counter % 16, "Pulses_FL": 0,
                                       "Pulses_FR": 0, "Pulses_RL": rl % 1024, "Pulses_RR": rr % 1024,
                                       "Direction": direction})


def test_vw_style_10_bit_counters_averaged_over_rear_wheels():
    cfg = wc.WheelCanConfig("WheelPulses", ("Pulses_RL", "Pulses_RR"), direction="Direction",
                            reverse_values=(2,), rolling_counter="Counter")
    p = wc.WheelCanParser(VW_DB, cfg)
    seq = [(1000, 1001, 1), (1030, 1033, 1), (1060, 1063, 1), (1080, 1081, 2), (1081, 1082, 3)]
    out = [r for i, (a, b, d) in enumerate(seq) for _, r in p.feed_frame(*vw_pulses(a, b, d, i), 0.02 * i)]
    # the counters only count up: RL +30 +30, 20 reversing, +1 (standstill counts as forward);
    # RR +32 +30, 18 reversing, +1; both wrap from 1023 to 0 once
    assert [r.count for r in out] == [31, 61, 42, 43] and p.counters.wraps == 2


def test_vw_wheel_speeds_to_odometer_speed():
    cfg = wc.WheelCanConfig("WheelSpeeds", ("Speed_RL", "Speed_RR"), kind=wc.Kind.SPEEDS)
    spec = VW_DB.get_message_by_name("WheelSpeeds")
    data = spec.encode({"Speed_FL": 0, "Speed_FR": 0, "Speed_RL": 36.0, "Speed_RR": 36.9})
    (raw, speed), = wc.WheelCanParser(VW_DB, cfg).feed_frame(spec.frame_id, data, 3.5)
    assert speed.t == 3.5 and speed.speed == pytest.approx(10.125, abs=0.003)
    assert raw == wc.pack_can_frame(spec.frame_id, data)


def test_byte_stream_of_can_frames():
    frames = encoder_frames(ticks(COUNTS), ENC_DB)
    stream = b"".join(wc.pack_can_frame(f.arbitration_id, f.data) for f in frames)
    p = wc.WheelCanParser(ENC_DB, wc.ENCODER_CONFIG)
    out = [r for i in range(0, len(stream), 5) for _, r in p.feed(stream[i:i + 5], t=1.0)]
    assert out[-1].count == COUNTS[-1]


def test_an_extended_id_or_an_fd_frame_on_the_encoders_id_is_not_the_encoder():
    """0x621 as a 29-bit id is another message than the DBC's 11-bit 0x621, and a frame longer
    than 8 bytes (CAN FD) is not a classic encoder frame: neither is read as pulses."""
    import struct

    frames = encoder_frames(ticks(COUNTS), ENC_DB)
    good = b"".join(wc.pack_can_frame(f.arbitration_id, f.data) for f in frames)
    ext = wc.pack_can_frame(frames[3].arbitration_id, bytes(8), extended=True)
    fd = struct.pack("<IB3x8s", frames[3].arbitration_id, 64, bytes(8))  # dlc 64
    p = wc.WheelCanParser(ENC_DB, wc.ENCODER_CONFIG)
    k = 16 * 5
    out = [r for _, r in p.feed(good[:k] + ext + fd + good[k:], t=1.0)]
    assert [r.count for r in out] == [c - COUNTS[0] for c in COUNTS[1:]]
    assert p.counters.other_frames == 1 and p.stats.bad_frames == 1


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="Pulses_XX"):
        wc.WheelCanParser(VW_DB, wc.WheelCanConfig("WheelPulses", ("Pulses_XX",)))
    with pytest.raises(ConfigError, match="NoSuch"):
        wc.WheelCanParser(VW_DB, wc.WheelCanConfig("NoSuch", ("x",)))
    with pytest.raises(ConfigError, match="unit"):
        wc.WheelCanParser(VW_DB, wc.WheelCanConfig("WheelPulses", ("Pulses_RL",), kind=wc.Kind.SPEEDS))


def test_config_from_toml():
    s = TomlSection("vehicle.toml", "wheel", {
        "dbc": "drivers/vehicle-vw-example.dbc", "message": "WheelPulses",
        "signals": ["Pulses_RL", "Pulses_RR"], "direction_signal": "Direction",
        "reverse_values": [2], "rolling_counter_signal": "Counter"})
    dbc, cfg = wc.config_from_toml(s)
    s.finish()
    assert dbc.endswith(".dbc") and cfg.reverse_values == (2,) and cfg.rolling_counter == "Counter"
    bad = TomlSection("vehicle.toml", "wheel", {"dbc": "x", "message": "m", "signals": ["a"], "kind": "rpm"})
    with pytest.raises(ConfigError, match="wheel.kind"):
        wc.config_from_toml(bad)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0x621, 0x116, 0xB2, 0x7FF]), st.binary(max_size=8)),
                max_size=40),
       st.binary(max_size=200))
def test_random_frames_and_bytes_never_raise(frames, stream):
    for db, cfg in ((ENC_DB, wc.ENCODER_CONFIG),
                    (VW_DB, wc.WheelCanConfig("WheelSpeeds", ("Speed_RL",), kind=wc.Kind.SPEEDS))):
        p = wc.WheelCanParser(db, cfg)
        for i, (can_id, data) in enumerate(frames):
            list(p.feed_frame(can_id, data, float(i)))
        list(p.feed(stream))
        assert p.stats.frames + p.stats.bad_frames + p.counters.other_frames >= len(frames)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(-300, 300), min_size=2, max_size=60),
       st.lists(st.sampled_from(["keep", "keep", "keep", "drop", "repeat"]), min_size=60, max_size=60),
       st.integers(0, 65_535))
def test_unwrapped_count_follows_the_truth_through_drops_repeats_and_reversals(steps, fate, start):
    counts = [0]
    for s in steps:
        counts.append(counts[-1] + s)
    frames = encoder_frames(ticks(counts), ENC_DB, start_count=start)
    sent, dropped = [frames[0]], 0
    for i in range(1, len(frames)):
        # Droppable: not two in a row (the 4-bit rolling counter stays unambiguous), not the
        # last, and not just before a reversal: the encoder's up-counter plus direction flag
        # cannot tell in which direction the pulses of a lost frame went (a limit of the layout).
        d, d_next = steps[i - 1], steps[i] if i < len(steps) else 0
        reversal = d * d_next < 0
        if fate[i - 1] == "drop" and sent[-1] is frames[i - 1] and i < len(frames) - 1 and not reversal:
            dropped += 1
            continue
        sent.append(frames[i])
        if fate[i - 1] == "repeat":
            sent.append(frames[i])
    p = wc.WheelCanParser(ENC_DB, wc.ENCODER_CONFIG)
    out = run(p, sent)
    assert out[-1].count == counts[-1]
    assert p.counters.dropped == dropped and p.counters.repeated == len(sent) - len(set(map(id, sent)))
