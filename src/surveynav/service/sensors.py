"""Per-sensor decoding shared by the live daemon and the replay of its log.

A :class:`Channel` owns one sensor's parser. ``parse(raw)`` feeds the bytes of one read and
returns the decoded records that become engine samples; ``flush()`` closes what the line's
going idle completes (an NMEA epoch); ``sample(record, t)`` builds the engine's record at GPS
time ``t``. The live daemon adds a GPS stamp to every record (:class:`Stamping`) and logs
``(bytes, stamps)``; the replay feeds the logged bytes to a fresh channel built from the same
settings and pairs the records with the logged stamps. Same parser, same bytes, same order:
the same samples.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import enum
from dataclasses import dataclass
from typing import Callable

from ..protocols.base import ParserStats
from ..protocols.ch10_1553 import Ch10Time, Ch10UdpParser, load_ins_map
from ..protocols.ch10_batch import DatagramBatch
from ..protocols.imu_frames import ImuRecord, Mounting
from ..protocols.kvh import STATUS_ALL_VALID as KVH_ALL_VALID
from ..protocols.nmea import NmeaParser
from ..settings import ImuProtocol, ImuSettings, GnssSettings
from ..timesync.stamper import (ArrivalStamper, DeviceStamper, Stamp, TickCounter,
                                sample_clock_config)
from ..timesync.clock import ClockModel, SyncState
from ..errors import SyncError
from ..types import GnssFix, ImuSample, WheelTicks, new_imu_sample


class Kind(enum.Enum):
    IMU = "imu"
    GNSS = "gnss"
    WHEEL = "wheel"


@dataclass(frozen=True, slots=True)
class Sample:
    """A decoded, stamped record on its way to the engine."""

    sensor: str
    kind: Kind
    t: float  # GPS s
    record: ImuSample | GnssFix | WheelTicks


class Channel:
    """One sensor's parser plus the record -> engine-sample step."""

    kind: Kind
    name: str
    stats: ParserStats

    def parse(self, raw: bytes) -> list:
        raise NotImplementedError

    def flush(self) -> list:
        return []

    def usable(self, record) -> bool:
        """False for a record its sensor flagged invalid: logged (flag INVALID), not fed."""
        return True

    def sample(self, record, t: float) -> Sample:
        raise NotImplementedError

    def engine_record(self, record, t: float):
        """``sample(record, t).record`` (a channel may build it without the Sample)."""
        return self.sample(record, t).record

    def replay(self, reads: list[tuple[bool, bytes, tuple]]) -> tuple[list, list[int], int]:
        """The engine records a log's reads of this sensor make, the index in ``reads`` of the
        read each came from (to interleave channels in log order), and how many reads mismatched.

        ``reads`` are ``(idle_flush, raw, stamps)`` in log order, ``stamps`` the logged
        ``(t, flag)`` per record the live parser made of ``raw``: each record with flag 0
        (:class:`~.rawlog.RawFlag` NONE, fed to the engine live) becomes ``engine_record(record,
        t)``. A read whose record count differs from its stamps counts as a mismatch
        (its records and stamps are paired up to the shorter). Subclasses may do this faster;
        the result is the same as feeding the reads one by one.
        """
        out: list = []
        origin: list[int] = []
        mismatches = 0
        marks = getattr(self, "time_marks", None)
        parse, flush, engine_record = self.parse, self.flush, self.engine_record
        for k, (idle_flush, raw, stamps) in enumerate(reads):
            records = flush() if idle_flush else parse(raw)
            if marks:
                marks.clear()  # the clock was fitted live; its result is in the stamps
            if len(records) != len(stamps):
                mismatches += 1
            for record, (t, flag) in zip(records, stamps):
                if not flag:
                    out.append(engine_record(record, t))
                    origin.append(k)
        return out, origin, mismatches


