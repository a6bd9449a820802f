"""Replay a raw MCAP log: the recorded bytes through the same parsers -> a Dataset for ``process``.

Every sensor read was logged with the GPS stamps and merge outcomes of the records the live
parser made of it (:mod:`.rawlog`). Here fresh parsers, built from the recipe in the log's
metadata (:mod:`.recipe`), are fed the same bytes in the same order, so they produce the same
records; each gets its logged stamp, and the ones the daemon fed to its engine (flag NONE) go into
the Dataset. The Dataset's ``engine_config()`` is the run's own filter configuration. The Dataset
also keeps the accepted samples in their arrival order (``arrivals``) with the live feed's window:
``run_engine`` then feeds them as the daemon did (:func:`surveynav.livefeed.feed_in_arrival_order`,
rewinds included), so ``surveynav process FILE.mcap`` reproduces the published solutions exactly.

The simulator's truth, when the log has a ``truth`` channel (the demo writes one), becomes the
Dataset's truth, so ``process`` evaluates against it. A truncated log (crash, power loss) is
read up to its last complete chunk. A log rotated into several files is replayed from its first
part up to the file named (:func:`~.rawlog.run_parts`): the engine state at a later part's
start is the result of everything before it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import operator
import struct
from pathlib import Path

import numpy as np

from ..dataset import Dataset, DatasetConfig, InitialState, InitMode, OdometerFile
from ..errors import DatasetError
from ..livefeed import Kind as FeedKind
from ..runner import collector_paused
from ..settings import engine_config_from_json
from ..types import ImuSample, OdometerSpeed, WheelTicks
from .rawlog import (RAW_ENCODING, RAW_HEADER, RAW_STAMP, ChunkFlag, read_messages, read_metadata,
                     run_parts)
from .recipe import REPLAY_KEY, channels_from_recipe, temp_workdir
from .sensors import Kind

_DEG = math.pi / 180.0


@dataclasses.dataclass
class McapDataset(Dataset):
    """A Dataset whose engine configuration is the one recorded in the log."""

    recorded_engine: dict | None = None
    mismatches: int = 0  # reads whose record count differed from the logged stamps
    parts: tuple[Path, ...] = ()  # the files replayed, in order (more than one: a rotated run)
    #: the accepted samples as the live feed got them, ``(FeedKind or None for IMU, record)``;
    #: None for logs written before the live feed (their accepted samples were time-ordered)
    arrivals: list | None = None
    feed_window_s: float = 0.25  # s, the live feed's reordering window
    feed_checkpoint_s: float = 0.1  # s, its checkpoint spacing
    damaged_chunks: int = 0  # chunks whose bytes were damaged, skipped (rawlog.read_messages)
    #: parts that end before their summary (a crash, power loss, or a run still being written):
    #: ``(file, bytes after the last record that could be read)``
    cut_short: tuple[tuple[Path, int], ...] = ()

    def engine_config(self, **overrides):
        return dataclasses.replace(engine_config_from_json(self.recorded_engine), **overrides)


@dataclasses.dataclass
class _Collected:
    imu: list = dataclasses.field(default_factory=list)
    gnss: list = dataclasses.field(default_factory=list)
    wheel: list = dataclasses.field(default_factory=list)
    odometer: list = dataclasses.field(default_factory=list)
    truth: dict = dataclasses.field(default_factory=dict)
    damaged: list = dataclasses.field(default_factory=list)  # start times of skipped chunks
    motion_start_t: float | None = None
    init_t: float | None = None
    mismatches: int = 0
    arrivals: list = dataclasses.field(default_factory=list)
    cut_short: list = dataclasses.field(default_factory=list)  # (file, unread bytes)


def load_mcap_dataset(path: str | Path) -> McapDataset:
    """The Dataset a recorded run replays to (see the module docstring)."""
    path = Path(path)
    meta = read_metadata(path)
    if REPLAY_KEY not in meta:
        raise DatasetError(f"{path}: not a surveynav raw log (no {REPLAY_KEY} metadata)")
    recipe = json.loads(meta[REPLAY_KEY]["recipe"])
    parts = run_parts(path)
    with temp_workdir() as work:
        channels = channels_from_recipe(recipe, Path(work))
        with collector_paused():  # parsing makes no reference cycles
            got = _collect(parts, channels, _Collected())
    if not got.imu:
        cut = "".join(f"; {part.name} ends without its summary, {unread} bytes after its last "
                      "whole chunk unread (a crash early in the run?)" for part, unread in got.cut_short)
        raise DatasetError(f"{path}: no IMU samples were fed to the engine in this log{cut}")
    for lst in (got.imu, got.gnss, got.wheel, got.odometer):
        lst.sort(key=_time)  # stable: the arrival order on equal times
    feed = recipe.get("feed")
    return McapDataset(
        imu=got.imu, gnss=got.gnss, wheel=got.wheel or None, odometer=got.odometer or None,
        truth=_truth(got.truth), config=_dataset_config(recipe, got), folder=None,
        recorded_engine=recipe["engine"], mismatches=got.mismatches, parts=tuple(parts),
        arrivals=got.arrivals if feed else None,
        feed_window_s=feed["window_s"] if feed else 0.25,
        feed_checkpoint_s=feed["checkpoint_s"] if feed else 0.1, damaged_chunks=len(got.damaged),
        cut_short=tuple(got.cut_short))


def _collect(paths: list[Path], channels: dict, got: _Collected) -> _Collected:
    """The logged reads grouped by sensor, each sensor's replayed at once
    (:meth:`~.sensors.Channel.replay`: channels share no parser state), then the accepted
    samples put back in log order."""
    reads: dict[str, list] = {name: [] for name in channels}
    where: dict[str, list[int]] = {name: [] for name in channels}
    position = 0
    for path in paths:
        info: dict = {}
        for topic, encoding, data, _log_ns in read_messages(path, got.damaged, info):
            position += 1
            if encoding == RAW_ENCODING:
                if topic in reads:
                    reads[topic].append(_split_raw(data))
                    where[topic].append(position)
            elif topic == "truth":
                _add_truth(got, json.loads(data))
            elif topic == "init":
                got.init_t = json.loads(data)["t_gps_s"]
        if info.get("stopped_at") is not None:
            got.cut_short.append((path, max(0, path.stat().st_size - info["stopped_at"])))
    entries: list[tuple[int, FeedKind | None, object]] = []  # (log position, kind, sample)
    for name, ch in channels.items():
        samples, origin, mismatches = ch.replay(reads[name])
        got.mismatches += mismatches
        pos = where[name]
        if ch.kind is Kind.IMU:
            got.imu += samples
            kinds = [None] * len(samples)
        elif ch.kind is Kind.GNSS:
            got.gnss += samples
            kinds = [FeedKind.GNSS] * len(samples)
        else:
            kinds = [FeedKind.ODOMETER if isinstance(s, OdometerSpeed) else FeedKind.WHEEL
                     for s in samples]
            got.odometer += [s for s, k in zip(samples, kinds) if k is FeedKind.ODOMETER]
            got.wheel += [s for s, k in zip(samples, kinds) if k is FeedKind.WHEEL]
        entries += zip([pos[k] for k in origin], kinds, samples)
    # a stable sort on the log position alone: a read belongs to one channel, whose samples
    # are in order already (timsort merges the channels' sorted runs)
    entries.sort(key=_first)
    got.arrivals = [(k, s) for _p, k, s in entries]
    return got


def _split_raw(data: bytes) -> tuple[bool, bytes, list[tuple[float, int]]]:
    """``(idle_flush, raw, stamps)`` of a logged read, flags as plain ints (what
    :meth:`~.sensors.Channel.replay` takes; :func:`~.rawlog.decode_raw` builds enums, slower).
    Most reads made one record: header and its stamp in one unpack."""
    if len(data) >= _ONE_SIZE:
        _host_ns, n, flags, t, flag = _unpack_one(data)
        if n == 1:
            return bool(flags & _IDLE_FLUSH), data[_ONE_SIZE:], [(t, flag)]
    _host_ns, n, flags = _unpack_header(data)
    end = _HEADER_SIZE + n * _STAMP_SIZE
    stamps = list(_iter_stamps(memoryview(data)[_HEADER_SIZE:end]))
    return bool(flags & _IDLE_FLUSH), data[end:], stamps


_unpack_header, _HEADER_SIZE = RAW_HEADER.unpack_from, RAW_HEADER.size
_iter_stamps, _STAMP_SIZE = RAW_STAMP.iter_unpack, RAW_STAMP.size
_ONE = struct.Struct("<" + RAW_HEADER.format.lstrip("<") + RAW_STAMP.format.lstrip("<"))
_unpack_one, _ONE_SIZE = _ONE.unpack_from, _ONE.size
_IDLE_FLUSH = int(ChunkFlag.IDLE_FLUSH)
_first, _time = operator.itemgetter(0), operator.attrgetter("t")


def _add_truth(got: _Collected, msg: dict) -> None:
    if msg.get("motion_start_t") is not None:
        got.motion_start_t = msg["motion_start_t"]
    for key in ("t", "lat", "lon", "h", "vel_ned", "roll", "pitch", "heading"):
        got.truth.setdefault(key, []).extend(msg[key])


def _truth(cols: dict):
    if not cols.get("t"):
        return None
    from ..sim.drive import Truth

    arr = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    order = np.argsort(arr["t"], kind="stable")
    return Truth(**{k: v[order] for k, v in arr.items()})


def _dataset_config(recipe: dict, got: _Collected) -> DatasetConfig:
    ini = recipe["initial"]
    initial = None
    if ini["mode"] == "given" and got.init_t is not None:
        initial = InitialState(got.init_t, ini["lat_deg"] * _DEG, ini["lon_deg"] * _DEG, ini["h_m"],
                               tuple(ini["vel_ned_m_s"]), ini["roll_deg"] * _DEG,
                               ini["pitch_deg"] * _DEG, ini["heading_deg"] * _DEG)
    odo = OdometerFile.COUNTS if got.wheel else OdometerFile.SPEED if got.odometer else None
    engine = recipe["engine"]
    return DatasetConfig(imu_rate_hz=recipe["imu"]["rate_hz"], odometer=odo,
                         init_mode=InitMode.GIVEN if initial else InitMode.STATIC,
                         static_s=engine.get("align_s", 60.0), initial=initial,
                         motion_start_t=got.motion_start_t, source="surveynav raw log")


__all__ = ["load_mcap_dataset", "McapDataset", "ImuSample", "WheelTicks"]
