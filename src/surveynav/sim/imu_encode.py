"""ImuSample -> the bytes a real IMU or 1553 bridge would send (for the stand-ins and the tests).

The inverse of :mod:`surveynav.protocols.xsens`, :mod:`.kvh` and :mod:`.ch10_1553`: the samples'
body-frame increments are rotated back into the sensor frame with the transpose of the mounting.
"""

from __future__ import annotations

import calendar
import datetime as _dt
import struct
from typing import Iterable, Sequence

from ..protocols import ch10_1553 as c10
from ..protocols import xsens
from ..protocols.crc import crc32_mpeg2, sum16_le
from ..protocols.imu_frames import Mounting, rotation_vector_to_quaternion
from ..protocols.kvh import HEADER as KVH_HEADER
from ..protocols.kvh import SEQUENCE_MODULUS
from ..types import ImuSample, Vec3


def to_sensor(mounting: Mounting, vec_b: Vec3) -> Vec3:
    m = mounting.mat_bs
    return tuple(m[0][i] * vec_b[0] + m[1][i] * vec_b[1] + m[2][i] * vec_b[2]
                 for i in range(3))  # type: ignore[return-value]


def xbus_frame(mid: int, data: bytes) -> bytes:
    length = bytes((len(data),)) if len(data) < 0xFF else b"\xff" + len(data).to_bytes(2, "big")
    body = bytes((xsens.BUS_ID, mid)) + length + data
    return bytes((xsens.PREAMBLE,)) + body + bytes((xsens.xbus_checksum(body),))


def xsens_mtdata2(sample: ImuSample, counter: int, sample_time_fine: int, *,
                  mounting: Mounting = Mounting(), status: int = 0) -> bytes:
    """One MTData2 frame with PacketCounter, SampleTimeFine, DeltaQ, DeltaV and StatusWord."""
    q = rotation_vector_to_quaternion(to_sensor(mounting, sample.dtheta))
    packets = [
        (xsens.XDI_PACKET_COUNTER, struct.pack(">H", counter & 0xFFFF)),
        (xsens.XDI_SAMPLE_TIME_FINE, struct.pack(">I", sample_time_fine & 0xFFFFFFFF)),
        (xsens.XDI_DELTA_Q, struct.pack(">4f", *q)),
        (xsens.XDI_DELTA_V, struct.pack(">3f", *to_sensor(mounting, sample.dvel))),
        (xsens.XDI_STATUS_WORD, struct.pack(">I", status)),
    ]
    data = b"".join(struct.pack(">HB", xdi, len(p)) + p for xdi, p in packets)
    return xbus_frame(xsens.MID_MTDATA2, data)


def xsens_stream(samples: Iterable[ImuSample], *, mounting: Mounting = Mounting(),
                 rate_hz: float = 100.0) -> bytes:
    """A byte stream of MTData2 frames, counters from 0, SampleTimeFine at ``rate_hz`` steps."""
    ticks = round(1e9 / rate_hz / xsens.SAMPLE_TIME_FINE_NS)
    return b"".join(xsens_mtdata2(s, i, i * ticks, mounting=mounting)
                    for i, s in enumerate(samples))


# A UART sends 10 bits per byte at 8N1 (start bit, 8 data bits, stop bit).
BITS_PER_BYTE_8N1 = 10


def wire_time_s(n_bytes: int, baud: int) -> float:
    """Seconds a frame of ``n_bytes`` takes on a serial line at ``baud`` bit/s, 8N1."""
    return n_bytes * BITS_PER_BYTE_8N1 / baud


def serial_schedule(samples: Sequence[ImuSample], kind: str, *,
                    mounting: Mounting = Mounting(), baud: int | None = None,
                    sample_time_fine0: int = 0) -> list[tuple[float, bytes]]:
    """``[(t_rel_s, frame), ...]`` for :class:`~surveynav.sim.standin_serial.PtyStandin`:
    one Xsens (``kind="xsens"``) or KVH (``"kvh"``) frame per sample.

    A frame is due at its sample's time relative to the first sample; with ``baud`` it is due
    when its last byte would have crossed a line at that rate (the sensor starts sending at the
    sample's instant), which is when a driver can first decode it: a pty delivers the whole
    frame at once, so this is how the stand-in shows the daemon a real port's latency
    (``[imu] latency_s``). Xsens SampleTimeFine starts at ``sample_time_fine0`` (an MTi counts
    from power-on) and wraps at 2**32 as the sensor's does.
    """
    if not samples:
        return []
    t0 = samples[0].t
    fine = xsens.SAMPLE_TIME_FINE_NS / 1e9
    if kind == "xsens":
        frames = [xsens_mtdata2(s, i, sample_time_fine0 + round((s.t - t0) / fine),
                                mounting=mounting) for i, s in enumerate(samples)]
    elif kind == "kvh":
        frames = [kvh_frame(s, i, mounting=mounting) for i, s in enumerate(samples)]
    else:
        raise ValueError(f"serial_schedule: kind {kind!r}, expected 'xsens' or 'kvh'")
    return [(s.t - t0 + (wire_time_s(len(f), baud) if baud else 0.0), f)
            for s, f in zip(samples, frames)]


