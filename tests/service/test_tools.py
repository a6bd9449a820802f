"""`surveynav listen` and `surveynav log info`, and a log that a crash cut short."""

import errno
import io
import json
import subprocess
import sys
import threading
import time

from surveynav.service.loginfo import summarize
from surveynav.service.publisher import Publisher
from surveynav.service.rawlog import LogSettings, LogState, RawFlag, RawLog, read_messages
from surveynav.service.replay import _collect  # noqa: F401  (import check)


def test_listen_prints_json_lines():
    pub = Publisher("tcp://127.0.0.1:0")
    stop = threading.Event()

    def feed():
        while not stop.is_set():
            pub.publish("status", {"mode": "ALIGNING"})
            pub.publish("solution", {"mode": "ALIGNING", "lat_deg": None})
            time.sleep(0.05)

    th = threading.Thread(target=feed, daemon=True)
    th.start()
    try:
        out = subprocess.run([sys.executable, "-m", "surveynav.cli", "listen", "--endpoint",
                              pub.bound, "--topic", "solution", "--json", "--count", "3",
                              "--timeout", "10"], capture_output=True, text=True, timeout=30)
    finally:
        stop.set()
        th.join()
        pub.close()
    assert out.returncode == 0, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(lines) == 3 and all(m["topic"] == "solution" and m["message"]["schema"] == 1
                                   for m in lines)


def test_listen_skips_what_is_not_surveynav_and_says_when_nothing_comes(monkeypatch, capsys):
    """A foreign or broken publisher on the endpoint: each kind of bad message is named once on
    stderr and skipped; a message lacking a field is printed whole; silence is said, once."""
    import zmq

    from surveynav import cli
    from surveynav.commands import listen

    monkeypatch.setattr(listen, "QUIET_NOTE_S", 0.3)
    ctx = zmq.Context.instance()
    pub = ctx.socket(zmq.PUB)
    port = pub.bind_to_random_port("tcp://127.0.0.1")
    stop = threading.Event()

    def feed():
        time.sleep(1.0)  # first the silence
        while not stop.is_set():
            pub.send_multipart([b"status"])  # one frame
            pub.send_multipart([b"status", b"not json"])
            pub.send_multipart([b"status", b'{"schema": 2}'])
            pub.send_multipart([b"solution", b'{"schema": 1, "mode": "DGPS_INS", "lat_deg": 35.0}'])
            time.sleep(0.05)

    th = threading.Thread(target=feed, daemon=True)
    th.start()
    try:
        rc = cli.main(["listen", "--endpoint", f"tcp://127.0.0.1:{port}", "--count", "2"])
    finally:
        stop.set()
        th.join()
        pub.close(linger=0)
    out, err = capsys.readouterr()
    assert rc == 0
    assert out.splitlines() == ['solution {"schema": 1, "mode": "DGPS_INS", "lat_deg": 35.0}'] * 2
    assert err.count("nothing from") == 1 and "still waiting (is the daemon running?" in err
    for why in ("1 frame(s), not topic and body", "the body is not JSON", "not surveynav schema 1"):
        assert err.count(why) == 1, (why, err)


def test_listen_arguments_are_checked(capsys):
    from surveynav import cli

    for args in (["--count", "-3"], ["--timeout", "-1"], ["--timeout", "nan"],
                 ["--endpoint", "tcp://127.0.0.1:99999"], ["--endpoint", "tcp://127.0.0.1"]):
        try:
            rc = cli.main(["listen", *args])
        except SystemExit as exc:  # argparse's own (usage line and the error)
            rc = exc.code
        assert rc == 2, args
        err = capsys.readouterr().err
        assert args[0] in err and "Traceback" not in err, (args, err)


def _write_log(tmp_path, seconds=1.0):
    log = RawLog(LogSettings(tmp_path, chunk_bytes=2048))
    log.start()
    t = 100.0
    for i in range(int(seconds * 100)):
        log.write_raw("imu", i * 10_000_000, [(t + i * 0.01, RawFlag.NONE)], b"x" * 30)
        if i % 100 == 0:
            log.write_raw("gnss", i * 10_000_000, [(t + i * 0.01, RawFlag.NONE)], b"$GPGGA")
        time.sleep(0.001)
    log.close()
    return log.path


