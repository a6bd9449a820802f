"""The raw synchronized log: one MCAP file per run, rotated by size or time, written off the loop.

Layout (also in ``docs/protocol.md``):

* one channel per sensor (``imu``, ``gnss``, ``wheel``, ``rtcm``...), message encoding
  ``surveynav.raw``: one message per read, in arrival order. Little-endian header ``<qHB`` --
  host receive time (CLOCK_MONOTONIC ns), number N of samples the parser produced from these
  bytes, chunk flags (:class:`ChunkFlag`) -- then N stamps ``<dB`` (synchronized GPS time in s,
  float64 exactly as fed to the engine; :class:`RawFlag` merge outcome), then the bytes exactly
  as received. Re-feeding the bytes to the same parser yields the same N samples, which get the
  logged stamps: that is how a replay reproduces the live run exactly.
* JSON channels ``pps``, ``clock``, ``mode``, ``solution``, ``status`` and, from the simulator,
  ``truth``; a ``surveynav.config`` metadata record holds the daemon config used.
* MCAP ``log_time`` is the host wall-clock receive time (ns since 1970), ``publish_time`` the GPS
  time (ns since 1980-01-06).

Durability: chunks are closed at ``chunk_bytes`` or every ``flush_s`` seconds, whichever comes
first, so a SIGKILL or power cut loses about one second. A file cut short has no summary; read it
with ``mcap.reader.NonSeekingReader`` (``read_messages`` here does so and stops cleanly at the cut).
Writing happens in one thread that empties a bounded queue every 50 ms: the asyncio loop never
waits on the disk, and is not interrupted by the writer for each message.
A full disk (ENOSPC) stops logging with state ``DISK_FULL`` while navigation goes on.
"""

from __future__ import annotations

import collections
import enum
import errno
import json
import math
import os
import struct
import threading
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Callable, Iterator

from mcap.exceptions import McapError
from mcap.writer import MCAP0_MAGIC, CompressionType, IndexType, Writer

from ..errors import DatasetError

#: s between the writer's visits to the queue: adds at most this to what a crash can lose
WRITER_POLL_S = 0.05
RAW_HEADER = struct.Struct("<qHB")  # host monotonic ns, number of stamps, chunk flags
RAW_STAMP = struct.Struct("<dB")  # GPS s, RawFlag
RAW_ENCODING = "surveynav.raw"
# The schema's text in each file, so that a reader without docs/protocol.md can decode the records.
RAW_SCHEMA_TEXT = (
    b"little-endian: int64 host_ns (CLOCK_MONOTONIC at arrival); uint16 n (samples parsed from "
    b"these bytes); uint8 chunk_flags (1 = IDLE_FLUSH); n x {float64 t_gps_s (NaN: unstamped); "
    b"uint8 flags (0 = fed to the engine, 1 = LATE, 2 = DUPLICATE, 4 = UNSTAMPED, 8 = INVALID)}; "
    b"then the "
    b"raw bytes as received (docs/protocol.md)")
PART_KEY = "surveynav.part"  # metadata: {"run_id": hex, "part": "0", "1", ...} of each file
GPS_NS = 1_000_000_000


class ChunkFlag(enum.IntFlag):
    NONE = 0
    IDLE_FLUSH = 1  # no bytes: the line went idle and the parser was flushed (NMEA epoch end)


class RawFlag(enum.IntFlag):
    NONE = 0
    LATE = 1  # arrived after later samples had been released: not fed to the engine
    DUPLICATE = 2  # repeated time stamp: not fed to the engine
    UNSTAMPED = 4  # no GPS time could be assigned (time sync not locked): not fed
    INVALID = 8  # the sensor flagged the sample invalid (e.g. a KVH status bit): not fed


class LogState(enum.Enum):
    OFF = "off"
    RECORDING = "recording"
    DISK_FULL = "disk_full"
    ERROR = "error"
    CLOSED = "closed"


