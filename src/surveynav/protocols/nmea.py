"""NMEA 0183 from a GNSS receiver: framing, sentence decoding (pynmeagps) and epoch assembly.

:class:`NmeaParser` is pure (bytes in, records out). ``feed(data)`` yields, in stream order:

* ``(raw_sentence, NmeaSentence)`` for every sentence with a good checksum that pynmeagps decodes,
  ``raw_sentence`` being its bytes from ``$`` to the line end (CR LF included);
* ``(b"", GnssFix)`` when an epoch closes: the sentences of one UTC time merged into one fix.
  Its raw bytes are ``b""`` because they were already yielded with the sentences; log those.

An epoch is the run of sentences carrying the same UTC time (GGA, RMC, GST, ZDA, GLL) plus the
sentences without time (GSA, VTG) that arrive while it is open. It closes when a sentence with a
different time arrives, when the configured ``end_sentence`` (e.g. ``"GST"``) arrives, or on
:meth:`NmeaParser.flush` (the driver calls it when the line has been idle). A fix is emitted only
if the epoch had a GGA with a position (GGA is the only sentence with the altitude) and a date is
known (from RMC or ZDA, or ``default_date``); otherwise the epoch is counted in ``epochs_dropped``.

Units and frames as in :mod:`surveynav.conventions`. Velocity: NMEA gives only horizontal speed and
course, so ``vel_ned = (vn, ve, 0.0)`` with ``sigma_vel_ned = (s, s, VERTICAL_VEL_SIGMA)``: down
velocity is reported as 0 with a sigma large enough that a filter learns nothing from it.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field
from typing import Iterator

from pynmeagps import NMEAReader

from ..types import FixQuality, GnssFix
from .base import StreamParser

GPS_EPOCH = _dt.datetime(1980, 1, 6, tzinfo=_dt.timezone.utc)
DEFAULT_LEAP_SECONDS = 18  # GPS - UTC since 2017-01-01 (IERS Bulletin C); configurable
KNOT = 1852.0 / 3600.0  # m/s per knot, exact by definition
# NMEA 0183 caps a sentence at 82 characters, but survey receivers send longer high-precision
# GGA/GST lines; 200 leaves room for those and still bounds the resync cost of a missing newline.
MAX_SENTENCE = 200
# No vertical velocity in NMEA: report 0 m/s with a sigma no vehicle's vertical speed reaches,
# so that a filter gives it no weight.
VERTICAL_VEL_SIGMA = 100.0  # m/s
# Doppler speed accuracy of a typical receiver, used as the horizontal sigma NMEA does not send.
DEFAULT_SPEED_SIGMA = 0.1  # m/s
_TIMED = frozenset({"GGA", "RMC", "GST", "ZDA", "GLL"})
_HALF_DAY = 43200.0  # s: a time-of-day step back larger than this is a midnight rollover
_DECODED_KINDS = 64  # sentence kinds remembered: a receiver sends a dozen talker/type pairs


def utc_to_gps(utc: _dt.datetime, leap_seconds: int = DEFAULT_LEAP_SECONDS) -> float:
    """GPS seconds since the GPS epoch for a UTC datetime (naive datetimes are taken as UTC)."""
    if utc.tzinfo is None:
        utc = utc.replace(tzinfo=_dt.timezone.utc)
    delta = utc - GPS_EPOCH
    # integer parts first: float64 of a timedelta's total_seconds() would round the microseconds
    return delta.days * 86400.0 + delta.seconds + leap_seconds + delta.microseconds * 1e-6


def gps_to_utc(t: float, leap_seconds: int = DEFAULT_LEAP_SECONDS) -> _dt.datetime:
    """UTC datetime (timezone-aware) of GPS seconds since the GPS epoch."""
    whole = math.floor(t)
    micros = round((t - whole) * 1e6)
    return GPS_EPOCH + _dt.timedelta(seconds=whole - leap_seconds, microseconds=micros)


def nmea_checksum(body: bytes) -> bytes:
    """The two hex digits of the XOR of ``body`` (the bytes between ``$`` and ``*``)."""
    value = 0
    for byte in body:
        value ^= byte
    return b"%02X" % value


@dataclass(frozen=True, slots=True)
class NmeaSentence:
    """One decoded sentence; ``message`` is the pynmeagps NMEAMessage (attributes by field name)."""

    talker: str  # "GP", "GN", "GL", "GA", "GB", "BD", ...
    msg_id: str  # "GGA", "RMC", ...
    message: object
    raw: bytes = b""  # the sentence as received, "$" to CR LF


@dataclass(slots=True)
class _Epoch:
    """What has been collected for one UTC time (mutable while the epoch is open)."""

    time: _dt.time | None = None
    date: _dt.date | None = None
    gga: object | None = None
    gga_latlon: tuple[float, float] | None = None  # deg, from the raw fields (see _latlon)
    rmc: object | None = None
    vtg: object | None = None
    gst: object | None = None
    gsa: list[object] = field(default_factory=list)
    timeless: set[tuple[str, str]] = field(default_factory=set)  # see _timeless_key


def _timeless_key(s: NmeaSentence) -> tuple[str, str]:
    """Identity of a sentence without time within one epoch: GSA repeats per GNSS system."""
    if s.msg_id == "GSA":  # one per system: told apart by talker (GP, GL) or NMEA 4.10 systemId
        return s.msg_id, f"{s.talker}{getattr(s.message, 'systemId', '')}"
    return s.msg_id, ""


# m, the ellipsoidal heights a land vehicle's fix can have (Dead Sea shore to high passes, with
# margin); beyond them (1e300, NaN from a broken receiver) the epoch is a bad frame, not a fix
_H_MIN_M, _H_MAX_M = -1000.0, 20000.0


def _latlon(raw: bytes) -> tuple[float, float] | None:
    """(lat, lon) in degrees from a GGA's own ddmm.mmmmmmm fields.

    pynmeagps rounds degrees to 10 decimals (11 um); a survey receiver's 7-8 decimals of a
    minute deserve the exact value, so the few characters are converted here."""
    fields = raw.split(b"*")[0].split(b",")
    if len(fields) < 6:
        return None
    try:
        lat = _dmm(fields[2], 2) * (-1.0 if fields[3] == b"S" else 1.0)
        lon = _dmm(fields[4], 3) * (-1.0 if fields[5] == b"W" else 1.0)
    except ValueError:
        return None
    if (fields[3] not in (b"N", b"S") or fields[5] not in (b"E", b"W") or abs(lat) > 90.0
            or abs(lon) > 180.0):
        return None
    return lat, lon


def _dmm(text: bytes, width: int) -> float:
    head, _, frac = text.partition(b".")
    if len(head) != width + 2 or not head.isdigit():
        raise ValueError(text)
    minutes = float(head[width:] + b"." + frac) if frac else float(head[width:])
    if minutes >= 60.0:
        raise ValueError(text)
    return int(head[:width]) + minutes / 60.0


def _num(msg: object, name: str) -> float | None:
    value = getattr(msg, name, None)
    if value is None or value == "":
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None  # "nan"/"inf" parse, but are not data


class NmeaParser(StreamParser):
    """Frames NMEA sentences, decodes them and assembles epochs into :class:`GnssFix` records."""

    def __init__(
        self,
        *,
        leap_seconds: int = DEFAULT_LEAP_SECONDS,
        end_sentence: str | None = None,
        default_date: _dt.date | None = None,
        speed_sigma: float = DEFAULT_SPEED_SIGMA,
    ) -> None:
        super().__init__()
        self.leap_seconds = leap_seconds
        self.end_sentence = end_sentence
        self.speed_sigma = speed_sigma
        self.epochs = 0  # fixes emitted
        self.epochs_dropped = 0  # epochs without GGA position or without a known date
        self.late_sentences = 0  # sentences for an epoch already closed by end_sentence
        self._date = default_date
        self._epoch: _Epoch | None = None
        self._closed_time: _dt.time | None = None
        self._last_tod: int | None = None  # time of day (s) of the last epoch, for rollover
        self._in_garbage = False
        # the last sentence of each kind and its decoding: pynmeagps is deterministic and its
        # messages immutable, so a repeated sentence (GSA changes only with the satellites in
        # use) is not decoded again; pynmeagps is most of a replay's NMEA time
        self._last_decoded: dict[bytes, tuple[bytes, object]] = {}

    # -- framing ---------------------------------------------------------------------------
    def _records(self, line: bytes) -> Iterator[tuple[bytes, object]]:
        """A good sentence, then any epoch it closes (see the module doc)."""
        sentence = self._decode(line)
        if sentence is not None:
            yield from self._assemble(line, sentence)

    def _next_frame(self) -> bytes | None:
        """Pop the next complete ``$...\\n`` candidate from the buffer, skipping garbage."""
        buf = self._buf
        while True:
            start = buf.find(b"$")
            if start < 0:
                self._skip(len(buf))
                return None
            self._skip(start)
            end = buf.find(b"\n", 1)
            nxt = buf.find(b"$", 1)
            if nxt < 0 or 0 <= end < nxt:
                break
            self._bad(nxt)  # truncated: a new sentence starts before this one ended
        if end < 0:
            if len(buf) > MAX_SENTENCE:
                self._bad(len(buf))
            return None
        line = bytes(buf[: end + 1])
        del buf[: end + 1]
        self._in_garbage = False
        return line

    def _skip(self, n: int) -> None:
        """Drop ``n`` leading bytes that are not a sentence; a run of garbage is one bad frame."""
        if n <= 0:
            return
        dropped = self._buf[:n]
        del self._buf[:n]
        self.stats.skipped_bytes += n
        if dropped.strip(b"\r\n\x00 ") and not self._in_garbage:
            self.stats.bad_frames += 1
            self._in_garbage = True

    def _bad(self, n: int) -> None:
        del self._buf[:n]
        self.stats.skipped_bytes += n
        self.stats.bad_frames += 1

    def _decode(self, line: bytes) -> NmeaSentence | None:
        """Check the checksum ourselves, then let pynmeagps decode the fields."""
        text = line.rstrip(b"\r\n")
        star = text.rfind(b"*")
        if star < 0 or len(text) - star != 3 or len(text) > MAX_SENTENCE:
            self.stats.bad_frames += 1
            return None
        if nmea_checksum(text[1:star]) != text[star + 1 :].upper():
            self.stats.bad_frames += 1
            return None
        kind = text[:6]  # "$GPGSA": one slot per talker and sentence type
        last = self._last_decoded.get(kind)
        if last is not None and last[0] == text:
            msg = last[1]  # the same sentence again: decoded already
        else:
            try:
                msg = NMEAReader.parse(text + b"\r\n", validate=0)
            except Exception:  # pynmeagps raises several unrelated types on malformed fields
                msg = None
            if len(self._last_decoded) >= _DECODED_KINDS:
                self._last_decoded.clear()  # a stream of ever new kinds: garbage with good sums
            self._last_decoded[kind] = (text, msg)
        ident = getattr(msg, "identity", "") or ""
        if msg is None or len(ident) < 3:
            self.stats.bad_frames += 1
            return None
        self.stats.frames += 1
        talker = getattr(msg, "talker", "") or ident[:2]
        return NmeaSentence(talker, getattr(msg, "msgID", ident[-3:]), msg, line)

    # -- epoch assembly ----------------------------------------------------------------------
    def _assemble(self, raw: bytes, s: NmeaSentence) -> Iterator[tuple[bytes, object]]:
        msg = s.message
        msg_time = getattr(msg, "time", None) if s.msg_id in _TIMED else None
        if not isinstance(msg_time, _dt.time):
            msg_time = None
        if msg_time is not None and msg_time == self._closed_time:
            self.late_sentences += 1
            yield raw, s
            return
        ep = self._epoch
        if ep is not None and self._starts_new(ep, s, msg_time):
            fix = self._close()
            if fix is not None:
                yield b"", fix
        if self._epoch is None:
            self._epoch = _Epoch()
        if msg_time is not None:
            self._epoch.time = msg_time
            self._closed_time = None
        self._collect(s)
        yield raw, s
        if self.end_sentence is not None and s.msg_id == self.end_sentence:
            self._closed_time = self._epoch.time  # what still comes with this time is late
            fix = self._close()
            if fix is not None:
                yield b"", fix

    @staticmethod
    def _starts_new(ep: _Epoch, s: NmeaSentence, msg_time: _dt.time | None) -> bool:
        """A new UTC time, or a timeless sentence (VTG, GSA) the open epoch already has from the
        same talker/system: a receiver sends each once per epoch, so it belongs to the next."""
        if msg_time is not None:
            return ep.time not in (None, msg_time)
        return _timeless_key(s) in ep.timeless

    def _collect(self, s: NmeaSentence) -> None:
        ep, msg = self._epoch, s.message
        if s.msg_id not in _TIMED:
            ep.timeless.add(_timeless_key(s))
        if s.msg_id == "GGA":
            ep.gga, ep.gga_latlon = msg, _latlon(s.raw)
        elif s.msg_id == "RMC":
            ep.rmc = msg
            ep.date = self._date_of(msg, "date")
        elif s.msg_id == "ZDA":
            ep.date = self._zda_date(msg) or ep.date
        elif s.msg_id == "VTG":
            ep.vtg = msg
        elif s.msg_id == "GST":
            ep.gst = msg
        elif s.msg_id == "GSA":
            ep.gsa.append(msg)

    def _date_of(self, msg: object, name: str) -> _dt.date | None:
        value = getattr(msg, name, None)
        return value if isinstance(value, _dt.date) else None

    def _zda_date(self, msg: object) -> _dt.date | None:
        try:
            return _dt.date(int(msg.year), int(msg.month), int(msg.day))
        except (AttributeError, TypeError, ValueError):
            return None

    def flush(self) -> Iterator[tuple[bytes, object]]:
        """Close the open epoch now (the line went idle); yields its fix if it makes one."""
        fix = self._close()
        if fix is not None:
            yield b"", fix

    def _close(self) -> GnssFix | None:
        ep, self._epoch = self._epoch, None
        if ep is None:
            return None
        fix = self._fix_of(ep)
        if fix is None:
            self.epochs_dropped += 1
        else:
            self.epochs += 1
        return fix

    def _epoch_date(self, ep: _Epoch) -> _dt.date | None:
        """The epoch's own date, else the last known one rolled over midnight if time went back."""
        if ep.date is not None:
            self._date = ep.date
            return ep.date
        if self._date is None or ep.time is None:
            return None
        tod = ep.time.hour * 3600 + ep.time.minute * 60 + ep.time.second
        if self._last_tod is not None and tod < self._last_tod - _HALF_DAY:
            self._date += _dt.timedelta(days=1)
        return self._date

    def _fix_of(self, ep: _Epoch) -> GnssFix | None:
        gga, alt = ep.gga, _num(ep.gga, "alt")
        date = self._epoch_date(ep)
        if ep.time is not None:
            self._last_tod = ep.time.hour * 3600 + ep.time.minute * 60 + ep.time.second
        if ep.gga_latlon is None or None in (alt, date, ep.time):
            return None
        lat, lon = ep.gga_latlon
        utc = _dt.datetime.combine(date, ep.time).replace(tzinfo=_dt.timezone.utc)
        sep = _num(gga, "sep") or 0.0
        if not _H_MIN_M < alt + sep < _H_MAX_M:  # NaN fails too
            self.stats.bad_frames += 1  # a checksummed but impossible height: not a fix
            return None
        station = _num(gga, "diffStation")
        vel, sigma_vel = self._velocity(ep)
        pdop, hdop, vdop = self._dops(ep)
        return GnssFix(
            t=utc_to_gps(utc, self.leap_seconds),
            lat=math.radians(lat),
            lon=math.radians(lon),
            h=alt + sep,
            quality=self._quality(gga),
            sigma_ned=self._sigma(ep.gst),
            vel_ned=vel,
            sigma_vel_ned=sigma_vel,
            num_sats=None if _num(gga, "numSV") is None else int(_num(gga, "numSV")),
            pdop=pdop,
            hdop=hdop if hdop is not None else _num(gga, "HDOP"),
            vdop=vdop,
            correction_age=_num(gga, "diffAge"),
            station_id=None if station is None else int(station),
            alt_msl=alt,
            utc=utc,
        )

    @staticmethod
    def _quality(gga: object) -> FixQuality:
        try:
            return FixQuality(int(gga.quality))
        except (AttributeError, TypeError, ValueError):
            return FixQuality.INVALID

    @staticmethod
    def _sigma(gst: object | None) -> tuple[float, float, float] | None:
        values = tuple(_num(gst, n) for n in ("stdLat", "stdLong", "stdAlt")) if gst else ()
        return values if values and None not in values else None

    def _velocity(self, ep: _Epoch):
        """Horizontal velocity from VTG (km/h has the finer resolution) else RMC (knots)."""
        speed = course = None
        if ep.vtg is not None:
            sogk, sogn = _num(ep.vtg, "sogk"), _num(ep.vtg, "sogn")
            speed = sogk / 3.6 if sogk is not None else (None if sogn is None else sogn * KNOT)
            course = _num(ep.vtg, "cogt")
        if speed is None and ep.rmc is not None and getattr(ep.rmc, "status", "") == "A":
            spd = _num(ep.rmc, "spd")
            speed, course = (None if spd is None else spd * KNOT), _num(ep.rmc, "cog")
        if speed is None or (course is None and speed > 0.0):
            return None, None
        c = math.radians(course or 0.0)
        vel = (speed * math.cos(c), speed * math.sin(c), 0.0)
        return vel, (self.speed_sigma, self.speed_sigma, VERTICAL_VEL_SIGMA)

    @staticmethod
    def _dops(ep: _Epoch) -> tuple[float | None, float | None, float | None]:
        """DOPs from the epoch's GSA sentences (one per constellation; they repeat the same DOPs)."""
        best: tuple[float | None, float | None, float | None] = (None, None, None)
        for gsa in ep.gsa:
            dops = (_num(gsa, "PDOP"), _num(gsa, "HDOP"), _num(gsa, "VDOP"))
            if dops[0] is not None:
                best = dops
        return best


def decode_json(record: object) -> dict:
    """The JSON object ``surveynav decode nmea`` prints for a record yielded by :class:`NmeaParser`."""
    if isinstance(record, NmeaSentence):
        return {"type": "nmea_sentence", "talker": record.talker, "msg_id": record.msg_id}
    fix: GnssFix = record
    out = {
        "type": "gnss_fix",
        "utc": fix.utc.isoformat().replace("+00:00", "Z") if fix.utc else None,
        "t_gps": round(fix.t, 6),
        "lat": round(math.degrees(fix.lat), 10),
        "lon": round(math.degrees(fix.lon), 10),
        "h": round(fix.h, 4),
        "alt_msl": fix.alt_msl,
        "fix_quality": int(fix.quality),
        "num_sats": fix.num_sats,
    }
    optional = {
        "pdop": fix.pdop, "hdop": fix.hdop, "vdop": fix.vdop,
        "correction_age": fix.correction_age, "station_id": fix.station_id,
        "sigma_ned": list(fix.sigma_ned) if fix.sigma_ned else None,
        "vel_ned": [round(v, 4) for v in fix.vel_ned] if fix.vel_ned else None,
    }
    out.update({k: v for k, v in optional.items() if v is not None})
    return out
