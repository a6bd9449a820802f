"""A log rotated into several files: each part names its run and place, and replaying the last
part goes through the parts before it, so that its solutions are still the published ones."""

import gc
import time
from pathlib import Path

import pytest

from surveynav.nav.engine import Engine
from surveynav.protocols.ch10_1553 import load_ins_map
from surveynav.protocols.nmea_build import fix_to_nmea
from surveynav.runner import run_engine
from surveynav.service.messages import solution_message
from surveynav.service.pipeline import Pipeline
from surveynav.service.rawlog import PART_KEY, LogSettings, RawLog, read_metadata, run_parts
from surveynav.service.recipe import build_channels, recipe_metadata
from surveynav.service.replay import load_mcap_dataset
from surveynav.service.sensors import Stamping
from surveynav.service.sources import can_frame_bytes
from surveynav.service.timing import TimeKeeper
from surveynav.settings import load_settings
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario
from surveynav.sim.standin_bridge import bridge_datagrams
from surveynav.sim.standin_can import encoder_frames

DEMO = Path(__file__).resolve().parents[2] / "config" / "demo.toml"


@pytest.fixture(scope="module")
def rotated(tmp_path_factory):
    """The demo config's data path over 40 s of the paper drive (alignment, then driving),
    with a log rotated every ~150 kB; returns the files and the published solutions."""
    folder = tmp_path_factory.mktemp("rotated")
    settings = load_settings(DEMO)
    drive = simulate(load_scenario("paper"), 2, duration_s=40.0)
    t0 = drive.imu[0].t
    host = lambda t, lag: 10**12 + round((t - t0 + lag) * 1e9)
    events = [(host(t0 + dt, 0.002), "imu", d) for dt, d in
              bridge_datagrams(drive.imu, load_ins_map(str(settings.imu.message_map)))]
    events += [(host(f.t, 0.08), "gnss", fix_to_nmea(f, leap_seconds=settings.gnss.leap_seconds))
               for f in drive.gnss]  # the UTC the config reads NMEA with
    events += [(host(m.timestamp, 0.001), "wheel", can_frame_bytes(m))
               for m in encoder_frames(drive.wheel)]
    events.sort(key=lambda e: e[0])
    log = RawLog(LogSettings(folder, rotate_bytes=150_000, flush_s=0.01, queue_max=10**6),
                 metadata=recipe_metadata(settings))
    log.start()
    tk = TimeKeeper(use_pps=False)
    channels = build_channels(settings)
    stamps = {n: Stamping(c.kind, tk.host, 100.0, 0.0) for n, c in channels.items()}
    engine = Engine(settings.engine)
    published = []
    pipe = Pipeline(channels, stamps, tk, engine, settings.daemon.reorder_window_s,
                    published.append, log, nominal_hz={"imu": 100.0, "gnss": 1.0, "wheel": 50.0})
    for k, (host_ns, name, raw) in enumerate(events):
        pipe.on_bytes(name, raw, host_ns)
        if k % 500 == 0:
            time.sleep(0.02)  # let the writer flush, and so rotate
    log.close(timeout=30.0)
    return log.files, published, pipe


def test_parts_name_their_run_and_order(rotated):
    files, _published, _pipe = rotated
    assert len(files) >= 3
    metas = [read_metadata(p)[PART_KEY] for p in files]
    assert len({m["run_id"] for m in metas}) == 1
    assert [m["part"] for m in metas] == [str(k) for k in range(len(files))]
    assert run_parts(files[-1]) == files and run_parts(files[0]) == [files[0]]


def test_the_last_part_replays_to_the_published_solutions(rotated):
    files, published, pipe = rotated
    assert pipe.feed.counters.rewinds > 10  # the fixes came 80 ms after their epochs
    ds = load_mcap_dataset(files[-1])
    assert ds.parts == tuple(files)
    replayed = run_engine(ds).solutions
    assert len(published) > 1000
    assert [solution_message(s) for s in replayed] == [solution_message(s) for s in published]


def test_a_part_whose_predecessor_is_gone_replays_alone(rotated, tmp_path):
    files, _published, _pipe = rotated
    lonely = tmp_path / files[-1].name
    lonely.write_bytes(files[-1].read_bytes())
    assert run_parts(lonely) == [lonely]


def test_a_replay_makes_no_reference_cycles(rotated):
    """load_mcap_dataset and run_engine turn the garbage collector off on this promise."""
    files, _published, _pipe = rotated
    run_engine(load_mcap_dataset(files[-1]))  # what the first replay imports
    was_on = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        run_engine(load_mcap_dataset(files[-1]))
        assert gc.collect() == 0
    finally:
        if was_on:
            gc.enable()