def test_log_info_summary_and_truncated_file(tmp_path):
    path = _write_log(tmp_path)
    out = subprocess.run([sys.executable, "-m", "surveynav.cli", "log", "info", str(path), "--json"],
                         capture_output=True, text=True, timeout=30)
    info = json.loads(out.stdout)
    assert info["complete"] and info["channels"]["imu"]["messages"] == 100
    assert 0.05 < info["duration_s"] < 5 and info["gps_start_s"] == 100.0
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    part = summarize(cut)
    assert not part["complete"] and 0 < part["channels"]["imu"]["messages"] < 100
    assert len(list(read_messages(cut))) == part["messages"]


def test_log_info_tells_a_cut_tail_from_a_damaged_record_and_a_foreign_log(tmp_path, capsys):
    """A crash cuts off less than a chunk; a record whose length was overwritten stops the
    reading far from the end: `log info` says how much was left unread, and names a log whose
    profile is not surveynav's."""
    import struct

    from surveynav import cli

    path = _write_log(tmp_path)
    whole = summarize(path)
    assert whole["profile"] == "surveynav" and whole["unread_bytes"] == 0
    data = bytearray(path.read_bytes())
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert summarize(cut)["unread_bytes"] < 2048 + 64  # within one chunk (chunk_bytes 2048)
    ends = _chunk_ends(path)
    second = ends[0]  # the record after the first chunk: its opcode, then its length
    data[second + 1:second + 9] = struct.pack("<Q", 10**12)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data)
    got = summarize(bad)
    assert got["unread_bytes"] > len(data) // 2 and got["messages"] < whole["messages"]
    assert cli.main(["log", "info", str(bad)]) == 0
    out = capsys.readouterr().out
    assert f"reading stopped {got['unread_bytes']} bytes before the end" in out
    # a plausible length (the record seems to end just before the file does): the streaming
    # read steps over chunks without an error; the summary's own count tells
    data[second + 1:second + 9] = struct.pack("<Q", len(data) - second - 20)
    bad.write_bytes(data)
    got = summarize(bad)
    assert got["summary_messages"] == whole["messages"] > got["messages"]
    assert whole["summary_messages"] == whole["messages"]
    assert cli.main(["log", "info", str(bad)]) == 0
    assert (f"read {got['messages']} of the {whole['messages']} messages the file's summary lists"
            in capsys.readouterr().out)
    from mcap.writer import Writer

    foreign = tmp_path / "ros.mcap"
    with open(foreign, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="test")
        w.finish()
    assert cli.main(["log", "info", str(foreign)]) == 0
    assert "profile     'ros2': not a surveynav log" in capsys.readouterr().out


