"""The wheel-encoder channel: SocketCAN frames -> WheelTicks (or OdometerSpeed) via the DBC."""

from __future__ import annotations

import dataclasses
import enum
from pathlib import Path

from ..protocols.wheel_can import CounterMode, Kind as WheelKind, WheelCanConfig, WheelCanParser
from ..protocols.wheel_can import load_dbc
from ..types import OdometerSpeed, WheelTicks, new_wheel_ticks
from .sensors import Channel, Kind, Sample


class WheelChannel(Channel):
    kind = Kind.WHEEL

    def __init__(self, dbc: Path, config: WheelCanConfig, name: str = "wheel") -> None:
        self.name = name
        self.config = config
        self.parser = WheelCanParser(load_dbc(str(dbc)), config, source=str(dbc))
        self.stats = self.parser.stats

    def parse(self, raw: bytes) -> list:
        return self.parser.records(raw)

    def sample(self, record, t: float) -> Sample:
        return Sample(self.name, Kind.WHEEL, t, self.engine_record(record, t))

    def engine_record(self, record, t: float) -> WheelTicks | OdometerSpeed:
        if isinstance(record, OdometerSpeed):
            return OdometerSpeed(t, record.speed)
        return new_wheel_ticks(t, record.count)

    @property
    def missed(self) -> int:
        return self.parser.counters.dropped


def wheel_config_to_json(c: WheelCanConfig) -> dict:
    return {f.name: (getattr(c, f.name).value if isinstance(getattr(c, f.name), enum.Enum)
                     else getattr(c, f.name)) for f in dataclasses.fields(c)}


def wheel_config_from_json(d: dict) -> WheelCanConfig:
    d = dict(d)
    d["kind"] = WheelKind(d["kind"])
    d["counter_mode"] = CounterMode(d["counter_mode"])
    for key in ("signals", "reverse_values", "fault_values"):
        d[key] = tuple(d[key])
    return WheelCanConfig(**d)
