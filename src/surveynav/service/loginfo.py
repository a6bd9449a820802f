"""Summaries of raw MCAP logs for ``surveynav log info``: duration, channels, rates and gaps."""

from __future__ import annotations

import math
from pathlib import Path

from .rawlog import RAW_ENCODING, decode_raw, read_messages

# A channel's gap is a silence longer than this many of its median message intervals.
_GAP_PERIODS = 5.0
# Messages closer than this belong to one burst (an epoch's sentences, a caster's frames).
_BURST_NS = 50_000_000
# A receive-time channel whose intervals' 90th percentile is this many times their median comes
# in bursts (a caster's frames in one read; most intervals are inside a burst): its period for
# the gap limit is then that of the bursts. A steady stream, at any rate, is judged by its own.
_BURSTY_RATIO = 10.0
# A receive-time channel spread over less than this share of the log came in one burst (the
# simulator's truth, written ahead): its rate is counted over the whole log instead.
_BURSTY_SHARE = 0.1


def _summary_count(path: Path) -> int | None:
    """The message count of the file's summary (it was closed, not cut short), None without a
    readable one."""
    from mcap.reader import SeekingReader

    try:
        with open(path, "rb") as fh:
            summary = SeekingReader(fh).get_summary()
    except Exception:  # mcap raises several kinds on a truncated file
        return None
    if summary is None:
        return None
    return summary.statistics.message_count if summary.statistics is not None else -1


def _gaps(times_ns: list[int], t0_ns: int, gap_s: float | None,
          period_from: list[int] | None = None) -> tuple[list, float]:
    """Silences longer than ``gap_s`` (default: 5 median periods; the period from
    ``period_from``, a receive-time channel's bursts, where the messages come in bursts and
    their intervals would make the median tiny) and the longest interval, over ``times_ns``."""
    if len(times_ns) < 3:
        return [], 0.0
    dts = sorted(b - a for a, b in zip(times_ns, times_ns[1:]))
    median, p90 = dts[len(dts) // 2], dts[(9 * len(dts)) // 10]
    if period_from is not None and len(period_from) >= 3 and p90 > _BURSTY_RATIO * median:
        dts = sorted(b - a for a, b in zip(period_from, period_from[1:]))
    limit = gap_s * 1e9 if gap_s is not None else max(_GAP_PERIODS * dts[len(dts) // 2], 1e6)
    gaps, longest = [], 0.0
    for a, b in zip(times_ns, times_ns[1:]):
        longest = max(longest, (b - a) / 1e9)
        if b - a > limit:
            gaps.append((round((a - t0_ns) / 1e9, 3), round((b - a) / 1e9, 3)))
    return gaps, longest


def _bursts(times_ns: list[int]) -> list[int]:
    """Receive times with each burst (an epoch's messages arriving together) as one."""
    out: list[int] = []
    for t in times_ns:
        if not out or t - out[-1] > _BURST_NS:
            out.append(t)
    return out


def _channel(times: list[int], t0: int, size: int, samples: list[int] | None,
             gap_s: float | None, log_s: float) -> dict:
    """Rates and gaps: over the samples' GPS stamps for sensor channels (what the sensor
    delivered), over the messages' receive times for the others (over the whole log's
    ``log_s`` for a channel written in one burst)."""
    ts = sorted(samples) if samples else sorted(times)
    base = ts[0] if samples else t0
    span = (ts[-1] - ts[0]) / 1e9
    gaps, longest = _gaps(ts, base, gap_s, None if samples else _bursts(ts))
    if not samples and span < _BURSTY_SHARE * log_s:
        rate = len(ts) / log_s if log_s > 0 else 0.0
    else:
        rate = (len(ts) - 1) / span if span > 0 else 0.0
    out = {"messages": len(times), "bytes": size, "rate_hz": rate,
           "gaps": gaps, "longest_gap_s": longest, "time_base": "gps" if samples else "receive"}
    if samples is not None:
        out["samples"] = len(samples)
    return out


def summarize(path: str | Path, gap_s: float | None = None) -> dict:
    path = Path(path)  # read_messages names a file that is not an MCAP log
    times: dict[str, list[int]] = {}
    sizes: dict[str, int] = {}
    samples: dict[str, list[int]] = {}
    damaged: list[int] = []
    info: dict = {"profile": None, "stopped_at": None}
    for topic, encoding, data, log_ns in read_messages(path, damaged, info):
        times.setdefault(topic, []).append(log_ns)
        sizes[topic] = sizes.get(topic, 0) + len(data)
        if encoding == RAW_ENCODING:
            lst = samples.setdefault(topic, [])
            lst += [round(t * 1e9) for t, _flag in decode_raw(topic, data).stamps if math.isfinite(t)]
    all_t = [t for ts in times.values() for t in ts]
    t0 = min(all_t) if all_t else 0
    gps = [t for lst in samples.values() for t in lst]
    log_s = (max(all_t) - t0) / 1e9 if all_t else 0.0
    size = path.stat().st_size
    listed = _summary_count(path)
    channels = {name: _channel(times[name], t0, sizes[name], samples.get(name), gap_s, log_s)
                for name in sorted(times)}
    for name in _configured_sensors(info.get("metadata", {})):  # configured, never heard
        channels.setdefault(name, {"messages": 0, "bytes": 0, "rate_hz": 0.0, "gaps": [],
                                   "longest_gap_s": 0.0, "time_base": "gps", "samples": 0})
    return {
        "file": str(path), "complete": listed is not None, "size_bytes": size,
        # the summary's own count (None without one): more than "messages" means damage that
        # the streaming read stepped over without noticing (a record length changed in place)
        "summary_messages": listed if listed is not None and listed >= 0 else None,
        "profile": info["profile"],
        # bytes after the point where reading stopped: a crash's cut tail is under a chunk
        # (chunk_kb), more is a damaged record whose length or kind cannot be trusted
        "unread_bytes": 0 if info["stopped_at"] is None else max(0, size - info["stopped_at"]),
        "messages": len(all_t),
        "damaged_chunks": len(damaged),
        "duration_s": log_s,
        "gps_start_s": min(gps) / 1e9 if gps else None,
        "gps_end_s": max(gps) / 1e9 if gps else None,
        "channels": dict(sorted(channels.items())),
    }


def _configured_sensors(metadata: dict) -> list[str]:
    """The sensor channels the run's config set up (its replay recipe), [] if it is unreadable."""
    import json

    from .recipe import REPLAY_KEY

    try:
        recipe = json.loads(metadata[REPLAY_KEY]["recipe"])
    except (KeyError, TypeError, ValueError):
        return []
    return [name for name in ("imu", "gnss", "wheel") if name in recipe]
