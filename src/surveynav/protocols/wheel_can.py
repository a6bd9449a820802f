"""Wheel data from CAN frames, decoded through a DBC (cantools): pulse counters or wheel speeds.

Two kinds of source, configured by message and signal names so that any DBC works:

* ``PULSES``: wrapping pulse counters (8-32 bits: the surveynav encoder's 16-bit ``PulseCount`` in
  ``drivers/wheel-encoder.dbc``, VW-style 10-bit counters per wheel) -> :class:`WheelTicks`,
  unwrapped and signed (reversing counts down). With several counter signals (say both rear
  wheels) the pulses of each are unwrapped separately and the cumulative count is their mean.
  ``CounterMode.UP_WITH_DIRECTION``: the counter only goes up and a direction signal gives the
  sign (the usual encoder and brake-controller layout); ``CounterMode.UP_DOWN``: the counter itself
  counts down when reversing.
* ``SPEEDS``: wheel speed signals in the DBC's unit (km/h, m/s or mph) -> :class:`OdometerSpeed`
  in m/s, the mean of the configured wheels, negative when the direction signal says reverse.

A rolling counter signal, when configured, finds repeated frames (same value: ignored) and
dropped ones (a jump: counted; the pulse count stays right because the counters are cumulative,
except with ``UP_WITH_DIRECTION`` when the lost frame was the last one before a reversal: its pulses
are then given the new direction, which the layout cannot avoid).
A status signal marks faulted frames: counted and not emitted.

The parser is pure: it takes ``(arbitration id, payload, time stamp)`` and yields
``(raw, record)`` where raw is the SocketCAN ``struct can_frame`` (16 bytes), the form the raw log
keeps. :meth:`WheelCanParser.feed` also takes a byte stream of such frames. The record's ``t`` is
the capture time stamp (s, the bus's clock); the driver maps it to GPS time.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, field
from typing import Iterator

from ..errors import ConfigError
from ..types import OdometerSpeed, WheelTicks, new_wheel_ticks
from .base import ParserStats

CAN_FRAME = struct.Struct("=IB3x8s")  # struct can_frame: id (+flags), dlc, pad, data[8]
CAN_EFF_FLAG = 0x80000000  # extended (29-bit) id
CAN_EFF_MASK = 0x1FFFFFFF
SPEED_UNITS = {"km/h": 1.0 / 3.6, "kph": 1.0 / 3.6, "m/s": 1.0, "mph": 0.44704}


class Kind(enum.Enum):
    PULSES = "pulses"
    SPEEDS = "speeds"


class CounterMode(enum.Enum):
    UP_WITH_DIRECTION = "up_with_direction"
    UP_DOWN = "up_down"


@dataclass(frozen=True, slots=True)
class WheelCanConfig:
    message: str  # DBC message name
    signals: tuple[str, ...]  # pulse counters or wheel speeds, averaged
    kind: Kind = Kind.PULSES
    counter_mode: CounterMode = CounterMode.UP_WITH_DIRECTION
    direction: str | None = None  # direction signal name
    reverse_values: tuple[int, ...] = (1,)  # raw direction values that mean reverse
    rolling_counter: str | None = None
    status: str | None = None
    fault_values: tuple[int, ...] = (1,)  # raw status values that mean a fault


def pack_can_frame(can_id: int, data: bytes, extended: bool = False) -> bytes:
    return CAN_FRAME.pack(can_id | (CAN_EFF_FLAG if extended else 0), len(data), bytes(data))


@dataclass(slots=True)
class WheelCanCounters:
    wraps: int = 0  # counter wrap-arounds seen (all wheels)
    direction_changes: int = 0
    dropped: int = 0  # frames missing according to the rolling counter
    repeated: int = 0  # frames repeated (same rolling counter), ignored
    faults: int = 0  # frames with the status signal at a fault value
    other_frames: int = 0  # frames of other ids
    last: dict[str, int] = field(default_factory=dict)


class WheelCanParser:
    """CAN frames of one DBC message -> WheelTicks or OdometerSpeed (see the module docstring)."""

    def __init__(self, db, config: WheelCanConfig, *, source: str = "<dbc>") -> None:
        try:
            self.message = db.get_message_by_name(config.message)
        except KeyError:
            raise ConfigError(source, "message", config.message, "no such message in the DBC") from None
        names = {s.name: s for s in self.message.signals}
        for key, name in (("signals", n) for n in config.signals):
            if name not in names:
                raise ConfigError(source, key, name, f"no such signal in {config.message}")
        # named by their config keys (config_from_toml), which is where a user fixes them
        for key, attr in (("direction_signal", "direction"),
                          ("rolling_counter_signal", "rolling_counter"), ("status_signal", "status")):
            name = getattr(config, attr)
            if name is not None and name not in names:
                raise ConfigError(source, key, name, f"no such signal in {config.message}")
        if not config.signals:
            raise ConfigError(source, "signals", [], "name at least one signal")
        self.config = config
        self.stats = ParserStats()
        self.counters = WheelCanCounters()
        self._bits = {n: names[n].length for n in config.signals}
        self._speed_scale = self._speed_scales(names, source) if config.kind is Kind.SPEEDS else {}
        self._rc_modulus = 1 << names[config.rolling_counter].length if config.rolling_counter else 0
        self._last_raw: dict[str, int] = {}
        self._total = 0  # sum over wheels of the signed unwrapped pulses
        self._last_rc: int | None = None
        self._reverse: bool | None = None
        self._buf = bytearray()

    def _speed_scales(self, names: dict, source: str) -> dict[str, float]:
        out = {}
        for n in self.config.signals:
            unit = (names[n].unit or "").strip()
            if unit not in SPEED_UNITS:
                raise ConfigError(source, "signals", n, f"unit {unit!r} is not one of {', '.join(SPEED_UNITS)}")
            out[n] = SPEED_UNITS[unit]
        return out

    @property
    def frame_id(self) -> int:
        return self.message.frame_id

    def feed(self, data: bytes, t: float = 0.0) -> Iterator[tuple[bytes, object]]:
        """A byte stream of 16-byte ``struct can_frame``; every frame is stamped ``t``."""
        for can_id, extended, payload in self._frames(data):
            record = self._record(can_id, payload, t, extended)
            if record is not None:
                yield pack_can_frame(can_id, payload, extended), record

    def records(self, data: bytes, t: float = 0.0) -> list[WheelTicks | OdometerSpeed]:
        """:meth:`feed`'s records without their frames re-packed (a log replay has the bytes)."""
        out = []
        for can_id, extended, payload in self._frames(data):
            record = self._record(can_id, payload, t, extended)
            if record is not None:
                out.append(record)
        return out

    def feed_frame(self, can_id: int, data: bytes, t: float,
                   extended: bool | None = None) -> Iterator[tuple[bytes, object]]:
        """One frame (``extended``: a 29-bit id; None: taken from the id's size)."""
        extended = can_id > 0x7FF if extended is None else extended
        record = self._record(can_id, data, t, extended)
        if record is not None:
            yield pack_can_frame(can_id, data, extended), record

    def _frames(self, data: bytes) -> list[tuple[int, bool, bytes]]:
        """``(arbitration id, extended, payload)`` of the complete frames buffered with ``data``;
        a length over 8 (CAN FD on a classic id, or garbage) is a bad frame."""
        buf = self._buf
        buf += data
        end = len(buf) - len(buf) % CAN_FRAME.size
        if not end:
            return []
        frames = CAN_FRAME.iter_unpack(bytes(buf[:end]))
        del buf[:end]
        out = []
        for can_id, dlc, payload in frames:
            if dlc > 8:
                self.stats.bytes += len(payload)
                self.stats.bad_frames += 1
                continue
            out.append((can_id & CAN_EFF_MASK, bool(can_id & CAN_EFF_FLAG), payload[:dlc]))
        return out

    def _record(self, can_id: int, data: bytes, t: float,
                extended: bool = False) -> WheelTicks | OdometerSpeed | None:
        """One frame's record, or None (another id or id format, a bad frame, a baseline, a
        fault). A classic frame carries at most 8 bytes: a longer one (CAN FD on the same id)
        is a bad frame, not the encoder's message."""
        self.stats.bytes += len(data)
        if can_id != self.message.frame_id or extended != bool(self.message.is_extended_frame):
            self.counters.other_frames += 1
            return None
        if len(data) > 8:
            self.stats.bad_frames += 1
            return None
        try:
            # decode_simple: what decode() calls for a message that is not a container
            raw_values = self.message.decode_simple(bytes(data), decode_choices=False, scaling=False)
            values = (self.message.decode_simple(bytes(data), decode_choices=False)
                      if self.config.kind is Kind.SPEEDS else raw_values)
        except Exception:  # cantools raises DecodeError, ValueError or struct.error on short payloads
            self.stats.bad_frames += 1
            return None
        self.stats.frames += 1
        return self._on_values(raw_values, values, t)

    def _on_values(self, raw: dict, values: dict, t: float) -> WheelTicks | OdometerSpeed | None:
        cfg = self.config
        if cfg.rolling_counter is not None and not self._rolling_ok(int(raw[cfg.rolling_counter])):
            return None
        reverse = self._direction(raw)
        if cfg.status is not None and int(raw[cfg.status]) in cfg.fault_values:
            self.counters.faults += 1
            if cfg.kind is Kind.PULSES:
                self._unwrap(raw, reverse)  # keep the baseline so the next good frame is right
            return None
        if cfg.kind is Kind.SPEEDS:
            speed = sum(float(values[n]) * self._speed_scale[n] for n in cfg.signals) / len(cfg.signals)
            return OdometerSpeed(t, -speed if reverse else speed)
        if not self._unwrap(raw, reverse):
            return None  # first frame: only a baseline
        n = len(cfg.signals)
        return new_wheel_ticks(t, (2 * self._total + n) // (2 * n))  # mean over wheels, rounded

    def _rolling_ok(self, rc: int) -> bool:
        last, self._last_rc = self._last_rc, rc
        if last is None:
            return True
        step = (rc - last) % self._rc_modulus
        if step == 0:
            self.counters.repeated += 1
            return False
        self.counters.dropped += step - 1
        return True

    def _direction(self, raw: dict) -> bool:
        if self.config.direction is None:
            return False
        reverse = int(raw[self.config.direction]) in self.config.reverse_values
        if self._reverse is not None and reverse != self._reverse:
            self.counters.direction_changes += 1
        self._reverse = reverse
        return reverse

    def _unwrap(self, raw: dict, reverse: bool) -> bool:
        """Add each wheel's pulses since the last frame to the total; False on the first frame."""
        had_baseline = bool(self._last_raw)
        for name in self.config.signals:
            value, modulus = int(raw[name]), 1 << self._bits[name]
            last = self._last_raw.get(name)
            self._last_raw[name] = value
            if last is None:
                continue
            delta = (value - last) % modulus
            if self.config.counter_mode is CounterMode.UP_DOWN:
                if delta >= modulus // 2:
                    delta -= modulus
                if (value < last) != (delta < 0):
                    self.counters.wraps += 1
            else:
                if value < last:
                    self.counters.wraps += 1
                delta = -delta if reverse else delta
            self._total += delta
        return had_baseline


def load_dbc(path: str):
    """A cantools database; an unreadable file is a ConfigError naming it."""
    import cantools

    try:
        return cantools.database.load_file(str(path))
    except (OSError, cantools.database.UnsupportedDatabaseFormatError, ValueError) as exc:
        raise ConfigError(str(path), "<file>", str(path), f"cannot read the DBC: {exc}") from None


def config_from_toml(section) -> tuple[str, WheelCanConfig]:
    """``(dbc path, config)`` from a TOML table (a :class:`surveynav.config.TomlSection`).

    Keys: ``dbc``, ``message``, ``kind`` ("pulses"/"speeds"), ``signals`` (list), ``counter_mode``,
    ``direction_signal``, ``reverse_values``, ``rolling_counter_signal``, ``status_signal``,
    ``fault_values``. The caller calls ``section.finish()``.
    """
    def ints(key: str, default: tuple[int, ...]) -> tuple[int, ...]:
        values = section.list(key, list(default))
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            raise section.error(key, values, "expected a list of integers")
        return tuple(values)

    signals = section.list("signals")
    if not signals or not all(isinstance(s, str) for s in signals):
        raise section.error("signals", signals, "expected a list of signal names")
    config = WheelCanConfig(
        message=section.str("message"),
        signals=tuple(signals),
        kind=Kind(section.str("kind", "pulses", choices=tuple(k.value for k in Kind))),
        counter_mode=CounterMode(section.str("counter_mode", CounterMode.UP_WITH_DIRECTION.value,
                                             choices=tuple(m.value for m in CounterMode))),
        direction=section.str("direction_signal", None),
        reverse_values=ints("reverse_values", (1,)),
        rolling_counter=section.str("rolling_counter_signal", None),
        status=section.str("status_signal", None),
        fault_values=ints("fault_values", (1,)),
    )
    return section.str("dbc"), config


# The surveynav encoder of drivers/wheel-encoder.dbc.
ENCODER_CONFIG = WheelCanConfig(message="WheelEncoder", signals=("PulseCount",),
                                direction="Direction", reverse_values=(1,),
                                rolling_counter="RollingCounter", status="Status")
ENCODER_PULSES_PER_REV = 500
