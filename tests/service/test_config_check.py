"""`surveynav run --config FILE --check`: a valid config is described part by part, with
warnings for what is absent on this machine now; an invalid one exits 2 naming file, key and
value; neither starts the daemon."""

import os
from pathlib import Path

from surveynav import cli
from surveynav.service.config_check import check_lines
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
    assert f"warning: {tmp_path / 'afile'} is not a folder: no raw log" in out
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

    monkeypatch.setattr("surveynav.service.config_check.os.access", access)
    lines = {x.part: x for x in check_lines(load_settings(
        _config(tmp_path, "/dev/null", str(locked / "logs" / "run"))))}
    assert asked == [locked]
    assert lines["log"].warning.startswith(f"cannot write in {locked} as this user")