class ImuChannel(Channel):
    kind = Kind.IMU

    def __init__(self, settings: ImuSettings, name: str = "imu") -> None:
        self.name = name
        self.settings = settings
        self.parser = _imu_parser(settings)
        self.stats = self.parser.stats
        self.time_marks: list = []  # Ch10Time: the bridge's counter latched at whole GPS seconds

    def parse(self, raw: bytes) -> list[ImuRecord]:
        """The IMU records of ``raw``; the bridge's time packets are kept in :attr:`time_marks`."""
        out = []
        for _, rec in self.parser.feed_all(raw):
            if isinstance(rec, ImuRecord):
                out.append(rec)
            elif isinstance(rec, Ch10Time):
                self.time_marks.append(rec)
        return out

    def usable(self, record: ImuRecord) -> bool:
        """A KVH 1750 sample with a gyro or accelerometer valid bit off carries no measurement
        on that axis: not fed (the engine bridges the gap from the next sample)."""
        return not (record.source == "kvh" and record.status is not None
                    and record.status & KVH_ALL_VALID != KVH_ALL_VALID)

    def sample(self, record: ImuRecord, t: float) -> Sample:
        return Sample(self.name, Kind.IMU, t, ImuSample(t, record.dtheta, record.dvel, record.counter))

    def replay(self, reads: list[tuple[bool, bytes, tuple]]) -> tuple[list[ImuSample], list[int], int]:
        """:meth:`Channel.replay`; a bridge's regular datagrams are decoded column-wise
        (:mod:`surveynav.protocols.ch10_batch`), the rest one by one, in order."""
        if not isinstance(self.parser, Ch10UdpParser):
            return super().replay(reads)
        batch = DatagramBatch(self.parser, [b"" if flush else raw for flush, raw, _ in reads])
        # where a run of batch-decodable reads ends: list.index finds the next False at C speed
        plain = [reg and not flush for reg, (flush, _, _) in zip(batch.regular, reads)]
        plain.append(False)
        buffered = self.parser.packets.has_partial_packet
        out: list[ImuSample] = []
        origin: list[int] = []
        mismatches, i, n = 0, 0, len(reads)
        while i < n:
            j = i if buffered() else plain.index(False, i)
            if j == i:  # not regular, or the parser holds part of a packet: the usual way
                got, _, bad = super().replay(reads[i:i + 1])
                out += got
                origin += [i] * len(got)
                mismatches += bad
                i += 1
                continue
            for k, (dtheta, dvel, counter) in enumerate(batch.decode(i, j), i):
                stamps = reads[k][2]
                if len(stamps) != 1:
                    mismatches += 1
                if stamps and not stamps[0][1]:
                    out.append(new_imu_sample(stamps[0][0], dtheta, dvel, counter))
                    origin.append(k)
            i = j
        return out, origin, mismatches

    @property
    def missed(self) -> int:
        tracker = getattr(getattr(self.parser, "packets", self.parser), "counter", None)
        return getattr(tracker, "missed_total", 0)


def _imu_parser(s: ImuSettings):
    mounting = Mounting.from_euler_deg(*s.mounting_rpy_deg) if s.mounting_rpy_deg else None
    if s.protocol is ImuProtocol.CH10:
        ins_map = load_ins_map(str(s.message_map))
        if mounting is not None:
            ins_map = dataclasses.replace(ins_map, mounting=mounting)
        # Day-of-year time packets (IRIG-B) carry no year: the host's date supplies it (the
        # nearest year to it, so a daemon running over New Year dates both sides right).
        return Ch10UdpParser(ins_map, near=_dt.datetime.now(_dt.timezone.utc).date())
    if s.protocol is ImuProtocol.XSENS:
        from ..protocols.xsens import XsensParser

        return XsensParser(mounting or Mounting())
    from ..protocols.kvh import RAD_PER_DEG, STANDARD_GRAVITY, KvhParser

    return KvhParser(mounting or Mounting(),
                     gyro_scale=RAD_PER_DEG if s.gyro_units == "deg" else 1.0,
                     accel_scale=STANDARD_GRAVITY if s.accel_units == "g" else 1.0)


class GnssChannel(Channel):
    """NMEA in; only the assembled fixes become samples (sentences are just logged bytes)."""

    kind = Kind.GNSS

    def __init__(self, settings: GnssSettings, name: str = "gnss") -> None:
        self.name = name
        self.parser = NmeaParser(leap_seconds=settings.leap_seconds,
                                 end_sentence=settings.end_sentence)
        self.stats = self.parser.stats
        self.last_gga: bytes | None = None  # for the NTRIP GGA upload

    def parse(self, raw: bytes) -> list[GnssFix]:
        out = []
        for frame, rec in self.parser.feed(raw):
            if isinstance(rec, GnssFix):
                out.append(rec)
            elif frame[3:6] == b"GGA":
                self.last_gga = frame
        return out

    def flush(self) -> list[GnssFix]:
        return [rec for _, rec in self.parser.flush() if isinstance(rec, GnssFix)]

    def sample(self, record: GnssFix, t: float) -> Sample:
        fix = record if record.t == t else dataclasses.replace(record, t=t)
        return Sample(self.name, Kind.GNSS, t, fix)


