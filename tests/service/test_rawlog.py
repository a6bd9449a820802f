"""The MCAP raw log: read back, a SIGKILLed writer loses at most about a second, a full disk stops
logging without raising."""

import errno
import io
import os
import signal
import subprocess
import sys
import textwrap
import time

from surveynav.service.rawlog import (PART_KEY, ChunkFlag, LogSettings, LogState, RawFlag, RawLog, decode_raw,
                                      read_messages, read_metadata)
from surveynav.service.replay import _split_raw


def test_roundtrip(tmp_path):
    log = RawLog(LogSettings(tmp_path), metadata={"surveynav.config": {"text": "a = 1"}})
    log.start()
    for i in range(100):
        log.write_raw("imu", 1000 + i, [(10.0 + i * 0.01, RawFlag.NONE)], bytes([i]) * 5)
    log.write_raw("gnss", 5, [(11.0, RawFlag.LATE), (11.1, RawFlag.NONE)], b"$GPGGA")
    log.write_raw("gnss", 6, [], b"", ChunkFlag.IDLE_FLUSH)
    log.write_json("solution", {"lat_deg": 1.5}, 11.0)
    log.close()
    assert log.state is LogState.CLOSED and log.path.exists()
    msgs = list(read_messages(log.path))
    raws = [decode_raw(t, d) for t, e, d, _ in msgs if e == "surveynav.raw"]
    assert [r.host_ns for r in raws] == list(range(1000, 1100)) + [5, 6]
    assert raws[5].stamps == ((10.0 + 5 * 0.01, RawFlag.NONE),) and raws[5].raw == bytes([5]) * 5
    assert raws[-2].stamps == ((11.0, RawFlag.LATE), (11.1, RawFlag.NONE))
    assert raws[-2].channel == "gnss" and raws[-2].raw == b"$GPGGA"
    assert raws[-1].flags is ChunkFlag.IDLE_FLUSH and raws[-1].stamps == ()
    assert [t for t, *_ in msgs][-1] == "solution"
    assert read_metadata(log.path)["surveynav.config"]["text"] == "a = 1"
    # the replay's own split of a read (plain ints, a fast path for one stamp) says the same
    for (t, e, d, _), r in zip([m for m in msgs if m[1] == "surveynav.raw"], raws):
        flush, raw, stamps = _split_raw(d)
        assert (flush, raw) == (r.flags is ChunkFlag.IDLE_FLUSH, r.raw)
        assert stamps == [(s, int(f)) for s, f in r.stamps]


WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from surveynav.service.rawlog import LogSettings, RawLog
    log = RawLog(LogSettings(Path(sys.argv[1]), flush_s=0.2))
    log.start()
    i = 0
    while True:
        log.write_raw("imu", i, [(time.time(), 0)], b"x" * 40)
        i += 1
        if i == 50:
            print("started", flush=True)
        time.sleep(0.005)
