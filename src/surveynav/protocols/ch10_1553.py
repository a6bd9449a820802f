"""IRIG 106 Chapter 10 "MIL-STD-1553 Format 1" packets (data type 0x19) -> IMU records.

The INS message map is :mod:`.ch10_map`, time packets :mod:`.ch10_time` (both re-exported here),
the column-wise replay of a bridge's datagrams :mod:`.ch10_batch`.

Written from the layout in IRIG 106 Chapter 10 (and Chapter 11 in the 2017+ editions); pychapter10
was evaluated and not used: it reads whole packets from file objects and raises on bad input
instead of resynchronizing, pins ``bitstruct==8.11.0`` exactly and needs ``editables`` at run time.

Everything is little-endian. Packet header, 24 bytes::

    0  sync 0xEB25 (u16)        2  channel id (u16)       4  packet length (u32, bytes, %4 == 0)
    8  data length (u32)       12  data type version (u8) 13 sequence number (u8, per channel)
   14  flags (u8): b7 secondary header present, b6 intra-packet time source (0 = RTC),
       b5 RTC sync error, b4 data overflow, b3-2 secondary time format, b1-0 data checksum type
   15  data type (u8)          16  relative time counter (48 bits, 10 MHz)
   22  header checksum: 16-bit sum of the 11 words before it

Optional secondary header (12 bytes: 8 bytes time, 2 reserved, 2 checksum of the 5 words before).
Body: channel-specific data word (u32: b31-30 time tag bits, b23-0 message count), then per
message an 8-byte intra-packet time stamp (48-bit RTC), the block status word (b13 bus B,
b12 message error, b11 RT-to-RT, b10 format error, b9 response timeout, b5 word count error,
b4 sync type error, b3 invalid word), the gap times word (b15-8 gap 2, b7-0 gap 1, 0.1 us), the
length word (bytes of the words that follow) and the 1553 command, status and data words. Filler
pads the body to 4 bytes, then the optional data checksum.

Time Data Format 1 packets (data type 0x11) are decoded by :mod:`.ch10_time`.

Networks carry packets in UDP with a Chapter 10 transfer header, format 1 (u32: b3-0 version 1,
b7-4 type 0 = whole packets, b31-8 datagram sequence number); :class:`Ch10UdpParser` takes one
datagram per ``feed``. Segmented datagrams (type 1) are counted and dropped.
"""

from __future__ import annotations

import datetime as _dt
import struct
from dataclasses import dataclass
from typing import Iterator

from .base import StreamParser
from .ch10_map import (COUNTER_SLOT, RTC_HZ, SLOT, STATUS_SLOT, FieldMap, InsMap, MessageDecoder,
                       MessageMap, Quantity, load_ins_map)
from .ch10_time import (DATA_TYPE_TIME_F1, GPS_EPOCH, TIME_FORMAT_GPS, TIME_FORMAT_UTC_FROM_GPS,
                        Ch10Time, parse_time_body)
from .crc import sum16_le
from .imu_frames import CounterTracker, ImuRecord

SYNC = b"\x25\xeb"
HEADER_LEN = 24
SECONDARY_LEN = 12
DATA_TYPE_1553_F1 = 0x19
DATA_TYPE_VERSION = 0x06  # IRIG 106-07, the oldest edition whose header every recorder reads
MAX_PACKET_LEN = 524_288  # the standard's limit for one packet; a larger claim is garbage
RTC_MASK = (1 << 48) - 1  # the relative time counter wraps after 48 bits (325 days at 10 MHz)
UDP_HEADER = struct.Struct("<I")
UDP_VERSION = 1

