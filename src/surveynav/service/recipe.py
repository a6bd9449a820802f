"""What a log must carry to be replayed exactly: the channels' settings and the filter's.

The daemon writes :func:`recipe_metadata` into every MCAP file (metadata ``surveynav.replay``,
plus the config text as ``surveynav.config``); :func:`channels_from_recipe` rebuilds the same
parsers from it, with the driver files (the 1553 message map, the DBC) taken from the log
itself, so a log replays on another machine without the vehicle's config directory.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path

from ..settings import (GnssSettings, ImuProtocol, ImuSettings, Settings, Source,
                        engine_config_to_json)
from .sensors import Channel, GnssChannel, ImuChannel

REPLAY_KEY = "surveynav.replay"
#: s of GPS time between the live feed's checkpoints (surveynav.livefeed): a rewind re-integrates
#: up to this much more than the measurement's lateness; a checkpoint costs ~0.15 ms
FEED_CHECKPOINT_S = 0.1
CONFIG_KEY = "surveynav.config"


def build_channels(settings: Settings) -> dict[str, Channel]:
    """The live daemon's channels."""
    out: dict[str, Channel] = {"imu": ImuChannel(settings.imu)}
    if settings.gnss is not None:
        out["gnss"] = GnssChannel(settings.gnss)
    if settings.wheel is not None and settings.wheel.enabled:
        from .wheel import WheelChannel

        from ..errors import FILE_KEY, ConfigError
        from ..protocols.wheel_can import ENCODER_CONFIG

        w = settings.wheel
        try:
            out["wheel"] = WheelChannel(w.dbc, w.decode)
        except ConfigError as exc:  # a message or signal the DBC lacks: a key of [wheel]
            if exc.key == FILE_KEY:
                raise
            if w.decode is ENCODER_CONFIG:  # no message of the user's: the DBC is what is wrong
                raise ConfigError(str(settings.file), "wheel.dbc", str(w.dbc),
                                  f"{exc.reason.removesuffix(' in the DBC')} {exc.value!r} of the "
                                  "default encoder in it; name the DBC's wheel message and its "
                                  "signals with [wheel] message and signals") from None
            raise ConfigError(str(settings.file), f"wheel.{exc.key}", exc.value,
                              f"{exc.reason.removesuffix(' in the DBC')} (DBC {w.dbc})") from None
    return out


def recipe(settings: Settings) -> dict:
    imu = settings.imu
    r: dict = {
        "imu": {"protocol": imu.protocol.value, "rate_hz": imu.rate_hz,
                "mounting_rpy_deg": imu.mounting_rpy_deg, "latency_s": imu.latency_s,
                "gyro_units": imu.gyro_units, "accel_units": imu.accel_units,
                "message_map_text": imu.message_map.read_text() if imu.message_map else None},
        "engine": engine_config_to_json(settings.engine),
        "initial": dataclasses.asdict(settings.initial) | {"mode": settings.initial.mode.value},
        # the live feed's reordering window and checkpoint spacing: a replay rewinds as it did
        "feed": {"window_s": settings.daemon.reorder_window_s, "checkpoint_s": FEED_CHECKPOINT_S},
    }
    if settings.gnss is not None:
        g = settings.gnss
        r["gnss"] = {"rate_hz": g.rate_hz, "leap_seconds": g.leap_seconds,
                     "end_sentence": g.end_sentence, "idle_flush_s": g.idle_flush_s}
    if settings.wheel is not None and settings.wheel.enabled:
        w = settings.wheel
        from .wheel import wheel_config_to_json

        r["wheel"] = {"rate_hz": w.rate_hz, "decode": wheel_config_to_json(w.decode),
                      "dbc_text": w.dbc.read_text()}
    return r


def recipe_metadata(settings: Settings) -> dict[str, dict[str, str]]:
    return {REPLAY_KEY: {"recipe": json.dumps(recipe(settings))},
            CONFIG_KEY: {"path": str(settings.file), "text": settings.text}}


def channels_from_recipe(r: dict, workdir: Path) -> dict[str, Channel]:
    """Fresh channels equal to the live ones; driver files are written under ``workdir``."""
    imu = r["imu"]
    mmap = None
    if imu.get("message_map_text") is not None:
        mmap = workdir / "ins-map.toml"
        mmap.write_text(imu["message_map_text"])
    mount = tuple(imu["mounting_rpy_deg"]) if imu.get("mounting_rpy_deg") else None
    out: dict[str, Channel] = {"imu": ImuChannel(ImuSettings(
        ImuProtocol(imu["protocol"]), Source("", "replay"), imu["rate_hz"], mmap, mount,
        imu["latency_s"], imu.get("gyro_units", "rad"), imu.get("accel_units", "m/s")))}
    if "gnss" in r:
        g = r["gnss"]
        out["gnss"] = GnssChannel(GnssSettings(Source("", "replay"), g["rate_hz"],
                                               g["leap_seconds"], g["end_sentence"],
                                               g["idle_flush_s"]))
    if "wheel" in r:
        from .wheel import WheelChannel, wheel_config_from_json

        dbc = workdir / "wheel.dbc"
        dbc.write_text(r["wheel"]["dbc_text"])
        out["wheel"] = WheelChannel(dbc, wheel_config_from_json(r["wheel"]["decode"]))
    return out


def temp_workdir() -> tempfile.TemporaryDirectory:
    return tempfile.TemporaryDirectory(prefix="surveynav-replay-")
