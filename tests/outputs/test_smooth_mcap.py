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
