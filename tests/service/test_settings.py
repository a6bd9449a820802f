"""The daemon config: the shipped files load; a bad key or value stops start-up naming file, key
and value (and `surveynav run` exits non-zero)."""

import subprocess
import sys
from pathlib import Path

import pytest

from surveynav.errors import ConfigError
from surveynav.nav.engine import EngineConfig
from surveynav.settings import (engine_config_from_json, engine_config_to_json, ImuProtocol,
                                load_settings)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "config" / "vehicle.example.toml"


def test_shipped_configs_load():
    ex = load_settings(EXAMPLE)
    assert ex.imu.protocol is ImuProtocol.CH10 and ex.publish.endpoint == "tcp://127.0.0.1:5557"
    assert ex.imu.mounting_rpy_deg is None  # the example keeps the message map's [mounting]
    demo = load_settings(ROOT / "config" / "demo.toml")
    assert demo.engine.align_s == 15.0
    assert demo.engine.gnss_lever_arm_b == (0.3, -0.1, -1.2)
    assert demo.engine.pulses_per_rev == 500.0 and demo.engine.use_vms


def test_example_sets_every_filter_field_it_may():
    text = EXAMPLE.read_text()
    from_sensors = {"odometer_kind", "pulses_per_rev", "wheel_circumference_m", "vms_lever_arm_b",
                    "use_vms", "gnss_lever_arm_b"}
    from surveynav.settings import SENSOR_FIELDS  # what `run --check` leaves out of [filter]

    assert SENSOR_FIELDS == from_sensors
    import dataclasses
    for f in dataclasses.fields(EngineConfig):
        if f.name not in from_sensors:
            assert f"\n{f.name} = " in text, f.name


def _edit(tmp_path, old, new):
    text = EXAMPLE.read_text().replace(old, new, 1)
    p = tmp_path / "bad.toml"
    p.write_text(text.replace('"../drivers/', f'"{ROOT}/drivers/'))
    return p


@pytest.mark.parametrize("old,new,key", [
    ("rate_hz = 100.0 ", "rate_hz = -5.0 ", "imu.rate_hz"),
    ("[imu]\n", "[imu]\nsample_rate = 100\n", "imu.sample_rate"),
    ("align_s = 60.0", "align_s = \"long\"", "filter.align_s"),
    ("gnss_min_quality = \"dgps\"", "gnss_min_quality = \"great\"", "filter.gnss_min_quality"),
    ('endpoint = "tcp://127.0.0.1:5557"', 'endpoint = "tcp://0.0.0.0:5557"', "publish.endpoint"),
    ("[filter]\n", "[filter]\nuse_vms = false\n", "filter.use_vms"),
    # values of the right type but outside their range (EngineConfig's own checks)
    ("align_s = 60.0", "align_s = -3.0", "filter.align_s"),
    ("gate_probability = 0.9999", "gate_probability = 5.0", "filter.gate_probability"),
    ("vms_sigma_m_s = 0.05", "vms_sigma_m_s = -1.0", "filter.vms_sigma_m_s"),
    ("message_late_s = 0.0 ", "message_late_s = 1.5 ", "pps.message_late_s"),
])
def test_errors_name_file_key_value(tmp_path, old, new, key):
    path = _edit(tmp_path, old, new)
    with pytest.raises(ConfigError) as exc:
        load_settings(path)
    assert exc.value.key == key and str(path) in str(exc.value)


def _corrections_enabled(tmp_path, keys: str):
    """The example config with [corrections] enabled and only ``keys`` naming its link."""
    text = EXAMPLE.read_text()
    start = text.index("[corrections]")
    section = text[start:text.index("\n[", start + 1)]
    kept = [line for line in section.splitlines()
            if not line.startswith(("enabled", "caster", "credentials_file", "# source"))]
    kept.insert(1, f"enabled = true\n{keys}")
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(section, "\n".join(kept)).replace('"../drivers/', f'"{ROOT}/drivers/'))
    return path