""")


def test_the_raw_schema_in_the_file_describes_the_layout(tmp_path):
    """The `surveynav.raw` schema a third-party reader finds in the file names the fields in the
    order and with the sizes that decode_raw reads (docs/protocol.md)."""
    import re
    import struct

    from mcap.reader import make_reader

    from surveynav.service.rawlog import RAW_HEADER, RAW_STAMP

    log = RawLog(LogSettings(tmp_path))
    log.start()
    log.write_raw("imu", 1, [(10.0, RawFlag.NONE)], b"x")
    log.close()
    with open(log.path, "rb") as fh:
        schemas = make_reader(fh).get_summary().schemas.values()
    (text,) = [s.data.decode() for s in schemas if s.name == "surveynav.raw"]
    codes = {"int64": "q", "uint16": "H", "uint8": "B", "float64": "d"}
    header, stamp = text.split("n x {")
    fmt = lambda part: "<" + "".join(codes[x] for x in re.findall(r"\b(u?int\d+|float64)\b", part))
    assert struct.Struct(fmt(header)).format == RAW_HEADER.format
    assert struct.Struct(fmt(stamp.split("}")[0])).format == RAW_STAMP.format
    assert "LATE" in text and "raw bytes" in text


def test_sigkill_loses_at_most_a_second(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE)
    assert proc.stdout.readline().strip() == b"started"
    time.sleep(1.5)
    killed_at = time.time()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    (path,) = list(tmp_path.glob("*.mcap"))
    raws = [decode_raw(t, d) for t, e, d, _ in read_messages(path)]
    assert len(raws) > 100
    assert killed_at - raws[-1].stamps[0][0] < 1.0
    assert [r.host_ns for r in raws] == list(range(len(raws)))


class _FullDisk(io.BytesIO):
    def __init__(self, limit):
        super().__init__()
        self.limit = limit

    def write(self, b):
        if self.tell() + len(b) > self.limit:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(b)


def test_disk_full_stops_logging_cleanly(tmp_path):
    log = RawLog(LogSettings(tmp_path, flush_s=0.05, chunk_bytes=512),
                 opener=lambda p: _FullDisk(4000))
    log.start()
    for i in range(2000):
        log.write_raw("imu", i, [(float(i), RawFlag.NONE)], b"y" * 50)  # never raises
        if i % 100 == 0:
            time.sleep(0.01)
    deadline = time.monotonic() + 2
    while log.state is LogState.RECORDING and time.monotonic() < deadline:
        time.sleep(0.01)
    assert log.state is LogState.DISK_FULL and "No space" in log.error
    log.write_raw("imu", 1, [(1.0, RawFlag.NONE)], b"z")  # still never raises
    log.close()


def test_a_stopped_log_starts_again_in_a_new_part_once_it_can(tmp_path):
    """Disk full, then space again: retry() records into the next part of the same run, and
    both parts read back."""
    full = [True]

    def opener(path):
        return _FullDisk(4000) if full[0] else open(path, "wb")

    log = RawLog(LogSettings(tmp_path, flush_s=0.05, chunk_bytes=512), opener=opener)
    log.start()
    for i in range(2000):
        log.write_raw("imu", i, [(float(i), RawFlag.NONE)], b"y" * 50)
        if i % 100 == 0:
            time.sleep(0.01)
    deadline = time.monotonic() + 2
    while log.state is LogState.RECORDING and time.monotonic() < deadline:
        time.sleep(0.01)
    assert log.state is LogState.DISK_FULL
    log.retry()  # still full: the new part fails as soon as it writes
    for i in range(200):
        log.write_raw("imu", 3000 + i, [(3000.0 + i, RawFlag.NONE)], b"y" * 50)
    deadline = time.monotonic() + 2
    while log.state is LogState.RECORDING and time.monotonic() < deadline:
        time.sleep(0.01)
    assert log.state is LogState.DISK_FULL
    full[0] = False
    assert log.retry() and log.state is LogState.RECORDING
    for i in range(50):
        log.write_raw("imu", 5000 + i, [(5000.0 + i, RawFlag.NONE)], b"w")
    log.close()
    last = log.files[-1]
    assert sum(1 for _ in read_messages(last)) == 50
    # (the full parts were written to memory by the test's opener: only the last is on disk)
    assert read_metadata(last)[PART_KEY] == {"run_id": log.run_id, "part": str(len(log.files) - 1)}
    assert len(log.files) == 3


def test_rotation_by_size(tmp_path):
    log = RawLog(LogSettings(tmp_path, rotate_bytes=2000, flush_s=0.05, chunk_bytes=500))
    log.start()
    for i in range(300):
        log.write_raw("imu", i, [(float(i), RawFlag.NONE)], b"r" * 40)
        time.sleep(0.002)
    log.close()
    assert len(log.files) >= 2
    counts = [sum(1 for _ in read_messages(p)) for p in log.files]
    assert sum(counts) == 300
    assert [read_metadata(p)[PART_KEY]["part"] for p in log.files] == [str(k) for k in range(len(log.files))]


def test_rotation_by_time(tmp_path):
    """A new part every rotate_s seconds however little is written; every part reads back."""
    log = RawLog(LogSettings(tmp_path, rotate_s=0.3, flush_s=0.05, chunk_bytes=100_000))
    log.start()
    start = time.monotonic()
    for i in range(120):
        log.write_raw("imu", i, [(float(i), RawFlag.NONE)], b"t")
        time.sleep(0.01)
    elapsed = time.monotonic() - start
    log.close()
    assert 2 <= len(log.files) <= elapsed / 0.3 + 1
    assert sum(sum(1 for _ in read_messages(p)) for p in log.files) == 120
    assert [read_metadata(p)[PART_KEY]["part"] for p in log.files] == [str(k) for k in range(len(log.files))]


def test_unusable_directory_is_a_state_not_a_crash(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    log = RawLog(LogSettings(blocker / "runs"))
    log.start()
    assert log.state is LogState.ERROR and str(blocker) in log.error
    log.write_raw("imu", 1, [(1.0, RawFlag.NONE)], b"x")
    log.close()
