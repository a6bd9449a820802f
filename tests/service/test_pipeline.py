"""The daemon's data path on real parsers and encoders: bytes of the three sensors, shuffled
arrival, garbage and duplicates in; the engine sees time order, measurements first, and every
read is logged with its stamps."""

import math
import random

import pytest

from service_fakes import FakeEngine
from surveynav.protocols.ch10_1553 import load_ins_map
from surveynav.protocols.nmea_build import fix_to_nmea
from surveynav.service.pipeline import Pipeline
from surveynav.service.recipe import build_channels
from surveynav.service.sensors import Stamping
from surveynav.service.timing import TimeKeeper
from surveynav.settings import load_settings
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario
from surveynav.sim.standin_bridge import bridge_datagrams
from surveynav.sim.standin_can import encoder_frames
from surveynav.service.sources import can_frame_bytes

from pathlib import Path

DEMO = Path(__file__).resolve().parents[2] / "config" / "demo.toml"


@pytest.fixture(scope="module")
def drive():
    return simulate(load_scenario("paper"), 3, duration_s=12.0)


def _events(drive, settings):
    """(host_ns, sensor, bytes) as a vehicle would deliver them: IMU 2 ms late, NMEA 50 ms."""
    t0 = drive.imu[0].t
    host = lambda t, lat: 10**12 + round((t - t0 + lat) * 1e9)
    ins_map = load_ins_map(str(settings.imu.message_map))
    out = [(host(drive.imu[0].t + t_rel, 0.002), "imu", d)
           for t_rel, d in bridge_datagrams(drive.imu, ins_map, rtc0=12345)]
    out += [(host(f.t, 0.05), "gnss", fix_to_nmea(f, leap_seconds=settings.gnss.leap_seconds))
            for f in drive.gnss]  # the UTC the config reads NMEA with
    out += [(host(m.timestamp, 0.001), "wheel", can_frame_bytes(m))
            for m in encoder_frames(drive.wheel)]
    return sorted(out)


def _pipeline(settings, engine, rawlog=None):
    tk = TimeKeeper(use_pps=False)
    channels = build_channels(settings)
    stamps = {n: Stamping(c.kind, tk.host, 100.0 if n == "imu" else 50.0, 0.001 if n == "wheel" else 0.0)
              for n, c in channels.items()}
    return Pipeline(channels, stamps, tk, engine, 0.1, lambda sol: None, rawlog,
                    nominal_hz={"imu": 100.0, "gnss": 1.0, "wheel": 50.0})


def test_engine_fed_in_time_order(drive):
    settings = load_settings(DEMO)
    engine = FakeEngine()
    pipe = _pipeline(settings, engine)
    for host_ns, name, raw in _events(drive, settings):
        pipe.on_bytes(name, raw, host_ns)
        if name == "gnss":
            pipe.on_idle(name, host_ns)
    times = [t for _, t in engine.calls]
    assert times == sorted(times)
    kinds = [k for k, _ in engine.calls]
    assert kinds.count("gnss") >= len(drive.gnss) - 2  # the first fixes start the clock
    assert kinds.count("imu") > 0.8 * len(drive.imu)
    assert kinds.count("wheel") > 0.8 * len(drive.wheel)
    # a fix goes in before the IMU sample whose time passes it
    for i, (k, t) in enumerate(engine.calls):
        if k == "gnss":
            nxt = next(tt for kk, tt in engine.calls[i + 1:] if kk == "imu")
            assert nxt >= t
    assert pipe.health["imu"].late == 0


def test_garbage_duplicates_and_shuffles_never_raise(drive):
    settings = load_settings(DEMO)
    engine = FakeEngine()
    pipe = _pipeline(settings, engine)
    rng = random.Random(4)
    events = _events(drive, settings)
    noisy = []
    for ev in events:
        noisy.append(ev)
        r = rng.random()
        if r < 0.05:
            noisy.append(ev)  # duplicate delivery
        elif r < 0.10:
            noisy.append((ev[0], ev[1], bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))))
    for i in range(0, len(noisy) - 1, 7):  # some out-of-order arrivals
        noisy[i], noisy[i + 1] = noisy[i + 1], noisy[i]
    for host_ns, name, raw in noisy:
        pipe.on_bytes(name, raw, host_ns)
    times = [t for _, t in engine.calls]
    assert times == sorted(times)
    h = pipe.health
    assert h["imu"].duplicate + h["imu"].late > 0
    assert sum(ch.stats.bad_frames for ch in pipe.channels.values()) > 0
    assert engine.calls


def test_status_latency_is_read_to_published_solution():
    """``status.latency``: from the read's host time to the solution handed on, per IMU sample,
    collected between two status messages."""
    import time

    from surveynav.service.health import LatencyWindow

    settings = load_settings(DEMO)
    drive = simulate(load_scenario("paper"), 3, duration_s=3.0)
    engine = FakeEngine(align_samples=0)
    published = []
    pipe = _pipeline(settings, engine)
    pipe.on_solution = published.append
    events = _events(drive, settings)
    # every read reaches the pipeline as if it had arrived 20 ms ago
    for _, name, raw in events:
        pipe.on_bytes(name, raw, time.monotonic_ns() - 20_000_000)
    got = pipe.latency.take()
    assert published and got["n"] == len(published)
    assert 20.0 <= got["p50_ms"] <= got["p99_ms"] <= got["max_ms"] < 1000.0
    assert pipe.latency.take() == {"n": 0, "p50_ms": None, "p99_ms": None, "max_ms": None}

    w = LatencyWindow()
    for ms in range(1, 201):  # 1 ... 200 ms
        w.add(ms * 1_000_000)
    assert w.take() == {"n": 200, "p50_ms": 100.0, "p99_ms": 198.0, "max_ms": 200.0}


def test_an_engine_that_stops_producing_solutions_is_degraded():
    """The IMU delivers, the engine navigated, but no solution for the sensor timeout (it fails
    on every sample): DEGRADED, not the engine's last mode."""
    from surveynav.service.health import daemon_mode
    from surveynav.timesync.clock import SyncState
    from surveynav.types import NavMode

    assert daemon_mode(NavMode.DGPS_INS, False, SyncState.LOCKED, True) is NavMode.DGPS_INS
    assert daemon_mode(NavMode.DGPS_INS, False, SyncState.LOCKED, True,
                       no_solutions=True) is NavMode.DEGRADED