BSW_BUS_B = 1 << 13
BSW_ERRORS = (1 << 12) | (1 << 10) | (1 << 9) | (1 << 5) | (1 << 4) | (1 << 3)
BSW_RT_TO_RT = 1 << 11
HEADER_STRUCT = struct.Struct("<HHIIBBBB6sH")
MESSAGE_HEADER = struct.Struct("<QHHH")
# The parser's own views of the same layouts: the header without the sync word and with the
# 48-bit RTC as its low 32 and high 16 bits (no bytes object to convert), the 11 words the
# header checksum sums, a message's time stamp and block status word, and its command word.
_HEADER = struct.Struct("<2xHIIBBBBIHH")
_HEADER_WORDS = struct.Struct("<11H")
_MESSAGE_TIME_STATUS = struct.Struct("<QH")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_INCREMENT_SLOTS = tuple(SLOT[q] for q in Quantity)[:6]
_BAD = object()  # Ch10Parser._frame_at: no valid packet starts here


@dataclass(frozen=True, slots=True)
class PacketHeader:
    channel_id: int
    packet_length: int
    data_length: int
    sequence: int
    flags: int
    data_type: int
    rtc: int  # 10 MHz ticks
    version: int = DATA_TYPE_VERSION


@dataclass(frozen=True, slots=True)
class BusMessage:
    """One 1553 message as the bridge recorded it; ``words`` = command, status and data words."""

    ipts: int  # intra-packet time stamp, RTC ticks
    block_status: int
    gap_times: int
    words: tuple[int, ...]

    @property
    def command(self) -> int:
        return self.words[0] if self.words else 0

    def key(self) -> tuple[int, int, bool]:
        """(RT address, subaddress, transmit) of the command word."""
        cmd = self.command
        return (cmd >> 11, (cmd >> 5) & 0x1F, bool(cmd & 0x400))

    def data_words(self) -> tuple[int, ...]:
        """The data words: after cmd+status for transmit, between cmd and status for receive."""
        if self.block_status & BSW_RT_TO_RT:
            return self.words[3:-1]
        if self.command & 0x400:
            return self.words[2:]
        return self.words[1:-1]


def parse_header(raw: bytes) -> PacketHeader | None:
    """The header of ``raw[:24]`` if its sync and checksum are right, else None."""
    if len(raw) < HEADER_LEN or raw[:2] != SYNC:
        return None
    _, ch, plen, dlen, ver, seq, flags, dtype, rtc, csum = HEADER_STRUCT.unpack_from(raw)
    if sum16_le(raw[:22]) != csum:
        return None
    return PacketHeader(ch, plen, dlen, seq, flags, dtype, int.from_bytes(rtc, "little"), ver)


def _data_checksum_ok(kind: int, body: bytes) -> bool:
    if kind == 0:
        return True
    size = (0, 1, 2, 4)[kind]
    if len(body) < size:
        return False
    data, stored = body[:-size], int.from_bytes(body[-size:], "little")
    data = data + bytes(-len(data) % size)
    total = sum(int.from_bytes(data[i:i + size], "little") for i in range(0, len(data), size))
    return total & ((1 << (8 * size)) - 1) == stored


def message_spans(buf, start: int, end: int) -> list[tuple[int, int]] | None:
    """``(offset, length)`` of every message of the 1553 body at ``buf[start:end]``.

    ``offset`` is where the message's 14-byte header starts, ``length`` the bytes of its words.
    None when the lengths do not add up (the whole packet is then a bad frame).
    """
    if end - start < 4:
        return None
    count = _U32.unpack_from(buf, start)[0] & 0xFFFFFF
    out, i = [], start + 4
    for _ in range(count):
        if i + 14 > end:
            return None
        length = _U16.unpack_from(buf, i + 12)[0]
        if length % 2 or i + 14 + length > end:
            return None
        out.append((i, length))
        i += 14 + length
    return out


def parse_1553_body(body: bytes) -> list[BusMessage]:
    """CSDW + messages -> BusMessages; ValueError when the lengths do not add up."""
    spans = message_spans(body, 0, len(body))
    if spans is None:
        raise ValueError("message lengths do not add up to the packet")
    out = []
    for i, length in spans:
        ipts, bsw, gaps, _ = MESSAGE_HEADER.unpack_from(body, i)
        words = struct.unpack_from(f"<{length // 2}H", body, i + 14)
        out.append(BusMessage(ipts & RTC_MASK, bsw, gaps, words))
    return out