def _chunk_ends(path):
    """File offsets where each chunk record ends (its compressed records are its last field)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    ends = []
    with open(path, "rb") as fh:
        for rec in StreamReader(fh, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                ends.append(fh.tell())
    return ends


def test_a_damaged_chunk_is_skipped_and_counted_and_the_rest_read(tmp_path):
    path = _write_log(tmp_path)
    whole = summarize(path)
    ends = _chunk_ends(path)
    assert len(ends) >= 4
    data = bytearray(path.read_bytes())
    end = ends[len(ends) // 2]
    data[end - 24:end - 8] = bytes(16)  # inside the middle chunk's compressed records
    bad = tmp_path / "damaged.mcap"
    bad.write_bytes(bytes(data))
    info = summarize(bad)
    assert info["damaged_chunks"] == 1
    # the chunks after the damaged one are read: only the damaged chunk's messages are missing
    assert 0 < whole["messages"] - info["messages"] < whole["messages"] // 2
    out = subprocess.run([sys.executable, "-m", "surveynav.cli", "log", "info", str(bad)],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and "1 chunk(s) unreadable and skipped" in out.stdout, out.stderr


def test_log_info_names_what_is_not_an_mcap_log(tmp_path):
    (tmp_path / "random.mcap").write_bytes(bytes(range(256)) * 20)
    (tmp_path / "empty.mcap").write_bytes(b"")
    cases = {"random.mcap": "not an MCAP log", "empty.mcap": "empty file",
             "missing.mcap": "no such file", ".": "is a folder"}
    for name, words in cases.items():
        out = subprocess.run([sys.executable, "-m", "surveynav.cli", "log", "info",
                              str(tmp_path / name)], capture_output=True, text=True, timeout=30)
        assert out.returncode == 2 and words in out.stderr, (name, out.stderr)
        assert "Traceback" not in out.stderr


class _FullDisk(io.BytesIO):
    def write(self, b):
        if self.tell() + len(b) > 3000:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(b)


def test_disk_full_keeps_navigation_going(tmp_path):
    """The pipeline keeps feeding the engine while the log reports DISK_FULL."""
    from pathlib import Path

    from test_pipeline import DEMO, _events, _pipeline  # same data path as the live daemon
    from service_fakes import FakeEngine
    from surveynav.settings import load_settings
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    settings = load_settings(DEMO)
    log = RawLog(LogSettings(tmp_path, flush_s=0.02, chunk_bytes=512), opener=lambda p: _FullDisk())
    log.start()
    engine = FakeEngine()
    pipe = _pipeline(settings, engine, rawlog=log)
    drive = simulate(load_scenario("paper"), 2, duration_s=4.0)
    for k, (host_ns, name, raw) in enumerate(_events(drive, settings)):
        pipe.on_bytes(name, raw, host_ns)
        if k % 50 == 0:
            time.sleep(0.01)
    log.close()
    assert log.state is LogState.DISK_FULL and "No space" in log.error
    assert sum(1 for k, _ in engine.calls if k == "imu") > 200


def test_log_info_finds_a_gap_in_the_samples(tmp_path):
    log = RawLog(LogSettings(tmp_path))
    log.start()
    times = [100.0 + i * 0.01 for i in range(100)] + [101.5 + i * 0.01 for i in range(100)]
    for i, t in enumerate(times):
        log.write_raw("imu", i, [(t, RawFlag.NONE)], b"z")
    log.close()
    imu = summarize(log.path)["channels"]["imu"]
    assert imu["samples"] == 200 and abs(imu["rate_hz"] - 200 / 2.49) < 1
    assert imu["gaps"] == [(0.99, 0.51)] and imu["time_base"] == "gps"


def test_log_info_gaps_of_a_fast_receive_time_channel_and_of_a_bursty_one():
    """A 100 Hz receive-time channel (solutions) has its gaps found at 5 periods (50 ms) and its
    longest interval exact; a channel of bursts (a caster's frames) is judged by its bursts."""
    from surveynav.service.loginfo import _channel

    ms = 1_000_000
    solution = [i * 10 * ms for i in range(100)] + [990 * ms + 120 * ms + i * 10 * ms for i in range(100)]
    c = _channel(solution, 0, 1, None, None, 2.0)
    assert c["gaps"] == [(0.99, 0.12)] and abs(c["longest_gap_s"] - 0.12) < 1e-9
    fast = [i * ms for i in range(500)] + [499 * ms + 200 * ms + i * ms for i in range(500)]  # 1 kHz
    c = _channel(fast, 0, 1, None, None, 1.2)
    assert c["gaps"] == [(0.499, 0.2)], c["gaps"]
    bursts = [k * 1000 * ms + j * ms // 2 for k in range(20) if not 3 <= k < 9 for j in range(4)]
    c = _channel(bursts, 0, 1, None, None, 20.0)
    # 5 periods of the bursts (5 s), not of the frames (2.5 ms): the 6 missing seconds only
    assert len(c["gaps"]) == 1 and c["gaps"][0] == (2.002, 6.998), c["gaps"]


def test_log_info_lists_configured_sensors_that_never_delivered(tmp_path):
    """A run whose config set up a GNSS receiver and a wheel that never sent anything: they are
    in the table with 0 messages (from the log's replay recipe), not left out."""
    log = RawLog(LogSettings(tmp_path, chunk_bytes=2048),
                 metadata={"surveynav.replay": {"recipe": json.dumps(
                     {"imu": {}, "gnss": {}, "wheel": {}, "engine": {}})}})
    log.start()
    for i in range(50):
        log.write_raw("imu", i * 10_000_000, [(100.0 + i * 0.01, RawFlag.NONE)], b"x" * 30)
    log.close()
    ch = summarize(log.path)["channels"]
    assert ch["imu"]["messages"] == 50
    assert ch["gnss"]["messages"] == 0 and ch["wheel"]["messages"] == 0
    assert ch["wheel"]["samples"] == 0 and "engine" not in ch
