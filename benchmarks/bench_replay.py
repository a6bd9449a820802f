"""`surveynav process` on a raw log: real-time factor at 100 Hz IMU (target >= 300x).

A log of the paper drive (100 Hz IMU as 1553 packets, 1 Hz NMEA, 50 Hz encoder frames, with the
stamps the daemon gives them) is written through the daemon's own data path faster than real
time, then replayed as `surveynav process` does it: load_mcap_dataset (parsers over the raw
bytes) and run_engine. Real-time factor = recorded duration / wall time, for the whole and for
each part; then, on fresh channels, the parts of the parsing: reading the log, and each sensor's
``Channel.replay``.

    .venv/bin/python benchmarks/bench_replay.py [--duration 600]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="s of the drive recorded")
    ap.add_argument("--cli", action="store_true", help="also time the `surveynav process` command")
    args = ap.parse_args()

    from surveynav.dataset import run_engine
    from surveynav.service.feeder import record_log_offline
    from surveynav.service.replay import load_mcap_dataset
    from surveynav.settings import load_settings
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    settings = load_settings(ROOT / "config" / "demo.toml")
    drive = simulate(load_scenario("paper"), 1, duration_s=args.duration)
    with tempfile.TemporaryDirectory() as tmp:
        log = record_log_offline(drive, settings, tmp)
        span = drive.imu[-1].t - drive.imu[0].t
        size = log.stat().st_size
        t0 = time.perf_counter()
        ds = load_mcap_dataset(log)
        t1 = time.perf_counter()
        res = run_engine(ds, progress=False)
        t2 = time.perf_counter()
        print(f"log: {span:.0f} s of the paper drive at 100 Hz, {size / 1e6:.1f} MB, "
              f"{len(ds.imu)} IMU / {len(ds.gnss)} fixes / {len(ds.wheel or [])} wheel samples")
        print(f"  load_mcap_dataset (parsers over raw bytes) {t1 - t0:6.2f} s  RTF {span / (t1 - t0):7.0f} x")
        print(f"  run_engine                                 {t2 - t1:6.2f} s  RTF {span / (t2 - t1):7.0f} x")
        print(f"  process (both)                             {t2 - t0:6.2f} s  RTF {span / (t2 - t0):7.0f} x"
              f"   ({len(res.solutions)} solutions)")
        _per_channel(log, span)
        if args.cli:
            c0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "surveynav.cli", "process", str(log)],
                           check=True, capture_output=True, cwd=tmp)
            c = time.perf_counter() - c0
            print(f"  `surveynav process FILE.mcap` (start-up included) {c:6.2f} s  RTF {span / c:7.0f} x")
    return 0


def _per_channel(log: Path, span: float) -> None:
    """Where load_mcap_dataset's time goes: reading and splitting the log, then each channel's
    Channel.replay (parsers over the raw bytes, records -> engine samples) on fresh channels."""
    import json

    from surveynav.service.rawlog import (RAW_ENCODING, ChunkFlag, decode_raw, read_messages,
                                          read_metadata)
    from surveynav.service.recipe import REPLAY_KEY, channels_from_recipe, temp_workdir

    t0 = time.perf_counter()
    reads: dict[str, list] = {}
    for topic, encoding, data, _ in read_messages(log):
        if encoding == RAW_ENCODING:
            rec = decode_raw(topic, data)
            flush = bool(rec.flags & ChunkFlag.IDLE_FLUSH)
            reads.setdefault(topic, []).append((flush, rec.raw, rec.stamps))
    t1 = time.perf_counter()
    print(f"    of which read_messages + decode_raw        {t1 - t0:6.2f} s  RTF {span / (t1 - t0):7.0f} x")
    recipe = json.loads(read_metadata(log)[REPLAY_KEY]["recipe"])
    with temp_workdir() as work:
        channels = channels_from_recipe(recipe, Path(work))
        for name, ch in channels.items():
            c0 = time.perf_counter()
            ch.replay(reads.get(name, []))
            c = time.perf_counter() - c0
            print(f"    of which {name + ' Channel.replay':<34s}{c:6.2f} s  RTF {span / c:7.0f} x")


if __name__ == "__main__":
    sys.exit(main())