@dataclass(frozen=True, slots=True)
class LogSettings:
    directory: Path
    prefix: str = "surveynav"
    rotate_bytes: int = 1 << 30  # bytes; a new file once the current one is this big
    rotate_s: float = 3600.0  # s; a new file after this long
    chunk_bytes: int = 256_000  # bytes; with flush_s this bounds what a crash loses (a chunk a
    # second at 200 Hz: fewer chunks also keep the writer's index small on long runs)
    flush_s: float = 1.0  # s; the longest a message stays in memory
    queue_max: int = 20000  # messages; beyond this the log drops (counted) instead of blocking


@dataclass(frozen=True, slots=True)
class RawRecord:
    """One raw sensor message read back from a log."""

    channel: str
    host_ns: int
    stamps: tuple[tuple[float, RawFlag], ...]  # per sample the parser makes of ``raw``
    flags: ChunkFlag
    raw: bytes


def _open_file(path: Path) -> BinaryIO:
    return open(path, "wb")


class RawLog:
    """MCAP writer thread.

    Parameters
    ----------
    settings : where and how to write.
    metadata : name -> {key: value} records written at the start of every file.
    opener : opens a file for binary writing (tests inject one that fails with ENOSPC).
    """

    def __init__(self, settings: LogSettings, metadata: dict[str, dict[str, str]] | None = None,
                 opener: Callable[[Path], BinaryIO] = _open_file) -> None:
        self.settings = settings
        self.metadata = metadata or {}
        #: names this run's files: every file carries ``surveynav.part`` {run_id, part}, so a
        #: replay of any part can find the parts before it (:func:`run_parts`)
        self.run_id = os.urandom(8).hex()
        self._opener = opener
        # a deque the writer empties every WRITER_POLL_S, not a queue that wakes it per message:
        # 400 wake-ups (and GIL hand-overs) a second at 200 Hz were ~1-2 % of a core and a source
        # of latency; append and popleft are atomic, so no lock is needed
        self._items: collections.deque = collections.deque()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self.state = LogState.OFF
        self.error = ""
        self.path: Path | None = None
        self.files: list[Path] = []
        self.bytes_written = 0  # bytes of the current file, as of its last flush
        self.messages = 0
        self.dropped = 0

    # -- loop side -------------------------------------------------------------------------
    def start(self) -> None:
        """Start the writer; an unusable directory leaves the log in ERROR (navigation goes on)."""
        try:
            self.settings.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self.state = LogState.DISK_FULL if exc.errno == errno.ENOSPC else LogState.ERROR
            self.error = f"{exc.strerror or exc} ({self.settings.directory})"
            return
        self.state = LogState.RECORDING
        self._thread = threading.Thread(target=self._run, name="surveynav-rawlog", daemon=True)
        self._thread.start()

    def retry(self) -> bool:
        """After the log stopped (ERROR or DISK_FULL: the directory unwritable, the disk full),
        start again in a new part of the same run; True if it records again. What came in
        meanwhile is lost (counted in ``dropped`` no more: it was never queued)."""
        if self.state not in (LogState.ERROR, LogState.DISK_FULL):
            return False
        if self._thread is not None and self._thread.is_alive():
            return False
        self._thread = None
        self._items.clear()
        self.error = ""
        self.start()
        return self.state is LogState.RECORDING

    def _put(self, item: tuple) -> None:
        if self.state is not LogState.RECORDING:
            return
        if len(self._items) >= self.settings.queue_max:
            self.dropped += 1
            return
        self._items.append(item)

    def write_raw(self, channel: str, host_ns: int, stamps: list[tuple[float, RawFlag]],
                  raw: bytes, flags: ChunkFlag = ChunkFlag.NONE) -> None:
        """One read of a sensor: its bytes and the stamps of the samples parsed from them."""
        parts = [RAW_HEADER.pack(host_ns, len(stamps), int(flags))]
        parts += [RAW_STAMP.pack(t, int(f)) for t, f in stamps]
        parts.append(raw)
        t = stamps[-1][0] if stamps else None
        self._put(("raw", channel, b"".join(parts), time.time_ns(), _gps_ns(t)))

    def write_json(self, channel: str, obj: dict | bytes, t: float | None = None) -> None:
        """A JSON record (``obj`` already encoded when it is bytes)."""
        data = obj if isinstance(obj, bytes) else json.dumps(obj, separators=(",", ":")).encode()
        self._put(("json", channel, data, time.time_ns(), _gps_ns(t)))

    def close(self, timeout: float = 1.5) -> None:
        """Finish the file (summary and index) within ``timeout`` seconds."""
        if self._thread is None:
            return
        self._stopping.set()  # the writer takes what is queued, then finishes the file
        self._thread.join(timeout)
        self._thread = None
        if self.state is LogState.RECORDING:
            self.state = LogState.CLOSED

    # -- writer thread ---------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._write_loop()
        except OSError as exc:
            self.state = LogState.DISK_FULL if exc.errno == errno.ENOSPC else LogState.ERROR
            self.error = f"{exc.strerror or exc} ({self.path})"
        except Exception as exc:  # the log must never take navigation down
            self.state = LogState.ERROR
            self.error = repr(exc)

    def _write_loop(self) -> None:
        out = _McapFile(self._next_path(), self.settings, self._file_metadata(), self._opener)
        self.path = out.path
        last_flush = time.monotonic()
        items = self._items
        poll = min(WRITER_POLL_S, self.settings.flush_s)
        while True:
            stopping = self._stopping.wait(poll)
            while items:
                out.add(items.popleft())
                self.messages += 1
            if stopping:
                self.bytes_written = out.finish()
                return
            if time.monotonic() - last_flush >= self.settings.flush_s:
                out.flush()
                self.bytes_written = out.size()
                last_flush = time.monotonic()
                if out.size() >= self.settings.rotate_bytes or out.age() >= self.settings.rotate_s:
                    self.bytes_written = out.finish()
                    out = _McapFile(self._next_path(), self.settings, self._file_metadata(),
                                    self._opener)
                    self.path = out.path

    def _file_metadata(self) -> dict[str, dict[str, str]]:
        # called right after _next_path() has listed the new file
        part = {PART_KEY: {"run_id": self.run_id, "part": str(len(self.files) - 1)}}
        return self.metadata | part

    def _next_path(self) -> Path:
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        n = len(self.files)
        name = f"{self.settings.prefix}-{stamp}" + (f"-{n:03d}" if n else "") + ".mcap"
        path = self.settings.directory / name
        self.files.append(path)
        return path