class Ch10Parser(StreamParser):
    """Chapter 10 packets (a .ch10 file, or UDP payloads) -> ``(raw, ImuRecord | Ch10Time)``.

    The hot path (a replay decodes 100 packets per second of log) works on offsets into the raw
    packet: no header or message objects, the map's messages keyed by bits 15-5 of the command
    word and decoded by their precompiled :class:`MessageDecoder`, the latest values in a list
    by quantity slot.
    """

    def __init__(self, ins_map: InsMap, *, year: int | None = None,
                 near: _dt.date | None = None) -> None:
        self.map = ins_map
        # date day-of-year time packets: the year itself, or a date they are near (the host's);
        # neither: they are counted, not decoded
        self.year = year
        self.near = near
        self.undated_time_packets = 0
        super().__init__()
        self.counter = CounterTracker(ins_map.counter_modulus or 1)
        self.other_packets = 0  # good packets of other data types or channels (time, other buses)
        self.bus_errors = 0  # 1553 messages the bridge flagged with an error bit
        self.packets_lost = 0  # from gaps in the per-channel sequence number
        self._decoders = {_command_key(m): MessageDecoder(m) for m in ins_map.messages}
        self._trigger = _command_key(ins_map.messages[-1])
        self._values: list[float | int | None] = [None] * len(SLOT)
        self._complete = False  # every increment seen at least once
        self._last_seq: dict[int, int] = {}
        # Rotating by the identity matrix gives back the same floats (decoded values are finite
        # and, with a positive LSB, never -0.0), so it is skipped.
        self._rotate = not (ins_map.mounting.is_identity and all(
            f.lsb > 0 for m in ins_map.messages for f in m.fields))

    def feed(self, data: bytes) -> Iterator[tuple[bytes, ImuRecord | Ch10Time]]:
        """As :meth:`StreamParser.feed`; the packets of ``data`` are decoded when iteration starts."""
        yield from self.feed_all(data)

    def feed_all(self, data: bytes) -> list[tuple[bytes, ImuRecord | Ch10Time]]:
        """Every complete packet's ``(raw, record)`` pairs, as a list.

        The framing of :class:`StreamParser` (find the sync word, drop and count what cannot
        start a packet, keep an incomplete tail), done on offsets into the bytes rather than by
        deleting from the buffer: a UDP datagram is one whole packet, which is then decoded
        without being copied.
        """
        stats = self.stats
        stats.bytes += len(data)
        if self._buf:
            self._buf += data
            data = bytes(self._buf)
        elif type(data) is not bytes:
            data = bytes(data)
        out: list[tuple[bytes, ImuRecord | Ch10Time]] = []
        pos, end = 0, len(data)
        while pos < end:
            start = data.find(SYNC, pos)
            if start < 0:  # keep a last 0x25: it may be the first half of a sync word
                start = end - 1 if data[end - 1] == SYNC[0] else end
                stats.skipped_bytes += start - pos
                pos = start
                break
            stats.skipped_bytes += start - pos
            pos = start
            frame = self._frame_at(data, pos, end)
            if frame is None:
                break
            if frame is _BAD:
                stats.bad_frames += 1
                stats.skipped_bytes += 1
                pos += 1
                continue
            raw, h, body = frame
            pos += len(raw)
            for record in self._decode(h, raw, body):
                out.append((raw, record))
        if pos < end:
            self._buf = bytearray(data[pos:])
        elif self._buf:
            self._buf = bytearray()
        return out

    def has_partial_packet(self) -> bool:
        """Whether bytes of an incomplete packet (or a possible sync byte) wait for the next feed."""
        return bool(self._buf)

    def discard_partial(self) -> None:
        """Drop an incomplete packet waiting for more bytes (counted as a bad frame; a lone
        possible sync byte as skipped): where the transport delivers whole packets only."""
        if self._buf:
            if len(self._buf) > 1:
                self.stats.bad_frames += 1
            self.stats.skipped_bytes += len(self._buf)
            self._buf = bytearray()

    def _frame_at(self, data: bytes, pos: int, end: int):
        """The packet starting (with its sync word) at ``data[pos]``: ``(raw, header fields as
        _HEADER unpacks them, offset of the body in raw)``; ``_BAD`` if no valid packet starts
        there; None if more bytes are needed to tell."""
        if end - pos < HEADER_LEN:
            return None
        h = _HEADER.unpack_from(data, pos)
        plen = h[1]
        if sum(_HEADER_WORDS.unpack_from(data, pos)) & 0xFFFF != h[9] \
                or not HEADER_LEN + h[2] <= plen <= MAX_PACKET_LEN or plen % 4:
            return _BAD
        if end - pos < plen:
            return None
        raw = data[pos:pos + plen]  # the very object when the datagram is exactly one packet
        body = self._body_start(h, raw)
        return _BAD if body is None else (raw, h, body)

    @staticmethod
    def _body_start(h: tuple, raw: bytes) -> int | None:
        flags, dlen, plen = h[5], h[2], h[1]
        if not flags & 0x83:  # no secondary header, no data checksum: the common case
            return HEADER_LEN
        start = HEADER_LEN
        if flags & 0x80:
            sec = raw[HEADER_LEN:HEADER_LEN + SECONDARY_LEN]
            if len(sec) < SECONDARY_LEN or sum16_le(sec[:10]) != int.from_bytes(sec[10:], "little"):
                return None
            start += SECONDARY_LEN
        if start + dlen > plen or not _data_checksum_ok(flags & 3, raw[start:]):
            return None
        return start

    def _decode(self, h: tuple, raw: bytes, start: int) -> list[ImuRecord | Ch10Time]:
        channel, _, dlen, _, seq, flags, dtype = h[:7]
        if dtype == DATA_TYPE_TIME_F1:
            return self._decode_time(h[7] | h[8] << 32, raw[start:start + dlen])
        if dtype != DATA_TYPE_1553_F1 or (self.map.channel_id not in (None, channel)):
            self.stats.frames += 1
            self.other_packets += 1
            return []
        if flags & 0x40:  # time stamps in the secondary header's format: not what bridges send
            self.stats.bad_frames += 1
            return []
        spans = message_spans(raw, start, start + dlen)
        if spans is None:
            self.stats.bad_frames += 1
            return []
        self.stats.frames += 1
        self._track_sequence(channel, seq)
        out = []
        for offset, length in spans:
            record = self._on_message(raw, offset, length)
            if record is not None:
                out.append(record)
        return out

    def _decode_time(self, rtc: int, body: bytes) -> list[Ch10Time]:
        try:
            record = parse_time_body(body, rtc * 1_000_000_000 // self.map.rtc_hz, self.year,
                                     self.near)
        except ValueError:
            self.stats.bad_frames += 1
            return []
        self.stats.frames += 1
        if record is None:
            self.undated_time_packets += 1
            return []
        return [record]

    def _track_sequence(self, channel: int, sequence: int) -> None:
        last = self._last_seq.get(channel)
        if last is not None:
            self.packets_lost += (sequence - last - 1) % 256
        self._last_seq[channel] = sequence

    def _on_message(self, raw: bytes, offset: int, length: int) -> ImuRecord | None:
        """The message whose header is at ``raw[offset:]`` (see :class:`BusMessage` for the words)."""
        nwords = length >> 1
        command = _U16.unpack_from(raw, offset + 14)[0] if nwords else 0
        key = command >> 5
        decoder = self._decoders.get(key)
        if decoder is None:
            return None
        ipts, bsw = _MESSAGE_TIME_STATUS.unpack_from(raw, offset)
        if bsw & BSW_ERRORS:
            self.bus_errors += 1
            return None
        if bsw & BSW_RT_TO_RT:  # BusMessage.data_words as word offsets and counts
            first, count = 3, nwords - 4
        else:
            first, count = (2 if command & 0x400 else 1), nwords - 2
        if count < 0:
            count = 0
        if count < decoder.word_count:
            self.bus_errors += 1
            return None
        values = self._values
        decoder.decode_into(values, raw, offset + 14 + 2 * first, count)
        if not self._complete:
            self._complete = all(values[s] is not None for s in _INCREMENT_SLOTS)
        if key != self._trigger or not self._complete:
            return None
        return self._record(ipts & RTC_MASK)

    def _record(self, ipts: int) -> ImuRecord:
        v = self._values
        dtheta, dvel = (v[0], v[1], v[2]), (v[3], v[4], v[5])
        if self._rotate:
            mount = self.map.mounting
            dtheta, dvel = mount.apply(dtheta), mount.apply(dvel)
        counter, status = v[COUNTER_SLOT], v[STATUS_SLOT]
        if counter is not None:
            counter = int(counter)
        return ImuRecord("ch10", dtheta, dvel, counter, ipts * 1_000_000_000 // self.map.rtc_hz,
                         0 if status is None else int(status),
                         0 if counter is None else self.counter.update(counter))


