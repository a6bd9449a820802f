"""`surveynav smooth` and `surveynav export` on a daemon's MCAP log, not only on data set folders:
the log of a simulated drive (written through the daemon's own data path), the simulator's truth
given with ``--truth``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from surveynav.cli import main
from surveynav.dataset import write_dataset
from surveynav.outputs.sbet import read_sbet
from surveynav.service.feeder import record_log_offline
from surveynav.settings import load_settings
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
OUTAGE = "70:115"  # s from the first IMU sample, while driving; free inertial (--no-odometer)


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mcap")
    drive = simulate(load_scenario("short"), seed=7)
    write_dataset(drive, tmp / "ds")  # for its truth.txt
    log = record_log_offline(drive, load_settings(ROOT / "config" / "demo.toml"), tmp / "log")
    return log, tmp / "ds" / "truth.txt"


def test_smooth_of_a_log_has_the_keys_of_process_and_cuts_the_outage_drift(logged, tmp_path):
    log, truth = logged
    flags = ["--truth", str(truth), "--gnss-outages", OUTAGE, "--no-odometer", "--no-progress"]
    assert main(["process", str(log), "--json", str(tmp_path / "p.json"),
                 "--out", str(tmp_path / "p.csv"), *flags]) == 0
    assert main(["smooth", str(log), "--json", str(tmp_path / "s.json"),
                 "--out", str(tmp_path / "s.csv"), *flags]) == 0
    proc = json.loads((tmp_path / "p.json").read_text())
    smooth = json.loads((tmp_path / "s.json").read_text())
    assert set(proc) <= set(smooth)  # the contract: the keys of `process`
    # the forward block: the figures under the same keys (the run's own keys are given once)
    assert set(smooth["forward"]) == set(proc) - {"dataset", "strategy", "odometer", "solution_csv"}
    assert smooth["method"] == "rts" and (tmp_path / "s.csv").exists()
    # the forward block is the forward filter `process` runs, on the same log
    assert smooth["forward"]["horizontal_rms_m"] == pytest.approx(proc["horizontal_rms_m"])
    # a free-inertial outage drifts metres forward; joined to both ends it must drift far less
    # (outside outages both sit on the simulated DGPS error, which is time-correlated and so
    # not something smoothing removes: no claim about the whole-run rms)
    (fwd,), (rts,) = smooth["forward"]["outages"], smooth["outages"]
    assert fwd["drift_m"] > 1.0
    assert rts["drift_m"] < fwd["drift_m"] / 3
    assert rts["max_horizontal_error_m"] < fwd["max_horizontal_error_m"] / 2


def test_export_sbet_of_a_log(logged, tmp_path):
    log, truth = logged
    out = tmp_path / "run.sbet"
    assert main(["export", str(log), "--format", "sbet", "--method", "rts", "--out", str(out),
                 "--interval", "1", "--truth", str(truth), "--no-progress"]) == 0
    rec = read_sbet(out)
    assert len(rec) > 60
    assert np.all(np.diff(rec["time"]) > 0)


def test_logs_in_one_folder_keep_their_own_results_and_a_log_without_solution_is_an_error(
        logged, tmp_path, capsys):
    """Without --out, `process` and `smooth` of a log write beside it under the log's own name
    (two logs of one runs/ folder overwrote one solution_<method>.csv); a log that ends in the
    alignment gives no file and an error naming why, for smooth, export and report alike."""
    import shutil

    log, _truth = logged
    runs = tmp_path / "runs"
    runs.mkdir()
    a, b = runs / "a.mcap", runs / "b.mcap"
    shutil.copy(log, a)
    shutil.copy(log, b)
    for path in (a, b):
        assert main(["smooth", str(path), "--no-progress"]) == 0
        assert main(["process", str(path), "--no-progress"]) == 0
    names = sorted(p.name for p in runs.glob("*.csv"))
    assert names == ["a_solution_proposed.csv", "a_solution_rts.csv", "b_solution_proposed.csv",
                     "b_solution_rts.csv"]
    capsys.readouterr()
    short = record_log_offline(simulate(load_scenario("short"), seed=7, duration_s=8.0),
                               load_settings(ROOT / "config" / "demo.toml"), tmp_path / "short")
    for args in (["smooth", str(short), "--out", str(tmp_path / "s.csv")],
                 ["export", str(short), "--format", "sbet", "--out", str(tmp_path / "s.sbet")],
                 ["report", str(short), "--out", str(tmp_path / "rep")]):
        assert main([*args, "--no-progress"]) == 2, args
        err = capsys.readouterr().err
        assert "no solution:" in err and "do not cover the alignment" in err, err
    assert not (tmp_path / "s.csv").exists() and not (tmp_path / "s.sbet").exists()


def test_a_log_a_crash_cut_short_is_processed_with_a_warning(logged, tmp_path, capsys):
    """A crash leaves a log without its summary: process, smooth, export and report read it up
    to its last whole chunk, as before, and now say so (they were silent, and an export then
    looked like the whole run); a log that was closed gets no such warning."""
    log, _truth = logged
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 3 // 4])
    for command, extra in (("process", ["--out", str(tmp_path / "p.csv")]),
                           ("smooth", ["--out", str(tmp_path / "s.csv")]),
                           ("export", ["--format", "csv", "--out", str(tmp_path / "e.csv")]),
                           ("report", ["--out", str(tmp_path / "rep")])):
        assert main([command, str(cut), *extra, "--no-progress"]) == 0, command
        err = capsys.readouterr().err
        assert f"surveynav {command}: warning: cut.mcap ends without its summary" in err, err
        assert "bytes after it unread" in err
        assert main([command, str(log), *extra, "--no-progress"]) == 0, command
        assert "without its summary" not in capsys.readouterr().err
    # cut inside its first chunk: no IMU sample at all, and the error says why
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    with open(log, "rb") as fh:
        first_end = next(fh.tell() for rec in StreamReader(fh, emit_chunks=True).records
                         if isinstance(rec, Chunk))
    early = tmp_path / "early.mcap"
    early.write_bytes(data[:first_end - 16])
    assert main(["process", str(early), "--out", str(tmp_path / "e.csv"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "no IMU samples" in err and "early.mcap ends without its summary" in err, err