class _McapFile:
    """One open MCAP file with lazily registered channels."""

    def __init__(self, path: Path, settings: LogSettings, metadata: dict, opener) -> None:
        self.path = path
        self._stream = opener(path)
        self._opened = time.monotonic()
        # Chunk indexes only (no per-chunk message indexes): readers still seek by chunk, and
        # the writer, which keeps every index until the file is finished, grows by ~0.4 kB per
        # chunk instead of ~1 kB (a chunk a second: 1.4 MB instead of 3.6 MB an hour).
        self._writer = Writer(self._stream, chunk_size=settings.chunk_bytes,
                              compression=CompressionType.LZ4,
                              index_types=IndexType.CHUNK | IndexType.METADATA | IndexType.ATTACHMENT)
        self._writer.start(profile="surveynav", library="surveynav")
        self._raw_schema = self._writer.register_schema(RAW_ENCODING, "text", RAW_SCHEMA_TEXT)
        self._json_schema = self._writer.register_schema("surveynav.json", "jsonschema", b"{}")
        self._channels: dict[str, int] = {}
        for name, data in metadata.items():
            self._writer.add_metadata(name, data)

    def add(self, item: tuple) -> None:
        kind, channel, data, log_ns, pub_ns = item
        cid = self._channels.get(channel)
        if cid is None:
            raw = kind == "raw"
            cid = self._writer.register_channel(
                channel, RAW_ENCODING if raw else "json",
                self._raw_schema if raw else self._json_schema)
            self._channels[channel] = cid
        self._writer.add_message(cid, log_time=log_ns, data=data, publish_time=pub_ns)

    def flush(self) -> None:
        self._writer.flush()

    def size(self) -> int:
        return self._stream.tell()

    def age(self) -> float:
        return time.monotonic() - self._opened

    def finish(self) -> int:
        """Write the summary and close; returns the file's size in bytes."""
        self._writer.finish()
        self._stream.flush()
        size = self._stream.tell()
        try:
            os.fsync(self._stream.fileno())
        except (OSError, AttributeError, ValueError):
            pass  # not a real file (tests)
        self._stream.close()
        return size


