"""The demo's configs: one per IMU, equal but for [imu], each picked by `surveynav demo --imu`."""

import tomllib
from pathlib import Path

import pytest

from surveynav.commands.demo import IMU_CONFIGS, demo_config
from surveynav.settings import ImuProtocol, load_settings

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("imu", sorted(IMU_CONFIGS))
def test_each_imu_has_a_config_that_differs_from_demo_toml_in_imu_only(imu):
    path = IMU_CONFIGS[imu]
    assert path.parent == ROOT / "config"
    base = tomllib.loads((ROOT / "config" / "demo.toml").read_text())
    this = tomllib.loads(path.read_text())
    assert {k: v for k, v in this.items() if k != "imu"} == {k: v for k, v in base.items()
                                                             if k != "imu"}
    settings = load_settings(path)
    assert settings.imu.protocol is ImuProtocol(imu)
    if imu != "ch10":
        assert settings.imu.source.url.startswith("serial://") and settings.imu.mounting_rpy_deg


def test_the_serial_configs_state_their_latency_as_the_frames_wire_time():
    from surveynav.sim.imu_encode import serial_schedule, wire_time_s
    from surveynav.types import ImuSample

    sample = ImuSample(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0)
    for imu in ("xsens", "kvh"):
        s = load_settings(IMU_CONFIGS[imu]).imu
        baud = int(s.source.url.rsplit("baud=", 1)[1])
        frame = serial_schedule([sample], imu)[0][1]
        assert s.latency_s == pytest.approx(wire_time_s(len(frame), baud), abs=5e-6), imu


def test_imu_picks_the_config_and_a_contradicting_config_is_refused(tmp_path):
    assert demo_config(None, None) == ROOT / "config" / "demo.toml"
    assert demo_config("kvh", None) == ROOT / "config" / "demo-kvh.toml"
    own = ROOT / "config" / "demo-xsens.toml"
    assert demo_config(None, own) == own and demo_config("xsens", own) == own
    with pytest.raises(ValueError, match="--imu kvh"):
        demo_config("kvh", own)


def test_a_duration_shorter_than_the_alignment_is_warned(monkeypatch, capsys):
    """`demo --duration 15` would end inside the 15 s alignment: said before it starts, with
    the key it comes from (the run itself is stood in for: this checks the warning only)."""
    from types import SimpleNamespace

    from surveynav import cli
    import surveynav.service.demo as demo_service

    plans = []
    monkeypatch.setattr(demo_service, "run_demo_sync",
                        lambda config, plan, live, out: plans.append(plan) or SimpleNamespace(exit_code=0))
    assert cli.main(["demo", "--duration", "15", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "aligns for 15 s (demo.toml [filter] align_s)" in err and "at least 25 s" in err
    assert cli.main(["demo", "--duration", "22", "--quiet"]) == 0  # under the advised 25 s
    assert "give at least 25 s" in capsys.readouterr().err
    assert cli.main(["demo", "--duration", "60", "--quiet"]) == 0
    assert "aligns" not in capsys.readouterr().err and [p.duration_s for p in plans] == [15, 22, 60]
