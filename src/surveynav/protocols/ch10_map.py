"""The INS message map: which 1553 messages carry which quantity (``drivers/ins-1553.toml``).

Split from :mod:`.ch10_1553` (which re-exports every name here): the map's tables, their
validation when read, and :class:`MessageDecoder`, the map of one message turned once into a
precompiled ``struct`` layout so that decoding a message costs one ``unpack_from`` and a few
integer operations instead of a slice, a loop and an Enum lookup per field.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

from ..config import TomlSection, load_toml
from .imu_frames import Mounting, mounting_from_toml

RTC_HZ = 10_000_000


class Quantity(enum.Enum):
    DTHETA_X = "dtheta_x"
    DTHETA_Y = "dtheta_y"
    DTHETA_Z = "dtheta_z"
    DVEL_X = "dvel_x"
    DVEL_Y = "dvel_y"
    DVEL_Z = "dvel_z"
    STATUS = "status"
    COUNTER = "counter"


_INCREMENTS = tuple(Quantity)[:6]
# A quantity's slot in the parser's list of latest values: the Enum's definition order.
SLOT = {q: i for i, q in enumerate(Quantity)}
STATUS_SLOT, COUNTER_SLOT = SLOT[Quantity.STATUS], SLOT[Quantity.COUNTER]


@dataclass(frozen=True, slots=True)
class FieldMap:
    quantity: Quantity
    word: int  # index of the first data word
    words: int  # 1 or 2 (16 or 32 bits)
    signed: bool  # two's complement
    lsb: float  # value of one LSB in SI units (rad, m/s; 1 for status and counter)
    msw_first: bool  # most significant word first

    def decode(self, data: tuple[int, ...]) -> float | int:
        ws = data[self.word:self.word + self.words]
        if not self.msw_first:
            ws = ws[::-1]
        raw = 0
        for w in ws:
            raw = (raw << 16) | w
        bits = 16 * self.words
        if self.signed and raw >> (bits - 1):
            raw -= 1 << bits
        return raw if self.integer else raw * self.lsb

    @property
    def integer(self) -> bool:
        """Status and counter are passed through as integers, not scaled."""
        return self.quantity is Quantity.STATUS or self.quantity is Quantity.COUNTER

    def encode(self, value: float | int) -> list[int]:
        bits = 16 * self.words
        raw = int(value) if self.integer else round(value / self.lsb)
        lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if self.signed else (0, (1 << bits) - 1)
        raw = min(max(raw, lo), hi) & ((1 << bits) - 1)
        ws = [(raw >> (16 * k)) & 0xFFFF for k in reversed(range(self.words))]
        return ws if self.msw_first else ws[::-1]


@dataclass(frozen=True, slots=True)
class MessageMap:
    name: str
    rt_address: int
    subaddress: int
    transmit: bool
    word_count: int
    fields: tuple[FieldMap, ...]

    def key(self) -> tuple[int, int, bool]:
        return (self.rt_address, self.subaddress, self.transmit)


class MessageDecoder:
    """One message's fields as ``(slot, high word, low word or -1, lsb or None)`` operations.

    The data words are unpacked once with a format that reads the most significant word of a
    signed field as ``h``: ``high * 65536 + low`` is then the field's two's-complement value, the
    same integer :meth:`FieldMap.decode` assembles, so the scaled floats are bit-identical. A map
    that cannot share one format (a word read both signed and unsigned by overlapping fields, a
    field past ``word_count``) decodes with :meth:`FieldMap.decode` per field (``struct`` None).
    """

    __slots__ = ("word_count", "struct", "ops", "fields")

    def __init__(self, spec: MessageMap) -> None:
        self.word_count = spec.word_count
        self.fields = tuple((SLOT[f.quantity], f) for f in spec.fields)
        kinds: dict[int, str] = {}
        ops = []
        fits = True
        for f in spec.fields:
            hi = f.word if f.msw_first or f.words == 1 else f.word + 1
            lo = -1 if f.words == 1 else (f.word + 1 if f.msw_first else f.word)
            for w in range(f.word, f.word + f.words):
                kind = "h" if f.signed and w == hi else "H"
                fits &= kinds.setdefault(w, kind) == kind and w < spec.word_count
            ops.append((SLOT[f.quantity], hi, lo, None if f.integer else f.lsb))
        fmt = "".join(kinds.get(w, "H") for w in range(spec.word_count))
        self.struct = struct.Struct("<" + fmt) if fits else None
        self.ops = tuple(ops)

    def decode_into(self, values: list, buf, offset: int, count: int) -> None:
        """Write the fields of the ``count`` data words at ``buf[offset:]`` into ``values``."""
        if self.struct is None:
            data = struct.unpack_from(f"<{count}H", buf, offset)
            for slot, f in self.fields:
                values[slot] = f.decode(data)
            return
        w = self.struct.unpack_from(buf, offset)
        for slot, hi, lo, lsb in self.ops:
            raw = w[hi] if lo < 0 else w[hi] * 65536 + w[lo]
            values[slot] = raw if lsb is None else raw * lsb


@dataclass(frozen=True, slots=True)
class InsMap:
    """Which 1553 messages carry which quantity, read from ``drivers/ins-1553.toml``.

    A record is emitted when the *last* listed message arrives, with the latest values of the
    others (the bus controller polls them in the listed order within one minor frame).
    """

    messages: tuple[MessageMap, ...]
    channel_id: int | None  # None: any channel
    rtc_hz: int
    mounting: Mounting

    @property
    def counter_modulus(self) -> int | None:
        for m in self.messages:
            for f in m.fields:
                if f.quantity is Quantity.COUNTER:
                    return 1 << (16 * f.words)
        return None


def load_ins_map(path: str) -> InsMap:
    root = load_toml(path)
    bridge = root.section("bridge")
    channel = bridge.int("channel_id", 0, min=0, max=0xFFFF)
    rtc_hz = bridge.int("rtc_hz", RTC_HZ, min=1)
    bridge.finish()
    mount = root.section("mounting")
    mounting = mounting_from_toml(mount)
    mount.finish()
    tables = root.list("message")
    for i, t in enumerate(tables):
        if not isinstance(t, dict):
            raise root.error(f"message[{i}]", t, "expected a table")
    messages = tuple(_message_map(TomlSection(root.file, f"message[{i}]", t))
                     for i, t in enumerate(tables))
    root.finish()
    if not messages:
        raise root.error("message", tables, "at least one [[message]] is needed")
    have = {f.quantity for m in messages for f in m.fields}
    missing = [q.value for q in _INCREMENTS if q not in have]
    if missing:
        raise root.error("message", "...", f"no field for {', '.join(missing)}")
    return InsMap(messages, channel or None, rtc_hz, mounting)


def _message_map(s: TomlSection) -> MessageMap:
    name = s.str("name")
    rt = s.int("rt_address", min=0, max=30)  # 31 is the broadcast address
    sa = s.int("subaddress", min=1, max=30)  # 0 and 31 are mode codes
    transmit = s.bool("transmit", True)
    wc = s.int("word_count", min=1, max=32)
    fields = []
    for i, t in enumerate(s.list("field")):
        fs = TomlSection(s.file, f"{s.prefix}.field[{i}]", t if isinstance(t, dict) else {})
        fields.append(_field_map(fs, wc))
    s.finish()
    return MessageMap(name, rt, sa, transmit, wc, tuple(fields))


def _field_map(s: TomlSection, word_count: int) -> FieldMap:
    quantity = Quantity(s.str("quantity", choices=tuple(q.value for q in Quantity)))
    word = s.int("word", min=0, max=31)
    words = s.int("words", 1, min=1, max=2)
    if word + words > word_count:
        raise s.error("word", word, f"field runs past word_count {word_count}")
    signed = s.bool("signed", quantity not in (Quantity.STATUS, Quantity.COUNTER))
    lsb = s.float("lsb", 1.0, positive=True)
    order = s.str("word_order", "msw_first", choices=("msw_first", "lsw_first"))
    s.finish()
    return FieldMap(quantity, word, words, signed, lsb, order == "msw_first")