def _gps_ns(t: float | None) -> int:
    if t is None or not math.isfinite(t):
        return 0
    return max(0, int(round(t * GPS_NS)))


# -- reading --------------------------------------------------------------------------------
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_OP_CHANNEL, _OP_MESSAGE = 0x04, 0x05


class _DamagedChunk(Exception):
    """A chunk's bytes do not decompress, or not to the records its CRC was taken of."""


# what a chunk whose bytes were damaged raises while it is taken apart
_DAMAGE = (_DamagedChunk, struct.error, UnicodeDecodeError, IndexError)


def check_mcap(path: str | Path) -> Path:
    """``path`` as a Path if it is an MCAP file; else a DatasetError naming what it is."""
    p = Path(path)
    if not p.exists():
        raise DatasetError(f"{p}: no such file")
    if p.is_dir():
        raise DatasetError(f"{p}: is a folder, not an MCAP log")
    with open(p, "rb") as fh:
        head = fh.read(len(MCAP0_MAGIC))
    if not head:
        raise DatasetError(f"{p}: empty file, not an MCAP log")
    if head != MCAP0_MAGIC:
        raise DatasetError(f"{p}: not an MCAP log (it does not start with the MCAP magic bytes)")
    return p


def read_messages(path: str | Path, damaged: list[int] | None = None,
                  info: dict | None = None) -> Iterator[tuple[str, str, bytes, int]]:
    """Every message of a log in file order as ``(topic, encoding, data, log_time_ns)``.

    Streams the file like ``mcap.reader.NonSeekingReader`` (so a file cut short by a crash is
    read up to its last complete chunk and iteration then stops without an error), but takes
    the records inside each chunk apart with ``struct`` directly: the replay of a long log spends
    most of its time here otherwise. A chunk whose bytes were damaged (it does not decompress,
    or its records do not parse) is skipped, the messages it gave before the damage kept, and
    its start time appended to ``damaged`` (ns, 0 if unknown); reading goes on with the next.
    ``info``, if given, gets ``profile`` (the header's), ``stopped_at`` (the byte offset
    where reading had to stop on a record it could not take, None if it read to the end) and
    ``metadata`` (name -> the metadata record's dict, as read).
    Not an MCAP file (no magic): DatasetError.
    """
    from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata
    from mcap.stream_reader import StreamReader

    check_mcap(path)
    channels: dict[int, tuple[str, str]] = {}
    with open(path, "rb") as fh:
        records = StreamReader(fh, emit_chunks=True).records
        ended = False  # the footer was read: the file was read to its end
        while True:
            at = fh.tell()  # where the next record starts (the reader reads record by record)
            try:
                rec = next(records)
            except (StopIteration, McapError, EOFError, struct.error, ValueError):
                # a tail cut short, or a record whose length was damaged: no way past it
                if info is not None and not ended:
                    info["stopped_at"] = at
                return
            if isinstance(rec, Footer):
                ended = True
            if info is not None:
                if isinstance(rec, Header):
                    info["profile"] = rec.profile
                elif isinstance(rec, Metadata):
                    info.setdefault("metadata", {})[rec.name] = dict(rec.metadata)
            if isinstance(rec, Chunk):
                try:
                    yield from _chunk_messages(rec, channels)
                except _DAMAGE:
                    if damaged is not None:
                        damaged.append(int(getattr(rec, "message_start_time", 0) or 0))
            elif isinstance(rec, Channel):
                channels[rec.id] = (rec.topic, rec.message_encoding)
            elif isinstance(rec, Message) and rec.channel_id in channels:
                yield (*channels[rec.channel_id], rec.data, rec.log_time)