def kvh_frame(sample: ImuSample, sequence: int, *, mounting: Mounting = Mounting(),
              status: int = 0x77, temperature: int = 25) -> bytes:
    body = KVH_HEADER + struct.pack(">6fBBh", *to_sensor(mounting, sample.dtheta),
                                    *to_sensor(mounting, sample.dvel), status,
                                    sequence % SEQUENCE_MODULUS, temperature)
    return body + crc32_mpeg2(body).to_bytes(4, "big")


def kvh_stream(samples: Iterable[ImuSample], *, mounting: Mounting = Mounting()) -> bytes:
    return b"".join(kvh_frame(s, i, mounting=mounting) for i, s in enumerate(samples))


# The INS answers the bus controller within microseconds; the messages of one minor frame are
# stamped this many RTC ticks (10 MHz: 20 us) apart.
MESSAGE_SPACING_TICKS = 200


def ch10_messages(sample: ImuSample, counter: int, imu_map: "c10.InsMap", ipts_ticks: int, *,
                  mounting: Mounting = Mounting(), status: int = 0,
                  spacing_ticks: int = MESSAGE_SPACING_TICKS) -> list[c10.BusMessage]:
    """The 1553 transmit messages the INS would answer with for one sample, per ``imu_map``.

    The last message (the one that completes a record) is stamped ``ipts_ticks``, the earlier
    ones ``spacing_ticks`` apart before it.
    """
    values = dict(zip(("dtheta_x", "dtheta_y", "dtheta_z"), to_sensor(mounting, sample.dtheta)))
    values |= dict(zip(("dvel_x", "dvel_y", "dvel_z"), to_sensor(mounting, sample.dvel)))
    values |= {"status": status, "counter": counter}
    last = len(imu_map.messages) - 1
    return [c10.BusMessage(ipts=ipts_ticks - spacing_ticks * (last - k), block_status=0,
                           gap_times=0, words=encode_message(message, values))
            for k, message in enumerate(imu_map.messages)]


# -- IRIG 106 Chapter 10 packets (layout: surveynav.protocols.ch10_1553) --------------------
def encode_header(h: c10.PacketHeader) -> bytes:
    head = c10.HEADER_STRUCT.pack(0xEB25, h.channel_id, h.packet_length, h.data_length, h.version,
                                  h.sequence & 0xFF, h.flags, h.data_type,
                                  (h.rtc & c10.RTC_MASK).to_bytes(6, "little"), 0)
    return head[:22] + sum16_le(head[:22]).to_bytes(2, "little")


def encode_packet(messages: list[c10.BusMessage], *, channel_id: int, sequence: int, rtc: int) -> bytes:
    """A whole 1553 F1 packet (no secondary header, no data checksum); time tag bits 0."""
    body = bytearray(struct.pack("<I", len(messages) & 0xFFFFFF))
    for m in messages:
        words = struct.pack(f"<{len(m.words)}H", *m.words)
        body += c10.MESSAGE_HEADER.pack(m.ipts & c10.RTC_MASK, m.block_status, m.gap_times,
                                        len(words)) + words
    data_length = len(body)
    body += bytes(-len(body) % 4)
    h = c10.PacketHeader(channel_id, c10.HEADER_LEN + len(body), data_length, sequence, 0,
                         c10.DATA_TYPE_1553_F1, rtc)
    return encode_header(h) + bytes(body)


def _bcd_word(*digits: int) -> int:
    return sum(d << (4 * i) for i, d in enumerate(digits))


def encode_time_packet(t: _dt.datetime, rtc: int, *, channel_id: int = 0, sequence: int = 0,
                       time_format: int = c10.TIME_FORMAT_GPS, source: int = 1) -> bytes:
    """A Time Data Format 1 packet in month/year format: ``t`` latched at RTC ``rtc``."""
    ms = t.microsecond // 1000
    csdw = 0x200 | (0x100 if calendar.isleap(t.year) else 0) | (time_format << 4) | source
    words = (_bcd_word(ms // 10 % 10, ms // 100, t.second % 10, t.second // 10),
             _bcd_word(t.minute % 10, t.minute // 10, t.hour % 10, t.hour // 10),
             _bcd_word(t.day % 10, t.day // 10, t.month % 10, t.month // 10),
             _bcd_word(t.year % 10, t.year // 10 % 10, t.year // 100 % 10, t.year // 1000))
    body = struct.pack("<I4H", csdw, *words)
    h = c10.PacketHeader(channel_id, c10.HEADER_LEN + len(body), len(body), sequence, 0,
                         c10.DATA_TYPE_TIME_F1, rtc)
    return encode_header(h) + body


def encode_udp(packets: bytes, sequence: int) -> bytes:
    """A transfer-format-1 datagram holding whole packets."""
    return c10.UDP_HEADER.pack(((sequence & 0xFFFFFF) << 8) | c10.UDP_VERSION) + packets


def encode_message(message: c10.MessageMap, values: dict[str, float | int],
                   status_word: int | None = None) -> tuple[int, ...]:
    """The words of a transmit message (command, status, data) carrying ``values``."""
    data = [0] * message.word_count
    for f in message.fields:
        data[f.word:f.word + f.words] = f.encode(values.get(f.quantity.value, 0))
    wc = message.word_count % 32  # a word count of 32 is sent as 0
    cmd = (message.rt_address << 11) | (int(message.transmit) << 10) | (message.subaddress << 5) | wc
    status = (message.rt_address << 11) if status_word is None else status_word
    return (cmd, status, *data) if message.transmit else (cmd, *data, status)
