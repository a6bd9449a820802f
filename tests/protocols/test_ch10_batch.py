"""Replaying a 1553 bridge's datagrams column-wise gives what feeding them one by one gives.

The fast path (:mod:`surveynav.protocols.ch10_batch`, used by ``ImuChannel.replay``) must
produce the same engine samples, bit for bit, the same mismatch count and leave the parser in
the same state as :meth:`Channel.replay`, the read-by-read path, for clean bridge traffic and
for traffic with every kind of damage mixed in.
"""

import datetime as dt
import random
from pathlib import Path

import pytest

from surveynav.protocols import ch10_1553 as c10
from surveynav.protocols.ch10_batch import DatagramBatch
from surveynav.service.sensors import Channel, ImuChannel
from surveynav.settings import ImuProtocol, ImuSettings, Source
from surveynav.sim import imu_encode
from surveynav.types import ImuSample

ROOT = Path(__file__).parents[2]
MAP_PATH = ROOT / "drivers" / "ins-1553.toml"
MAP = c10.load_ins_map(str(MAP_PATH))


def channel(mounting=None) -> ImuChannel:
    return ImuChannel(ImuSettings(ImuProtocol.CH10, Source("", "test"), 100.0, MAP_PATH, mounting, 0.0))


def bridge_reads(rng: random.Random, n: int) -> list[tuple[bool, bytes, tuple]]:
    """Datagrams as the stand-in bridge sends them (a time packet each second), one stamp each."""
    reads, seq = [], 0
    for i in range(n):
        if i % 100 == 50:
            tp = imu_encode.encode_time_packet(dt.datetime(2026, 1, 2, 3, 4, i // 100), 1000 * i,
                                               channel_id=3, sequence=seq % 256)
            reads.append((False, imu_encode.encode_udp(tp, seq), ()))
            seq += 1
        s = ImuSample(0.01 * i, tuple(rng.uniform(-0.2, 0.2) for _ in range(3)),
                      tuple(rng.uniform(-100.0, 100.0) for _ in range(3)), i)
        msgs = imu_encode.ch10_messages(s, i % 65536, MAP, 1000 * i, spacing_ticks=1)
        pkt = imu_encode.encode_packet(msgs, channel_id=3, sequence=seq % 256, rtc=1000 * i)
        reads.append((False, imu_encode.encode_udp(pkt, seq), ((0.01 * i, 0),)))
        seq += 1 + (rng.random() < 0.02)  # an occasional lost datagram
    return reads


def damage(rng: random.Random, reads: list) -> list:
    out = list(reads)
    for _ in range(rng.randrange(1, 12)):
        k = rng.randrange(len(out))
        flush, raw, stamps = out[k]
        raw = bytearray(raw)
        op = rng.randrange(9)
        if op == 0:
            raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)  # anywhere, header included
        elif op == 1:
            raw = raw[:rng.randrange(len(raw) + 1)]  # cut: the parser keeps the partial packet
        elif op == 2:
            raw += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 30)))  # trailing junk
        elif op == 3:
            stamps = stamps + stamps  # a stamp count the parser does not reproduce
        elif op == 4:
            stamps = ()
        elif op == 5:
            flush = True
        elif op == 6 and len(raw) > 4:
            raw[rng.randrange(4, min(60, len(raw)))] ^= 0xFF  # likely the block status or a command word
        elif op == 7:
            stamps = tuple((t, 1) for t, _ in stamps)  # logged as LATE: not fed
        else:
            out.insert(k, (False, bytes(raw[:4]) + bytes(rng.randrange(256) for _ in range(50)), ()))
            continue
        out[k] = (flush, bytes(raw), stamps)
    if rng.random() < 0.3:
        rng.shuffle(out)  # sequence numbers out of order, counters jumping back
    return out


def parser_state(ch: ImuChannel):
    u, p = ch.parser, ch.parser.packets
    return (p.stats.as_dict(), u.datagrams_lost, u.segmented, u._last, p.other_packets, p.bus_errors,
            p.packets_lost, p.counter.missed_total, p.counter.repeats, p.counter._last,
            list(p._values), p._complete, dict(p._last_seq), bytes(p._buf))


def assert_same_as_one_by_one(reads, mounting=None):
    slow, fast = channel(mounting), channel(mounting)
    want = Channel.replay(slow, reads)
    got = fast.replay(reads)
    assert got == want
    assert [type(s) for s in got[0]] == [type(s) for s in want[0]]
    assert parser_state(fast) == parser_state(slow)
    return got


@pytest.mark.parametrize("mounting", [None, (1.0, -2.0, 30.0)])
def test_clean_bridge_traffic(mounting):
    reads = bridge_reads(random.Random(1), 450)
    samples, origin, mismatches = assert_same_as_one_by_one(reads, mounting)
    assert len(samples) == 450 and mismatches == 0
    assert [reads[k][2][0][0] for k in origin] == [s.t for s in samples]  # the read it came from
    batch = DatagramBatch(channel(mounting).parser, [raw for _, raw, _ in reads])
    assert sum(batch.regular) == 450  # every IMU datagram took the column-wise path
    time_first = [r for r in reads if not r[2]] + [r for r in reads if r[2]]
    assert sum(DatagramBatch(channel().parser, [raw for _, raw, _ in time_first]).regular) == 450


@pytest.mark.parametrize("seed", range(25))
def test_damaged_traffic(seed):
    rng = random.Random(seed)
    mounting = (0.0, 0.0, 90.0) if seed % 2 else None
    assert_same_as_one_by_one(damage(rng, bridge_reads(rng, 300)), mounting)


def test_a_map_with_no_regular_layout_falls_back():
    reads = [(False, imu_encode.encode_udp(b"\x25\xeb" + bytes(60), 0), ((1.0, 0),)), (True, b"", ())]
    assert assert_same_as_one_by_one(reads) == ([], [], 1)
