"""Xsens MTi: MTData2 messages in Xbus framing (MT Low-Level Communication Protocol, "MT LLCP").

Xbus frame (all multi-byte fields big-endian)::

    PRE 0xFA | BID 0xFF | MID | LEN | [EXT LEN, 2 bytes, when LEN == 0xFF] | DATA | CHECKSUM

The checksum byte makes the sum of every byte from BID to CHECKSUM zero modulo 256 (the preamble is
not summed). MTData2 (MID 0x36) data are a sequence of packets ``XDI (2) | size (1) | payload``,
where bits 0-1 of the XDI select the number format (0 = float32, 3 = float64; only those two are
decoded here), bits 2-3 the coordinate system (0 = ENU, the MTi's default, in which DeltaQ and
DeltaV are the sensor-frame increments this driver expects; 0x4 NED and 0x8 NWU are counted as
``other_coordinates`` and not decoded, rather than read on the wrong axes) and the remaining bits
the quantity:

==========  ==============  ======================================================
XDI & ~0xF  quantity        payload
==========  ==============  ======================================================
0x8030      DeltaQ          quaternion increment q0..q3 (scalar first), sensor frame
0x4010      DeltaV          velocity increment x, y, z (m/s), sensor frame
0x1060      SampleTimeFine  uint32, 10 kHz ticks of the sensor's own clock
0x1020      PacketCounter   uint16, +1 per output packet, wraps at 65536
0xE020      StatusWord      uint32
==========  ==============  ======================================================

The Xsens sensor frame is x forward, y left, z up; the configured :class:`Mounting` takes it to
the body frame (roll 180 deg for a sensor mounted upright on a forward-right-down body).
"""

from __future__ import annotations

import struct
from typing import Iterator

from .base import StreamParser
from .imu_frames import CounterTracker, ImuRecord, Mounting, quaternion_to_rotation_vector

PREAMBLE = 0xFA
BUS_ID = 0xFF  # the "master device" id every MTi uses for its own messages
MID_MTDATA2 = 0x36
_EXT_LEN = 0xFF
# Longest payload the MT LLCP allows with the extended length field; a longer claim is garbage.
MAX_PAYLOAD = 2048

XDI_DELTA_Q = 0x8030
XDI_DELTA_V = 0x4010
XDI_SAMPLE_TIME_FINE = 0x1060
XDI_PACKET_COUNTER = 0x1020
XDI_STATUS_WORD = 0xE020

# MTi serial rates: 115200 bit/s is the factory default and carries MTData2 with these five
# quantities (about 60 bytes) at 100 Hz; 921600 is needed for 400 Hz and above.
BAUD_RATES = (115200, 230400, 460800, 921600)
SAMPLE_TIME_FINE_NS = 100_000  # one 10 kHz tick
_FLOAT_FORMATS = {0x0: ("f", 4), 0x3: ("d", 8)}  # XDI precision bits -> struct code, size


def xbus_checksum(body: bytes) -> int:
    """The checksum byte for ``body`` = BID..DATA (the bytes after the preamble)."""
    return (-sum(body)) & 0xFF


def split_packets(data: bytes) -> dict[int, bytes] | None:
    """MTData2 data -> {XDI: payload}; None if the packet sizes do not add up to the data length."""
    out: dict[int, bytes] = {}
    i = 0
    while i < len(data):
        if i + 3 > len(data):
            return None
        xdi, size = struct.unpack_from(">HB", data, i)
        if i + 3 + size > len(data):
            return None
        out[xdi] = data[i + 3:i + 3 + size]
        i += 3 + size
    return out


def _floats(packets: dict[int, bytes], base: int, count: int) -> tuple[float, ...] | None:
    for precision, (code, size) in _FLOAT_FORMATS.items():
        payload = packets.get(base | precision)
        if payload is not None:
            if len(payload) != count * size:
                raise ValueError(f"XDI {base | precision:#06x}: {len(payload)} bytes")
            return struct.unpack(f">{count}{code}", payload)
    return None


def _uint(packets: dict[int, bytes], xdi: int, size: int) -> int | None:
    payload = packets.get(xdi)
    if payload is None:
        return None
    if len(payload) != size:
        raise ValueError(f"XDI {xdi:#06x}: {len(payload)} bytes, expected {size}")
    return int.from_bytes(payload, "big")


class XsensParser(StreamParser):
    """Bytes from an MTi in, ``(raw Xbus frame, ImuRecord)`` out; see the module docstring."""

    def __init__(self, mounting: Mounting = Mounting()) -> None:
        super().__init__()
        self.mounting = mounting
        self.counter = CounterTracker(1 << 16)
        self.other_messages = 0  # good Xbus frames that are not MTData2 (acks, errors, wake-up)
        self.incomplete = 0  # MTData2 frames without both DeltaQ and DeltaV
        self.other_coordinates = 0  # ... because they came in NED/NWU (XDI bits 2-3): reconfigure

    def _records(self, frame: bytes) -> Iterator[tuple[bytes, ImuRecord]]:
        record = self._decode(frame)
        if record is not None:
            yield frame, record

    def _next_frame(self) -> bytes | None:
        """Cut the next checksum-valid frame off the buffer; None when more bytes are needed."""
        buf = self._buf
        while True:
            start = buf.find(bytes((PREAMBLE, BUS_ID)))
            if start < 0:
                keep = 1 if buf[-1:] == bytes((PREAMBLE,)) else 0
                self._skip(len(buf) - keep)
                return None
            self._skip(start)
            if len(buf) < 4:
                return None
            length, header = buf[3], 4
            if length == _EXT_LEN:
                if len(buf) < 6:
                    return None
                length, header = int.from_bytes(buf[4:6], "big"), 6
                if length > MAX_PAYLOAD:
                    self._bad(1)
                    continue
            total = header + length + 1
            if len(buf) < total:
                return None
            frame = bytes(buf[:total])
            if sum(frame[1:]) & 0xFF:
                self._bad(1)
                continue
            del buf[:total]
            return frame

    def _bad(self, n: int) -> None:
        self.stats.bad_frames += 1
        self._skip(n)

    def _decode(self, frame: bytes) -> ImuRecord | None:
        if frame[2] != MID_MTDATA2:
            self.stats.frames += 1
            self.other_messages += 1
            return None
        header = 6 if frame[3] == _EXT_LEN else 4
        packets = split_packets(frame[header:-1])
        try:
            if packets is None:
                raise ValueError("packet sizes do not add up")
            dq = _floats(packets, XDI_DELTA_Q, 4)
            dv = _floats(packets, XDI_DELTA_V, 3)
            fine = _uint(packets, XDI_SAMPLE_TIME_FINE, 4)
            counter = _uint(packets, XDI_PACKET_COUNTER, 2)
            status = _uint(packets, XDI_STATUS_WORD, 4)
        except ValueError:
            self.stats.bad_frames += 1
            return None
        self.stats.frames += 1
        if dq is None or dv is None:
            self.incomplete += 1
            if any((x & 0xC) and (x & 0xFFF0) in (XDI_DELTA_Q, XDI_DELTA_V) for x in packets):
                self.other_coordinates += 1
            return None
        missed = self.counter.update(counter) if counter is not None else 0
        return ImuRecord(
            source="xsens",
            dtheta=self.mounting.apply(quaternion_to_rotation_vector(*dq)),
            dvel=self.mounting.apply(dv),  # type: ignore[arg-type]
            counter=counter,
            time_ns=None if fine is None else fine * SAMPLE_TIME_FINE_NS,
            status=status or 0,
            missed=missed,
        )
