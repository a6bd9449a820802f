"""Many Chapter 10 UDP datagrams at once, for replaying a log: numpy over the regular ones.

A bridge sends the same packet layout every minor frame: one datagram, one 1553 packet, the
same messages with the same command words and lengths; only the sequence numbers, time stamps
and data words change. :class:`DatagramBatch` finds, with a handful of numpy comparisons over
all datagrams of that layout, the ones that :class:`~.ch10_1553.Ch10UdpParser` would decode
to exactly one IMU sample without touching anything but its counters (no resynchronization, no
bad frame, no bus error, no time packet), and decodes runs of them column-wise. Everything
else -- and any datagram that arrives while the parser holds a partial packet -- goes through
the parser one datagram at a time, so the result and the parser's state afterwards are those
of feeding every datagram in order:

* values: the same integers as :class:`~.ch10_map.MessageDecoder` (high word read signed for
  signed fields), times the same LSB, rotated with the same operations in the same order, so
  the floats are bit-identical (numpy float64 arithmetic is IEEE, without fused operations);
* counters: ``stats.bytes``/``frames``, datagram and packet losses from the sequence numbers,
  the sample-counter tracker, and the latest values the next packet builds on.
"""

from __future__ import annotations

import numpy as np

from .ch10_1553 import (BSW_ERRORS, BSW_RT_TO_RT, DATA_TYPE_1553_F1, HEADER_LEN, SYNC,
                        UDP_HEADER, UDP_VERSION, Ch10UdpParser, _command_key, message_spans)
from .ch10_map import COUNTER_SLOT, SLOT

_SYNC_WORD = int.from_bytes(SYNC, "little")