def _chunk_messages(chunk, channels: dict[int, tuple[str, str]]):
    try:
        if chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "zstd":
            import zstandard

            data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
        else:
            data = chunk.data
    except ImportError:
        raise
    except Exception as exc:  # lz4: RuntimeError; zstandard.ZstdError derives from Exception
        raise _DamagedChunk(str(exc)) from exc
    # damaged lz4 data may still decompress (the frames carry no checksum): the chunk's CRC of
    # its uncompressed records tells (~0.2 ms per MB, about 1 % of a replay)
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _DamagedChunk("CRC mismatch")
    off, n = 0, len(data)
    while off + 9 <= n:
        op, (length,) = data[off], _U64.unpack_from(data, off + 1)
        body, off = off + 9, off + 9 + length
        if op == _OP_MESSAGE:
            cid, _seq, log_time, _pub = _MESSAGE.unpack_from(data, body)
            if cid in channels:
                yield (*channels[cid], data[body + _MESSAGE.size:off], log_time)
        elif op == _OP_CHANNEL:
            cid = int.from_bytes(data[body:body + 2], "little")
            (tl,) = _U32.unpack_from(data, body + 4)
            topic = data[body + 8:body + 8 + tl].decode()
            (el,) = _U32.unpack_from(data, body + 8 + tl)
            encoding = data[body + 12 + tl:body + 12 + tl + el].decode()
            channels[cid] = (topic, encoding)


def decode_raw(channel: str, data: bytes) -> RawRecord:
    host_ns, n, flags = RAW_HEADER.unpack_from(data)
    off = RAW_HEADER.size
    stamps = []
    for _ in range(n):
        t, f = RAW_STAMP.unpack_from(data, off)
        stamps.append((t, RawFlag(f)))
        off += RAW_STAMP.size
    return RawRecord(channel, host_ns, tuple(stamps), ChunkFlag(flags), data[off:])


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The metadata records of a log (complete or truncated).

    The writer puts them before the first chunk, so reading stops there.
    """
    from mcap.records import Chunk, Message, Metadata
    from mcap.stream_reader import StreamReader

    check_mcap(path)
    out: dict[str, dict[str, str]] = {}
    with open(path, "rb") as fh:
        try:
            for record in StreamReader(fh, emit_chunks=True).records:
                if isinstance(record, Metadata):
                    out[record.name] = dict(record.metadata)
                elif isinstance(record, (Chunk, Message)):
                    break
        except (McapError, EOFError, struct.error, ValueError):
            pass
    return out


def run_parts(path: str | Path) -> list[Path]:
    """The files of ``path``'s run up to and including it, in order: the parts a rotated log
    was split into, found beside it by their ``surveynav.part`` metadata. A log without that
    metadata, or with an earlier part missing, is its own run (``[path]``)."""
    path = Path(path)
    me = read_metadata(path).get(PART_KEY)
    if not me or me.get("part") == "0":
        return [path]
    run, n = me.get("run_id"), int(me.get("part", "0"))
    found: dict[int, Path] = {n: path}
    for other in path.parent.glob("*.mcap"):
        if other == path:
            continue
        m = read_metadata(other).get(PART_KEY)
        if m and m.get("run_id") == run and int(m.get("part", "-1")) < n:
            found[int(m["part"])] = other
    if sorted(found) != list(range(n + 1)):
        return [path]
    return [found[k] for k in range(n + 1)]