@pytest.mark.parametrize("caster, why", [
    ("ntrips://caster.example.net:443/MOUNT", "expected ntrip://"),  # TLS: not supported
    ("tcp://192.0.2.1:2101", "expected ntrip://"),
    ("ntrip://caster.example.net:2101/MOUNT?version=3", "version"),
    ("ntrip://caster.example.net:2101/", "expected ntrip://"),  # no mountpoint
])
def test_a_caster_the_client_cannot_use_stops_start_up(tmp_path, caster, why):
    """The caster URL is checked by the NTRIP client's own parser at start-up, not when the
    client first connects (then the daemon had already started, and stopped)."""
    path = _corrections_enabled(tmp_path, f'caster = "{caster}"')
    with pytest.raises(ConfigError) as exc:
        load_settings(path)
    assert exc.value.key == "corrections.caster" and why in str(exc.value), str(exc.value)


def test_run_exits_nonzero_on_a_bad_config(tmp_path):
    path = _edit(tmp_path, "rate_hz = 100.0 ", "rate_hz = -5.0 ")
    out = subprocess.run([sys.executable, "-m", "surveynav.cli", "run", "--config", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode != 0
    assert "imu.rate_hz" in out.stderr and "bad.toml" in out.stderr and "-5.0" in out.stderr


def test_engine_config_json_roundtrip():
    cfg = load_settings(ROOT / "config" / "demo.toml").engine
    assert engine_config_from_json(engine_config_to_json(cfg)) == cfg


def test_example_filter_values_are_the_engine_defaults():
    """vehicle.example.toml documents the defaults: a value there that differs from EngineConfig's
    would silently run the daemon with another filter than `process` uses."""
    import math
    import tomllib

    base = EngineConfig()
    filt = tomllib.loads(EXAMPLE.read_text())["filter"]
    for key, value in filt.items():
        default = getattr(base, key)
        if isinstance(default, (bool, str)) or hasattr(default, "value"):
            continue
        flat = [x for w in default for x in (w if isinstance(w, tuple) else (w,))] if isinstance(default, tuple) else [default]
        given = [x for w in value for x in (w if isinstance(w, list) else (w,))] if isinstance(value, list) else [value]
        assert len(flat) == len(given) and all(math.isclose(a, b, rel_tol=1e-5, abs_tol=1e-12)
                                               for a, b in zip(given, flat)), (key, value, default)


def _install_lines(doc: Path) -> tuple[str, str]:
    """The doc's command that copies drivers/ into /etc/surveynav/drivers, and the one that
    installs the example config as /etc/surveynav/vehicle.toml."""
    lines = doc.read_text().splitlines()
    copy = [x for x in lines if "drivers/*.dbc" in x and "/etc/surveynav/drivers" in x]
    config = [x for x in lines if "vehicle.example.toml" in x and "/etc/surveynav/vehicle.toml" in x]
    assert len(copy) == 1 and len(config) == 1, (doc, copy, config)
    return copy[0], config[0]


@pytest.mark.parametrize("doc", ["README.md", "docs/service.md"])
def test_example_installed_as_the_docs_say_loads(tmp_path, doc):
    """The install in README and docs/service.md: drivers/ files into /etc/surveynav/drivers, the
    example through the doc's own sed command (its ../drivers/ paths rewritten to drivers/);
    relative paths resolve against the config's folder."""
    import shlex
    import shutil

    copy, config = _install_lines(ROOT / doc)
    assert "*.toml" in copy
    etc = tmp_path / "etc" / "surveynav"
    (etc / "drivers").mkdir(parents=True)
    for pattern in ("*.toml", "*.dbc"):
        for f in (ROOT / "drivers").glob(pattern):
            shutil.copy(f, etc / "drivers")
    sed = shlex.split(config.split("|")[0])
    assert sed[0] == "sed" and sed[-1] == "config/vehicle.example.toml", config
    rewritten = subprocess.run(sed, cwd=ROOT, capture_output=True, text=True, check=True).stdout
    (etc / "vehicle.toml").write_text(rewritten)
    load_settings(etc / "vehicle.toml")
    (etc / "drivers" / "wheel-encoder.dbc").unlink()
    with pytest.raises(ConfigError) as exc:
        load_settings(etc / "vehicle.toml")
    assert exc.value.key == "wheel.dbc"


def test_the_examples_vehicle_dbc_block_works_with_the_shipped_dbc(tmp_path):
    """The commented [wheel] block for a vehicle CAN names signals of vehicle-vw-example.dbc:
    uncommented, the config loads, the daemon's wheel channel builds, and frames decode."""
    import cantools

    from surveynav.service.recipe import build_channels

    text = EXAMPLE.read_text()
    start = text.index("# Any other DBC")
    block = text[start:text.index("\n[", start)]
    import re

    keys = "\n".join(line[2:].split("#")[0].rstrip() for line in block.splitlines()
                     if re.match(r"# \w+ = ", line) and not line.startswith("# status"))
    body = (text[:start] + keys + text[start + len(block):]).replace(
        'dbc = "../drivers/wheel-encoder.dbc"', 'dbc = "../drivers/vehicle-vw-example.dbc"')
    path = tmp_path / "config" / "vehicle.toml"
    path.parent.mkdir()
    path.write_text(body.replace('"../drivers/', f'"{ROOT}/drivers/'))
    settings = load_settings(path)
    wheel = build_channels(settings)["wheel"]
    db = cantools.database.load_file(ROOT / "drivers" / "vehicle-vw-example.dbc")
    msg = db.get_message_by_name("WheelPulses")
    signals = {"Checksum": 0, "Counter": 1, "Pulses_FL": 10, "Pulses_FR": 10, "Pulses_RL": 10,
               "Pulses_RR": 12, "Direction": 1}
    from surveynav.service.sources import CAN_FRAME

    records = []
    for k, (rl, rr, direction) in enumerate([(10, 12, 1), (20, 22, 1), (25, 27, 2)]):
        data = msg.encode({**signals, "Counter": k, "Pulses_RL": rl, "Pulses_RR": rr,
                           "Direction": direction})
        records += wheel.parse(CAN_FRAME.pack(msg.frame_id, len(data), data.ljust(8, b"\0")))
    counts = [r.count for r in records]
    # the first frame is the baseline; then the mean of the two rear counters' pulses (they
    # count up either way), subtracted while Direction says reverse (2)
    assert counts == [10, 5], counts


def test_the_daemons_1553_channel_dates_day_of_year_time_packets():
    """IRIG-B time packets carry no year: the live channel's parser takes the host's date."""
    import datetime as dt

    from surveynav.service.sensors import ImuChannel

    channel = ImuChannel(load_settings(ROOT / "config" / "demo.toml").imu)
    near = channel.parser.packets.near
    assert near is not None and abs((near - dt.datetime.now(dt.timezone.utc).date()).days) <= 1


def test_kvh_output_units_reach_the_parser_and_the_replay(tmp_path):
    """A KVH 1750 configured for degrees and g: the daemon's parser scales by them, the replay
    recipe carries them; the keys are refused for an IMU whose frames say their own units."""
    import math

    from surveynav.protocols.kvh import STANDARD_GRAVITY
    from surveynav.service.recipe import channels_from_recipe, recipe
    from surveynav.service.sensors import ImuChannel

    text = (ROOT / "config" / "demo-kvh.toml").read_text().replace(
        'gyro_units = "rad"', 'gyro_units = "deg"').replace('accel_units = "m/s"', 'accel_units = "g"')
    path = tmp_path / "kvh.toml"
    path.write_text(text.replace('"../drivers/', f'"{ROOT}/drivers/').replace('"../runs/', f'"{tmp_path}/'))
    settings = load_settings(path)
    for channel in (ImuChannel(settings.imu), channels_from_recipe(recipe(settings), tmp_path)["imu"]):
        assert math.isclose(channel.parser.gyro_scale, math.pi / 180.0)
        assert channel.parser.accel_scale == STANDARD_GRAVITY
    bad = _edit(tmp_path, "rate_hz = 100.0 ", 'rate_hz = 100.0\ngyro_units = "deg" ')
    with pytest.raises(ConfigError) as exc:
        load_settings(bad)
    assert exc.value.key == "imu.gyro_units" and "kvh" in str(exc.value)


@pytest.mark.parametrize("lines, key", [
    ('caster = "ntrip://c.example.net:2101/M"\nsource = "tcp://127.0.0.1:2101"', "corrections.source"),
    ('source = "bogus://nowhere"', "corrections.source"),
])
def test_a_raw_rtcm_source_is_checked_at_start_up(tmp_path, lines, key):
    """[corrections] source (a raw RTCM stream) instead of caster: not both, and a URL the
    transports know."""
    path = _corrections_enabled(tmp_path, lines)
    with pytest.raises(ConfigError) as exc:
        load_settings(path)
    assert exc.value.key == key, str(exc.value)