# -- live stamping ---------------------------------------------------------------------------
class Stamping:
    """GPS time of a live record, by the best clock available:

    1. the device's own time tag fitted to GPS by the PPS it latches (a 1553 bridge's time
       packets: the paper's 1 MHz time tag synchronized to the receiver's 1PPS);
    2. the device's time tag fitted to host arrival times, chained through the host clock;
    3. host arrival minus the configured latency (no clock of its own).

    Returns None while the clocks cannot map yet (UNLOCKED): the record is logged, not fed.
    """

    def __init__(self, kind: Kind, host: ClockModel, rate_hz: float, latency_s: float,
                 leap_seconds: int = 18) -> None:
        self.kind = kind
        self.host = host
        self.leap_seconds = leap_seconds
        latency_ns = round(latency_s * 1e9)
        self.arrival = ArrivalStamper(host, latency_ns)
        self.device = DeviceStamper(ClockModel(sample_clock_config(rate_hz), name=kind.value),
                                    host, latency_ns)
        self.latched = DeviceStamper(ClockModel(name=f"{kind.value}-pps"))
        self.state = SyncState.UNLOCKED
        # KVH frames carry only a 7-bit sequence counter: with the nominal period it is the
        # device clock, its wraps (every 128 frames) counted from host time (_sequence_ticks);
        # Xsens SampleTimeFine (10 kHz) wraps after 4.97 days of uptime and is unwrapped here
        self.period_ns = round(1e9 / rate_hz)
        self.sequence = TickCounter(7, self.period_ns)
        self._sequence_due_ns: int | None = None
        self.fine = TickCounter(32, 100_000)

    def observe_time_mark(self, mark: Ch10Time) -> None:
        """The device latched a whole GPS second at ``mark.rtc_ns``."""
        gps_second = mark.gps_ns(self.leap_seconds) // 1_000_000_000
        self.latched.observe_pps(mark.rtc_ns, gps_second)

    def stamp(self, record, arrival_ns: int, behind: int = 0) -> float | None:
        """GPS s of ``record``, which arrived at host ``arrival_ns`` in a read with ``behind``
        more records after it; None while the clocks cannot map it."""
        if isinstance(record, GnssFix):
            return record.t
        last_in_read = behind == 0  # a read's earlier records waited for it: not their arrival
        ticks = getattr(record, "time_ns", None)
        if ticks is None and getattr(record, "source", None) == "kvh":
            ticks = self._sequence_ticks(record.counter, arrival_ns, behind)
        elif ticks is not None and getattr(record, "source", None) == "xsens":
            ticks = self.fine.unwrap(ticks // 100_000)
        try:
            if ticks is not None and self.latched.device.state is not SyncState.UNLOCKED:
                st = self.latched.stamp(ticks)
                self.state = st.state
                return st.t
            if ticks is not None:
                if last_in_read:
                    self.device.observe_arrival(ticks, arrival_ns)
                if self.host.state is SyncState.UNLOCKED:
                    return None
                st: Stamp = self.device.stamp(ticks)
            else:
                if self.host.state is SyncState.UNLOCKED:
                    return None
                st = self.arrival.stamp(arrival_ns)
        except SyncError:  # a model restarting (UNLOCKED for a moment): not stampable now
            return None
        self.state = st.state
        return st.t

    def _sequence_ticks(self, counter: int, arrival_ns: int, behind: int) -> int:
        """Device ns of a KVH frame's sequence ``counter``, its wraps (every 128 frames, 1.28 s
        at 100 Hz) counted from the host time since the previous frame.

        A frame's host time is its arrival less one period per frame behind it in the read:
        a read's last frame came in within about a period of being sent, and each frame was
        sampled a period before the next. Frames that waited out a stall of any length in one
        read are then a period apart, as their counter says; a frame after a dropout is the
        dropout's length after the previous one, which holds the wraps the counter cannot
        show. (A stall's frames split over several reads make the first read's frames late by
        what is still queued; over 0.96 s of that counts a wrap too many: TickCounter.unwrap.)
        """
        due = int(arrival_ns) - behind * self.period_ns
        elapsed = None if self._sequence_due_ns is None else due - self._sequence_due_ns
        self._sequence_due_ns = due
        return self.sequence.unwrap(counter, elapsed)


ChannelFactory = Callable[[], Channel]
