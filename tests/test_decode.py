"""``surveynav decode``: output format checked exactly against the expected files of each capture."""

import datetime as dt
import json
import math
import re
from pathlib import Path

import pytest

from surveynav import cli
from surveynav.protocols import rtcm
from surveynav.protocols.nmea_build import fix_to_nmea
from surveynav.types import FixQuality, GnssFix

ROOT = Path(__file__).parents[1]
DATA = ROOT / "tests" / "data"
SUMMARY = re.compile(r'^\{"type": "summary", "records": \d+, "bad_frames": \d+, "bytes": \d+\}$')


def decode(capsys, *argv):
    rc = cli.main(["decode", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out.splitlines(), err


def expected(path):
    return [line for line in path.read_text().splitlines() if not line.startswith("#")]


@pytest.mark.parametrize("fmt, capture", [("xsens", "xsens/capture.bin"), ("kvh", "kvh/capture.bin"),
                                          ("ch10", "ch10/capture.ch10")])
def test_imu_captures(capsys, fmt, capture):
    path = DATA / capture
    rc, lines, err = decode(capsys, fmt, path)
    assert rc == 0 and err == ""
    assert lines == expected(path.with_name("capture.expected.jsonl"))
    assert SUMMARY.match(lines[-1])
    imu = json.loads(lines[0])
    assert list(imu)[:8] == ["type", "source", "counter", "time_ns", "dtheta", "dvel", "status", "missed"]
    assert imu["type"] == "imu" and imu["source"] == fmt


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_can_logs(capsys, suffix):
    path = DATA / "can" / f"encoder{suffix}"
    rc, lines, _ = decode(capsys, "can", path, "--dbc", ROOT / "drivers" / "wheel-encoder.dbc",
                          "--message", "WheelEncoder")
    assert rc == 0 and lines == expected(path.with_name(path.name + ".expected.jsonl"))
    first = json.loads(lines[0])
    assert list(first) == ["type", "t", "id", "signals"] and first["id"] == 0x621
    assert set(first["signals"]) == {"PulseCount", "Direction", "Status", "RollingCounter"}
    assert json.loads(lines[-1]) == {"type": "summary", "records": 60, "bad_frames": 0, "bytes": 482}


def test_ch10_with_another_map_mounting(capsys, tmp_path):
    text = (ROOT / "drivers" / "ins-1553.toml").read_text().replace("yaw_deg = 0.0", "yaw_deg = 90.0")
    config = tmp_path / "ins.toml"
    config.write_text(text)
    _, plain, _ = decode(capsys, "ch10", DATA / "ch10" / "capture.ch10")
    rc, rotated, _ = decode(capsys, "ch10", DATA / "ch10" / "capture.ch10", "--config", config)
    a, b = json.loads(plain[3])["dvel"], json.loads(rotated[3])["dvel"]
    assert rc == 0 and b[1] == pytest.approx(a[0], abs=1e-12) and b[0] == pytest.approx(-a[1], abs=1e-12)


def test_nmea_one_record_per_epoch(capsys, tmp_path):
    fixes = [GnssFix(t=0.0, lat=math.radians(35.1 + 1e-5 * i), lon=math.radians(139.2), h=50.0,
                     quality=FixQuality.DGPS, num_sats=9, pdop=1.8, hdop=0.9, alt_msl=10.0,
                     utc=dt.datetime(2026, 12, 1, 3, 0, i, tzinfo=dt.timezone.utc)) for i in range(3)]
    path = tmp_path / "gnss.nmea"
    path.write_bytes(b"".join(fix_to_nmea(f) for f in fixes) + b"$GPGGA,garbage*00\r\n")
    rc, lines, _ = decode(capsys, "nmea", path)
    recs = [json.loads(line) for line in lines]
    assert rc == 0 and len(recs) == 4 and SUMMARY.match(lines[-1])
    assert recs[-1]["records"] == 3 and recs[-1]["bad_frames"] == 1 and recs[-1]["bytes"] == path.stat().st_size
    assert recs[2]["utc"] == "2026-12-01T03:00:02Z" and recs[2]["lat"] == pytest.approx(35.10002)
    for r in recs[:3]:
        assert r["type"] == "gnss_fix"
        assert {"utc", "lat", "lon", "alt_msl", "fix_quality", "num_sats", "pdop", "hdop"} <= set(r)


def test_rtcm3_frames(capsys, tmp_path):
    path = tmp_path / "corr.rtcm3"
    bad = bytearray(rtcm.build_1005(7, (1.0, 2.0, 3.0)))
    bad[-1] ^= 1
    path.write_bytes(rtcm.build_1005(7, (-3.9e6, 3.3e6, 3.7e6)) + b"junk" + bytes(bad)
                     + rtcm.build_msm4(7, 1000, [1, 2, 3]))
    rc, lines, _ = decode(capsys, "rtcm3", path)
    recs = [json.loads(line) for line in lines]
    assert rc == 0 and [r.get("msg_type") for r in recs[:2]] == [1005, 1074]
    assert recs[-1] == {"type": "summary", "records": 2, "bad_frames": 1, "bytes": path.stat().st_size}


def test_errors_exit_2_with_a_message(capsys, tmp_path):
    log = DATA / "can" / "encoder.log"
    rc, lines, err = decode(capsys, "can", log)
    assert rc == 2 and lines == [] and "--dbc" in err
    rc, _, err = decode(capsys, "can", log, "--dbc", ROOT / "drivers" / "wheel-encoder.dbc", "--message", "Nope")
    assert rc == 2 and "Nope" in err
    rc, _, err = decode(capsys, "xsens", tmp_path / "missing.bin")
    assert rc == 2 and "missing.bin" in err
    bad_map = tmp_path / "ins.toml"
    bad_map.write_text("[bridge]\nchanel_id = 3\n")
    rc, _, err = decode(capsys, "ch10", DATA / "ch10" / "capture.ch10", "--config", bad_map)
    assert rc == 2 and "bridge.chanel_id" in err


def test_can_vehicle_dbc_asc(capsys, tmp_path):
    import can
    import cantools

    dbc = ROOT / "drivers" / "vehicle-vw-example.dbc"
    spec = cantools.database.load_file(str(dbc)).get_message_by_name("WheelSpeeds")
    path = tmp_path / "vehicle.asc"
    with can.Logger(str(path)) as log:
        for i in range(3):
            data = spec.encode({"Speed_FL": 10.0 * i, "Speed_FR": 10.0 * i, "Speed_RL": 7.5 * i,
                                "Speed_RR": 0.0})
            log.on_message_received(can.Message(timestamp=100.0 + 0.01 * i, arbitration_id=spec.frame_id,
                                                data=data, is_extended_id=False))
        log.on_message_received(can.Message(timestamp=100.05, arbitration_id=spec.frame_id,
                                            data=b"\x01", is_extended_id=False))  # too short
    rc, lines, _ = decode(capsys, "can", path, "--dbc", dbc, "--message", "WheelSpeeds")
    recs = [json.loads(line) for line in lines]
    assert rc == 0 and [r["t"] for r in recs[:3]] == pytest.approx([0.0, 0.01, 0.02])
    assert recs[2]["signals"] == pytest.approx({"Speed_FL": 20.0, "Speed_FR": 20.0, "Speed_RL": 15.0,
                                                "Speed_RR": 0.0}, abs=0.0075)  # km/h, 0.0075 LSB
    assert recs[-1] == {"type": "summary", "records": 3, "bad_frames": 1, "bytes": 25}


def test_the_default_message_map_is_where_an_install_puts_drivers():
    """Outside a checkout `decode ch10` finds the map where pyproject.toml's data-files install
    drivers/ (<prefix>/share/surveynav/drivers)."""
    import sys
    import tomllib
    from pathlib import Path

    from surveynav.commands import decode

    root = Path(__file__).resolve().parents[1]
    files = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["data-files"]
    installed = decode._MAP_PLACES[1]
    folder = installed.parent.relative_to(Path(sys.prefix)).as_posix()
    assert f"drivers/{installed.name}" in files[folder]
    assert all((root / f).is_file() for f in files[folder])


def test_config_is_refused_where_it_means_nothing(tmp_path, capsys):
    from surveynav import cli

    capture = tmp_path / "x.bin"
    capture.write_bytes(b"\0" * 10)
    assert cli.main(["decode", "kvh", str(capture), "--config", "map.toml"]) == 2
    assert "--config" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", ["rtcm3", "ch10", "xsens", "nmea"])
def test_a_capture_of_another_format_is_pointed_out(capsys, tmp_path, fmt):
    """Random bytes decode to nothing: the summary says 0 records and stderr asks whether the
    file is of that format at all (before: a silent 0)."""
    noise = tmp_path / "noise.bin"
    noise.write_bytes(bytes((i * 73 + 11) % 256 for i in range(4000)))
    rc, lines, err = decode(capsys, fmt, noise)
    assert rc == 0 and json.loads(lines[-1])["records"] == 0
    assert f"no {fmt} record in the 4000 bytes of noise.bin" in err
    rc, _, err = decode(capsys, "nmea", DATA / "nmea" / next(p.name for p in (DATA / "nmea").glob("*.nmea")))
    assert "warning" not in err
