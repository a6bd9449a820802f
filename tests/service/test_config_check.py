"""`surveynav run --config FILE --check`: a valid config is described part by part, with
warnings for what is absent on this machine now; an invalid one exits 2 naming file, key and
value; neither starts the daemon."""

import os
from pathlib import Path

from surveynav import cli
from surveynav.commands.config_check import check_lines
from surveynav.settings import load_settings

ROOT = Path(__file__).resolve().parents[2]


def _config(tmp_path: Path, gnss_device: str, log_dir: str, extra: str = "") -> Path:
    path = tmp_path / "vehicle.toml"
    path.write_text(f"""
[imu]
protocol = "ch10"
port = 15999
message_map = "{ROOT}/drivers/ins-1553.toml"
[gnss]
transport = "serial"
device = "{gnss_device}"
[wheel]
interface = "socketcan"
channel = "surveynav-no-such-can"
dbc = "{ROOT}/drivers/wheel-encoder.dbc"
[filter]
align_s = 20.0
[log]
directory = "{log_dir}"
{extra}""")
    return path


def test_a_valid_config_is_described_and_absent_devices_are_warned(tmp_path, capsys):
    master, slave = os.openpty()  # a serial device that is there
    try:
        present = _config(tmp_path, os.ttyname(slave), str(tmp_path / "runs" / "new"))
        lines = {x.part: x for x in check_lines(load_settings(present))}
        assert lines["gnss"].warning is None and os.ttyname(slave) in lines["gnss"].what
        assert lines["log"].warning is None  # a folder the daemon may create
        assert "no CAN interface surveynav-no-such-can" in lines["wheel"].warning
        assert "align_s = 20.0" in lines["filter"].what
        assert "ZeroMQ PUB tcp://127.0.0.1:5557" in lines["publish"].what
        assert lines["gpsd"].what == "off" and lines["nmea"].what == "off"
        assert not (tmp_path / "runs").exists()  # a check creates nothing
    finally:
        os.close(master)
        os.close(slave)
    (tmp_path / "afile").write_text("")
    absent = _config(tmp_path, "/dev/surveynav-no-such-tty", str(tmp_path / "afile" / "logs"))
    assert cli.main(["run", "--config", str(absent), "--check"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{absent}: valid\n")
    assert "warning: /dev/surveynav-no-such-tty is not there now" in out
    assert f"{tmp_path / 'afile'} is a file, not a folder: no raw log" in out
    assert out.rstrip().endswith("3 warning(s)")  # gnss, wheel, log
    for part in ("imu", "gnss", "corrections", "wheel", "pps", "initial", "filter", "publish",
                 "gpsd", "nmea", "log"):
        assert f"\n  {part} " in out, part


def test_the_shipped_configs_check_clean_of_errors(capsys):
    for name in ("demo.toml", "vehicle.example.toml"):
        path = ROOT / "config" / name
        assert cli.main(["run", "--config", str(path), "--check"]) == 0
        out = capsys.readouterr().out
        assert out.startswith(f"{path}: valid\n") and "\n  log " in out
        if name == "vehicle.example.toml":  # it writes every default, to the digits it shows
            assert "0 setting(s) differ from the defaults" in out


def test_an_invalid_config_exits_2_naming_the_key(tmp_path, capsys):
    bad = _config(tmp_path, "/dev/null", str(tmp_path), extra="[publish]\nsndhwm = 0\n")
    assert cli.main(["run", "--config", str(bad), "--check"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "publish.sndhwm" in err and "0" in err


def test_an_unwritable_log_folder_is_warned(tmp_path, monkeypatch):
    """The first existing folder on the way to the log directory is the one asked (as root,
    which may write anywhere, the answer is taken from a stand-in for os.access)."""
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    asked = []

    def access(path, mode):
        asked.append(Path(path))
        return Path(path) != locked

    monkeypatch.setattr("surveynav.commands.argtypes.os.access", access)
    lines = {x.part: x for x in check_lines(load_settings(
        _config(tmp_path, "/dev/null", str(locked / "logs" / "run"))))}
    assert asked == [locked]
    assert f"cannot write in {locked} (permission denied): no raw log" in lines["log"].warning


def _with(tmp_path: Path, extra: str) -> Path:
    return _config(tmp_path, "/dev/null", str(tmp_path / "logs"), extra)


def test_check_parses_the_files_the_config_points_at(tmp_path, capsys):
    """What `run` refuses at start-up `--check` refuses too: a DBC that does not parse or lacks
    the message, a message map that is not one, a credentials file without user:password."""
    (tmp_path / "bad.dbc").write_text("garbage\n")
    (tmp_path / "map.toml").write_text("x = 1\n")
    (tmp_path / "creds").write_text("justauser\n")
    wheel = _config(tmp_path, "/dev/null", str(tmp_path)).read_text()
    cases = [
        (wheel.replace(f"{ROOT}/drivers/wheel-encoder.dbc", str(tmp_path / "bad.dbc")),
         f"{tmp_path / 'bad.dbc'}: cannot read the DBC"),
        (wheel.replace(f"{ROOT}/drivers/ins-1553.toml", str(tmp_path / "map.toml")),
         f"{tmp_path / 'map.toml'}: key 'message': required key is missing"),
        (wheel.replace("wheel-encoder.dbc", "vehicle-vw-example.dbc"),  # no message named
         "key 'wheel.dbc' = '" + f"{ROOT}/drivers/vehicle-vw-example.dbc" + "': no such message "
         "'WheelEncoder' of the default encoder in it"),
        (wheel.replace("wheel-encoder.dbc", "vehicle-vw-example.dbc").replace(
            'channel = "surveynav-no-such-can"',
            'channel = "x"\nmessage = "WheelPulses"\nsignals = ["Pulses_RL", "Pulses_RR"]\n'
            'direction_signal = "Nope"'),
         "key 'wheel.direction_signal' = 'Nope': no such signal in WheelPulses (DBC "),
        (wheel + f'[corrections]\nenabled = true\ncaster = "ntrip://127.0.0.1:2101/M"\n'
                 f'credentials_file = "{tmp_path / "creds"}"\n',
         "expected one line 'user:password'"),
    ]
    keys = tmp_path / "keys"
    keys.mkdir()
    (keys / "server.key_secret").write_text("")  # but no authorized/ folder of client keys
    cases += [
        (wheel + f'[publish]\nendpoint = "tcp://0.0.0.0:5557"\ncurve_key_dir = "{keys}"\n',
         "key 'publish.curve_key_dir' = " + f"'{keys}'" + ": no authorized/ folder of client keys"),
        (wheel + '[outputs.nmea]\nenabled = true\nserial_device = "foo://x"\n',
         "key 'outputs.nmea.serial_device' = 'foo://x': invalid URL, protocol 'foo' not known"),
    ]
    for i, (text, message) in enumerate(cases):
        path = tmp_path / f"case{i}.toml"
        path.write_text(text)
        assert cli.main(["run", "--config", str(path), "--check"]) == 2, message
        assert message in capsys.readouterr().err, message


def test_credentials_from_the_environment_when_the_file_is_absent(tmp_path, monkeypatch):
    extra = ('[corrections]\nenabled = true\ncaster = "ntrip://127.0.0.1:2101/M"\n'
             f'credentials_file = "{tmp_path / "absent"}"\n')
    monkeypatch.delenv("SURVEYNAV_NTRIP_USER", raising=False)
    from surveynav.errors import ConfigError

    try:
        load_settings(_with(tmp_path, extra))
        raise AssertionError("an absent credentials file with no environment must be an error")
    except ConfigError as exc:
        assert exc.key == "corrections.credentials_file" and "SURVEYNAV_NTRIP_USER" in str(exc)
    monkeypatch.setenv("SURVEYNAV_NTRIP_USER", "crew")
    monkeypatch.setenv("SURVEYNAV_NTRIP_PASSWORD", "secret")
    settings = load_settings(_with(tmp_path, extra))
    assert settings.corrections.credentials_file is None  # -> load_credentials reads the env
    from surveynav.transports.ntrip import load_credentials

    creds = load_credentials(settings.corrections.credentials_file)
    assert (creds.user, creds.password) == ("crew", "secret")


def test_a_decode_key_without_signals_is_named(tmp_path, capsys):
    path = _config(tmp_path, "/dev/null", str(tmp_path))
    path.write_text(path.read_text().replace('channel = "surveynav-no-such-can"',
                                             'channel = "x"\nmessage = "WheelPulses"'))
    assert cli.main(["run", "--config", str(path), "--check"]) == 2
    assert "key 'wheel.message' = 'WheelPulses': needs signals too" in capsys.readouterr().err


def test_config_files_that_are_not_utf8_toml_are_one_error_line(tmp_path, capsys):
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(b"[imu]\n# 20\xb0 C\n")
    assert cli.main(["run", "--config", str(latin1), "--check"]) == 2
    assert f"{latin1}: not UTF-8 (byte 0xb0 on line 2)" in capsys.readouterr().err
    good = _config(tmp_path, "/dev/null", str(tmp_path))
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + good.read_bytes())  # as Notepad saves it
    assert cli.main(["run", "--config", str(bom), "--check"]) == 0
    capsys.readouterr()
    for folder in (str(tmp_path), ""):
        assert cli.main(["run", "--config", folder, "--check"]) == 2
        assert "is a folder, not a TOML file" in capsys.readouterr().err


def test_an_outputs_point_is_named_and_read_by_the_daemons_settings(tmp_path):
    """[outputs.*] lever_arm_m reaches the outputs' configs through the daemon's settings, and
    the check says where each output reports."""
    path = _config(tmp_path, "/dev/surveynav-no-such-tty", str(tmp_path / "runs"), extra="""
[outputs.gpsd]
enabled = true
lever_arm_m = [1.2, 0.0, -1.5]
[outputs.nmea]
enabled = true
""")
    settings = load_settings(path)
    assert settings.gpsd.lever_arm_m == (1.2, 0.0, -1.5) and settings.nmea.lever_arm_m == (0, 0, 0)
    lines = {x.part: x for x in check_lines(settings)}
    assert "at the point [1.2, 0, -1.5] m (x fwd, y right, z down) from the IMU" in lines["gpsd"].what
    assert "from the IMU" not in lines["nmea"].what