class DatagramBatch:
    """The regular datagrams of ``datagrams`` (see the module docstring) and their decoding.

    ``regular[i]`` says whether datagram ``i`` may be decoded by :meth:`decode`; the caller
    feeds the others to the parser itself, in order.
    """

    def __init__(self, parser: Ch10UdpParser, datagrams: list[bytes]) -> None:
        self.parser = parser
        self.regular = [False] * len(datagrams)
        self._row: dict[int, int] = {}  # datagram index -> row of the word matrix
        self._layout = _layout(parser, datagrams)
        if self._layout is None:
            return
        size = self._layout.size
        index = [i for i, d in enumerate(datagrams) if len(d) == size]
        words = np.frombuffer(b"".join(datagrams[i] for i in index), dtype="<u2")
        self._words = words.reshape(len(index), size // 2)
        ok = self._layout.matches(self._words)
        for row, i in enumerate(index):
            self._row[i] = row
            self.regular[i] = bool(ok[row])

    def decode(self, start: int, stop: int) -> list[tuple[tuple, tuple, int | None]]:
        """``(dtheta, dvel, counter)`` of the regular datagrams ``start..stop-1`` (all regular,
        rows consecutive), advancing the parser as feeding them would."""
        lay, udp = self._layout, self.parser
        p = udp.packets
        w = self._words[self._row[start]:self._row[stop - 1] + 1]
        n = len(w)
        udp_seq = (w[:, 0] >> 8).astype(np.int64) | (w[:, 1].astype(np.int64) << 8)
        udp.datagrams_lost += _losses(udp._last, udp_seq, 1 << 24)
        udp._last = int(udp_seq[-1])
        seq = (w[:, 8] >> 8).astype(np.int64)
        p.packets_lost += _losses(p._last_seq.get(lay.channel), seq, 256)
        p._last_seq[lay.channel] = int(seq[-1])
        p.stats.bytes += n * lay.size
        p.stats.frames += n
        values = {slot: _column(w, column, lo, lsb, signed) for slot, column, lo, lsb, signed in lay.ops}
        dtheta, dvel = [values[s] for s in range(3)], [values[s] for s in range(3, 6)]
        if p._rotate:
            dtheta, dvel = _rotate(p.map.mounting.mat_bs, dtheta), _rotate(p.map.mounting.mat_bs, dvel)
        counter = values.get(COUNTER_SLOT)
        if counter is not None:
            _track_counter(p.counter, counter)
        for slot, col in values.items():
            p._values[slot] = col[-1].item()
        p._complete = True
        th = list(zip(*(c.tolist() for c in dtheta)))
        dv = list(zip(*(c.tolist() for c in dvel)))
        counters = counter.tolist() if counter is not None else [None] * n
        return list(zip(th, dv, counters))


class _Layout:
    """The word positions of one regular datagram layout, taken from a template datagram."""

    def __init__(self, size: int, channel: int, fixed: list[tuple[int, int, int]], ops: list) -> None:
        self.size = size  # bytes of the datagram (transfer header + one packet)
        self.channel = channel
        self.fixed = fixed  # (word index, mask, value) every regular datagram has
        self.ops = ops  # (slot, word index, low word index or -1, lsb or None, signed high word)

    def matches(self, w: np.ndarray) -> np.ndarray:
        cols = np.array([c for c, _, _ in self.fixed])
        masks = np.array([m for _, m, _ in self.fixed], dtype=np.uint16)
        want = np.array([v for _, _, v in self.fixed], dtype=np.uint16)
        ok = ((w[:, cols] & masks) == want).all(axis=1)
        header = w[:, 2:13].sum(axis=1, dtype=np.int64) & 0xFFFF  # the 11 words before the checksum
        return ok & (header == w[:, 13])


_TEMPLATE_TRIES = 16  # datagrams looked at for a layout: a time packet or two may come first


def _layout(parser: Ch10UdpParser, datagrams: list[bytes]) -> _Layout | None:
    """The layout of the first datagram that is one whole 1553 packet decoding to one sample."""
    tries = 0
    for d in datagrams:
        if len(d) >= UDP_HEADER.size + HEADER_LEN and d[4:6] == SYNC:
            layout = _template(parser.packets, d)
            tries += 1
            if layout is not None or tries == _TEMPLATE_TRIES:
                return layout
    return None


def _template(p, d: bytes) -> _Layout | None:
    size = len(d)
    h = p._frame_at(d, 4, size)
    if h is None or not isinstance(h, tuple):
        return None
    raw, fields, body = h
    channel, plen, dlen, _, _, flags, dtype = fields[:7]
    if (plen != size - 4 or body != HEADER_LEN or flags & 0xC3 or dtype != DATA_TYPE_1553_F1
            or p.map.channel_id not in (None, channel) or d[0] != UDP_VERSION):
        return None
    spans = message_spans(raw, body, body + dlen)
    if spans is None:
        return None
    word = lambda byte: (byte + 4) // 2  # word index in the datagram of a byte offset in raw
    fixed = [(0, 0x00FF, UDP_VERSION), (2, 0xFFFF, _SYNC_WORD), (3, 0xFFFF, channel)]
    fixed += [(i, 0xFFFF, int.from_bytes(d[2 * i:2 * i + 2], "little")) for i in (4, 5, 6, 7, 9)]
    fixed += [(word(body), 0xFFFF, int.from_bytes(raw[body:body + 2], "little")),
              (word(body) + 1, 0x00FF, raw[body + 2])]
    ops, written, triggers = [], set(), 0
    for offset, length in spans:
        fixed.append((word(offset + 12), 0xFFFF, length))
        nwords = length >> 1
        command = int.from_bytes(raw[offset + 14:offset + 16], "little") if nwords else 0
        if nwords:
            fixed.append((word(offset + 14), 0xFFFF, command))
        key = command >> 5
        dec = p._decoders.get(key)
        if dec is None:
            continue
        bsw = int.from_bytes(raw[offset + 8:offset + 10], "little")
        if bsw & BSW_RT_TO_RT:  # as Ch10Parser._on_message
            first, count = 3, nwords - 4
        else:
            first, count = (2 if command & 0x400 else 1), nwords - 2
        if bsw & BSW_ERRORS or count < dec.word_count or dec.struct is None or triggers:
            return None  # an error, a short message, an unusual map, or fields after the sample
        fixed.append((word(offset + 8), BSW_ERRORS | BSW_RT_TO_RT, bsw & BSW_RT_TO_RT))
        kinds = dec.struct.format.lstrip("<")
        base = word(offset + 14 + 2 * first)
        for slot, hi, lo, lsb in dec.ops:
            if slot in written:
                return None  # a quantity in two messages: the later one wins, keep it simple
            written.add(slot)
            ops.append((slot, base + hi, -1 if lo < 0 else base + lo, lsb, kinds[hi] == "h"))
        triggers += key == p._trigger
    have = {SLOT[f.quantity] for m in p.map.messages for f in m.fields}
    if triggers != 1 or written != have or not set(range(6)) <= written:
        return None
    return _Layout(size, channel, fixed, ops)


def _column(w: np.ndarray, column: int, lo: int, lsb: float | None, signed: bool) -> np.ndarray:
    hi = (w[:, column].view(np.int16) if signed else w[:, column]).astype(np.int64)
    raw = hi if lo < 0 else hi * 65536 + w[:, lo]
    return raw if lsb is None else raw * lsb  # int64 -> float64 is exact below 2**53


def _rotate(m, v: list[np.ndarray]) -> list[np.ndarray]:
    """Mounting.apply, column-wise, with the same operations in the same order."""
    x, y, z = v
    return [m[i][0] * x + m[i][1] * y + m[i][2] * z for i in range(3)]


def _losses(last: int | None, seq: np.ndarray, modulus: int) -> int:
    """Sum of ``(seq - previous - 1) % modulus`` over a sequence-number column."""
    prev = seq[:-1] if last is None else np.concatenate(([last], seq[:-1]))
    cur = seq[1:] if last is None else seq
    return int(((cur - prev - 1) % modulus).sum())


def _track_counter(tracker, counters: np.ndarray) -> None:
    """CounterTracker.update over a column (only its totals and last value are kept)."""
    last = tracker._last
    prev = counters[:-1] if last is None else np.concatenate(([last], counters[:-1]))
    cur = counters[1:] if last is None else counters
    step = (cur - prev) % tracker.modulus
    tracker.repeats += int((step == 0).sum())
    gap = (step > 0) & (step <= tracker.modulus // 2)
    tracker.missed_total += int((step[gap] - 1).sum())
    tracker._last = int(counters[-1])
