"""The ``status`` topic (1 Hz): sensors, time sync, corrections, filter, publisher and log.

Built from the daemon's live objects; every field is defined with its unit in ``docs/protocol.md``.
Also the one-line human summary the demo prints.
"""

from __future__ import annotations

import dataclasses
import math
import time

from ..transports.backoff import LinkState
from ..transports.ntrip import NtripState
from .messages import _num, gps_week_sow


def _sensor(name: str, pipe, daemon, now: float) -> dict:
    h = pipe.health[name]
    ch = pipe.channels[name]
    src = daemon.sources.get(name)
    out = {
        "rate_hz": round(h.rate_hz(now), 3),
        "nominal_hz": h.nominal_hz,
        "samples": h.samples,
        "drops": h.drops,
        "missed": h.missed,
        "late": h.late,
        "duplicate": h.duplicate,
        "unstamped": h.unstamped,
        "invalid": h.invalid,
        "frames": ch.stats.frames,
        "bad_frames": ch.stats.bad_frames,
        "bytes": ch.stats.bytes,
        "link": getattr(getattr(src, "state", None), "value", "NONE"),
        "link_error": _link_error(src),
        "reopens": getattr(getattr(src, "link", src), "reopens", 0) if src else 0,
        "last_age_s": None if h.last_arrival is None else round(now - h.last_arrival, 3),
    }
    if name == "gnss" and pipe.last_fix is not None:
        f = pipe.last_fix
        out.update(fix_quality=int(f.quality), num_sats=f.num_sats, pdop=f.pdop, hdop=f.hdop)
    return out


def _link_error(src) -> str | None:
    """Why a sensor's device is not open (its last open or read failure), None while open."""
    if src is None or getattr(getattr(src, "state", None), "value", None) == "OPEN":
        return None
    holder = src.link if hasattr(src, "link") else src  # StreamSource's Reopening, or CanSource
    return getattr(holder, "last_error", None)


def _corrections(daemon) -> dict:
    link = daemon.ntrip if daemon.ntrip is not None else daemon.rtcm_stream
    if link is None:
        return {"enabled": False, "state": "OFF", "age_s": None}
    st = link.stats
    state, connects, failures = st.state, st.connects, st.failures
    if link is daemon.rtcm_stream:  # a raw stream: its state and counts are its source task's
        src = daemon.sources["rtcm"]
        is_open = src.state is LinkState.OPEN
        state = NtripState.STREAMING if is_open else NtripState.WAITING
        failures = src.link.failures  # (counted only for links that were open)
        connects = src.link.reopens + (is_open or failures > 0)
    age = st.correction_age()
    fix = daemon.pipeline.last_fix
    return {"enabled": True, "state": state.value, "age_s": None if age is None else round(age, 3),
            "receiver_age_s": None if fix is None else fix.correction_age,
            "frames": st.frames, "bad_frames": st.bad_frames, "bytes": st.bytes,
            "connects": connects, "failures": failures,
            "types": {str(k): v for k, v in sorted(st.type_counts.items())}}


def _time_sync(tk, daemon) -> dict:
    h = tk.host
    return {"state": h.state.value, "source": "pps" if tk.use_pps else "nmea",
            "residual_rms_us": round(h.residual_rms_ns / 1e3, 3), "drift_ppb": round(h.drift_ppb, 1),
            "points": h.points, "pps_edges": tk.edges, "pps_labelled": tk.labeler.stats.labelled,
            "edges_rejected": tk.edges_rejected, "pps_restarts": daemon.pps_restarts,
            "pps_error": daemon.pps_error}


def _filter(pipe, mode) -> dict:
    sol = pipe.last_solution
    stats = sol.innovations if sol is not None else None
    return {
        "mode": mode.value,
        "engine_mode": None if pipe.engine_mode is None else pipe.engine_mode.value,
        "imu_samples_fed": pipe.fed,
        "engine_errors": pipe.engine_errors,
        "gnss_accepted": getattr(stats, "gnss_accepted", 0),
        "gnss_rejected": getattr(stats, "gnss_rejected", 0),
        "vms_accepted": getattr(stats, "vms_accepted", 0),
        "vms_rejected": getattr(stats, "vms_rejected", 0),
        "rejected": getattr(stats, "gnss_rejected", 0) + getattr(stats, "vms_rejected", 0),
    }


def _log(rawlog) -> dict:
    if rawlog is None:
        return {"state": "off", "file": None, "size_bytes": 0}
    return {"state": rawlog.state.value, "file": None if rawlog.path is None else str(rawlog.path),
            "size_bytes": rawlog.bytes_written, "messages": rawlog.messages,
            "dropped": rawlog.dropped, "error": rawlog.error or None,
            "files": len(rawlog.files)}


def _outputs(daemon) -> dict:
    out = {}
    for o in daemon.outputs:
        name = "gpsd" if type(o).__name__.startswith("Gpsd") else "nmea"
        stats = dataclasses.asdict(o.stats) if dataclasses.is_dataclass(o.stats) else {}
        out[name] = {"port": getattr(o, "port", None),
                     **{k: v for k, v in stats.items() if isinstance(v, (int, float))}}
    return out


def status_message(daemon) -> dict:
    pipe, now = daemon.pipeline, time.monotonic()
    sol = pipe.last_solution
    t = sol.t if sol is not None else None
    week, sow = gps_week_sow(t) if t is not None else (None, None)
    m, f = pipe.merge.counters, pipe.feed.counters
    return {
        "t_gps_s": t, "gps_week": week, "gps_sow_s": sow,
        "unix_time_s": time.time(),
        "uptime_s": round(now - daemon.started_mono, 3),
        "mode": daemon.mode.mode.value,
        "waiting_for": daemon.missing_sensors(),
        "sensors": {name: _sensor(name, pipe, daemon, now) for name in pipe.channels},
        "time_sync": _time_sync(daemon.timekeeper, daemon),
        "corrections": _corrections(daemon),
        "filter": _filter(pipe, daemon.mode.mode),
        "merge": {"late": m.late, "duplicate": m.duplicate, "out_of_order": m.out_of_order,
                  "released_by_timeout": 0, "waiting": len(pipe.feed),
                  "rewinds": f.rewinds, "refed_imu_samples": f.refed},
        "publish": {"endpoint": daemon.publisher.bound, "sent": daemon.publisher.sent,
                    "dropped": daemon.publisher.dropped},
        "latency": pipe.latency.take(),
        "log": _log(daemon.rawlog),
        "outputs": _outputs(daemon),
    }


def status_line(status: dict, solution: dict | None) -> str:
    """One line for a terminal: mode, position, sigma, sensor rates."""
    rates = " ".join(f"{n} {s['rate_hz']:.0f}Hz" for n, s in status["sensors"].items())
    sync = status["time_sync"]["state"]
    if solution is None or solution.get("lat_deg") is None:
        return f"{status['mode']:<9} waiting/aligning  sync {sync}  {rates}"
    sig = solution["sigma_pos_ned_m"]
    sh = math.hypot(sig[0] or 0.0, sig[1] or 0.0)
    return (f"{solution['mode']:<9} {solution['lat_deg']:.7f} {solution['lon_deg']:.7f} "
            f"{solution['h_m']:.2f}m  sigma_h {sh:.2f}m  sync {sync}  {rates}")


__all__ = ["status_message", "status_line", "_num"]