def _command_key(m: MessageMap) -> int:
    """Bits 15-5 of the command word addressing ``m`` (RT address, T/R, subaddress); -1 for a
    map entry no command word can address."""
    if not (0 <= m.rt_address <= 31 and 0 <= m.subaddress <= 31):
        return -1
    return (m.rt_address << 6) | (int(m.transmit) << 5) | m.subaddress


class Ch10UdpParser:
    """One UDP datagram (transfer header format 1 + whole packets) per ``feed``."""

    def __init__(self, ins_map: InsMap, *, year: int | None = None,
                 near: _dt.date | None = None) -> None:
        self.packets = Ch10Parser(ins_map, year=year, near=near)
        self.stats = self.packets.stats
        self.datagrams_lost = 0
        self.segmented = 0
        self._last: int | None = None

    def feed(self, datagram: bytes) -> Iterator[tuple[bytes, ImuRecord | Ch10Time]]:
        return iter(self.feed_all(datagram))

    def feed_all(self, datagram: bytes) -> list[tuple[bytes, ImuRecord | Ch10Time]]:
        """The records of one datagram's packets. A full-packets datagram (transfer type 0)
        holds whole packets only: a packet it leaves incomplete is bad (counted) and dropped,
        never completed from the next datagram (a header claiming 512 KiB would otherwise
        swallow every datagram until that much had come)."""
        payload = self._payload(datagram)
        if payload is None:
            return []
        out = self.packets.feed_all(payload)
        self.packets.discard_partial()
        return out

    def _payload(self, datagram: bytes) -> bytes | None:
        """The packets of a datagram after its transfer header; None (counted) if there are none."""
        if len(datagram) < UDP_HEADER.size:
            self.stats.bytes += len(datagram)
            self.stats.bad_frames += 1
            return None
        (word,) = UDP_HEADER.unpack_from(datagram)
        if word & 0xF != UDP_VERSION or (word >> 4) & 0xF not in (0, 1):
            self.stats.bytes += len(datagram)
            self.stats.bad_frames += 1
            return None
        seq = word >> 8
        if self._last is not None:
            self.datagrams_lost += (seq - self._last - 1) % (1 << 24)
        self._last = seq
        if (word >> 4) & 0xF == 1:
            self.stats.bytes += len(datagram)
            self.segmented += 1
            return None
        self.stats.bytes += UDP_HEADER.size
        return datagram[UDP_HEADER.size:]


__all__ = [  # with the names of .ch10_map and .ch10_time, which are re-exported from here
    "BusMessage", "Ch10Parser", "Ch10Time", "Ch10UdpParser", "FieldMap", "InsMap", "MessageMap",
    "PacketHeader", "Quantity", "load_ins_map", "message_spans", "parse_1553_body", "parse_header",
    "parse_time_body", "DATA_TYPE_1553_F1", "DATA_TYPE_TIME_F1", "GPS_EPOCH", "HEADER_LEN",
    "TIME_FORMAT_GPS", "TIME_FORMAT_UTC_FROM_GPS"]
