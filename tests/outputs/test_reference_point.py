"""Outputs at a point other than the IMU: the lever arm of the gpsd and NMEA outputs and of
`export --lever-arm`."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from surveynav.cli import main
from surveynav.config import load_toml
from surveynav.errors import ConfigError
from surveynav.nav.earth import ned_offset
from surveynav.nav.rotation import dcm_from_euler
from surveynav.outputs.gpsd_server import GpsdConfig, GpsdServer, _Client
from surveynav.outputs.nmea_out import NmeaConfig, NmeaOutput
from surveynav.outputs.reference_point import at_point
from surveynav.solution_io import read_solutions_csv

from .conftest import T0, make_fix, make_solution
from .test_gpsd_server import _Buffered


def _east_bound(t: float = T0):
    """A car heading due east at 10 m/s, level, turning left at 0.1 rad/s."""
    sol = make_solution(t, track_deg=90.0)
    return replace(sol, roll=0.0, pitch=0.0, heading=math.pi / 2, rate_body=(0.0, 0.0, -0.1))


def test_a_point_ahead_above_and_to_the_right_of_the_imu():
    sol = _east_bound()
    moved = at_point(sol, (2.0, 0.5, -1.0))  # 2 m forward, 0.5 m right, 1 m up
    d = ned_offset(sol.lat, sol.lon, sol.h, moved.lat, moved.lon, moved.h)
    # heading east: forward is east, right is south, up is -down
    assert d == pytest.approx([-0.5, 2.0, -1.0], abs=1e-6)
    # w x l with w = (0, 0, -0.1) and l = (2, 0.5, -1): (0.05, -0.2, 0) in the body, i.e. 0.05
    # m/s east and 0.2 m/s north (body x east, body y south)
    dv = np.subtract(moved.vel_ned, sol.vel_ned)
    # (less the Earth's and the transport rate's share: 2 m x 1e-4 rad/s, 0.2 mm/s)
    assert dv == pytest.approx([0.2, 0.05, 0.0], abs=3e-4)
    assert (moved.roll, moved.heading, moved.sigma_vel_ned) == (sol.roll, sol.heading,
                                                                 sol.sigma_vel_ned)
    assert at_point(sol, (0.0, 0.0, 0.0)) is sol


def test_roll_turns_a_lever_arm_to_the_right_downwards():
    """Roll positive right side down (x fwd, y right, z down): heading north, rolled 10 deg,
    the point 2 m to the right is 2 cos 10 east and 2 sin 10 below the IMU."""
    sol = replace(make_solution(T0, track_deg=0.0), roll=math.radians(10.0), pitch=0.0,
                  heading=0.0, rate_body=(0.0, 0.0, 0.0))
    moved = at_point(sol, (0.0, 2.0, 0.0))
    d = ned_offset(sol.lat, sol.lon, sol.h, moved.lat, moved.lon, moved.h)
    assert d == pytest.approx([0.0, 2 * math.cos(math.radians(10)), 2 * math.sin(math.radians(10))],
                              abs=1e-6)


def test_a_standing_car_stands_at_every_point():
    """At rest the gyros measure the Earth's rotation; the Earth's rotation does not move a
    point of the car relative to the Earth (it gave 0.7 mm/s at 10 m)."""
    from surveynav.nav.earth import earth_rate_ned
    from surveynav.nav.rotation import dcm_from_euler as c_nb

    sol = replace(make_solution(T0, speed=0.0), roll=0.01, pitch=-0.02, heading=1.0)
    w_ib = c_nb(sol.roll, sol.pitch, sol.heading).T @ np.asarray(earth_rate_ned(sol.lat))
    moved = at_point(replace(sol, rate_body=tuple(w_ib)), (10.0, -5.0, 2.0))
    assert np.abs(np.subtract(moved.vel_ned, sol.vel_ned)).max() < 1e-9


def test_the_attitude_error_turns_the_lever_arm_into_position_error():
    """Heading north, 10 m ahead, heading sigma 0.01 rad: 0.1 m more east sigma; the
    IMU's 0.4 m and that add in quadrature; north grows only by the pitch sigma's share."""
    sol = replace(make_solution(T0, track_deg=0.0), roll=0.0, pitch=0.0, heading=0.0,
                  sigma_pos_ned=(0.3, 0.4, 0.5), sigma_att=(0.0, 0.002, 0.01))
    moved = at_point(sol, (10.0, 0.0, 0.0))
    assert moved.sigma_pos_ned == pytest.approx((0.3, math.hypot(0.4, 0.1), math.hypot(0.5, 0.02)),
                                                abs=1e-9)


def test_pitch_and_roll_turn_the_lever_arm():
    sol = replace(_east_bound(), pitch=math.radians(10.0), rate_body=(0.0, 0.0, 0.0))
    d = ned_offset(sol.lat, sol.lon, sol.h, *(lambda m: (m.lat, m.lon, m.h))(
        at_point(sol, (3.0, 0.0, 0.0))))
    # nose up 10 deg: the point 3 m ahead is 3 cos 10 east and 3 sin 10 up
    assert d == pytest.approx([0.0, 3 * math.cos(math.radians(10)),
                               -3 * math.sin(math.radians(10))], abs=1e-6)


def _section(tmp_path, text: str, name: str):
    path = tmp_path / "c.toml"
    path.write_text(text)
    return load_toml(path).section("outputs").section(name)


def test_the_outputs_lever_arm_is_read_and_checked(tmp_path):
    good = _section(tmp_path, "[outputs.nmea]\nlever_arm_m = [1.0, 0, -2]\n", "nmea")
    assert NmeaConfig.from_toml(good).lever_arm_m == (1.0, 0.0, -2.0)
    for bad, words in (("[1.0, 2.0]", "3 numbers"), ("[0, 0, 500]", "within 100 m"),
                       ("[0, 0, inf]", "finite")):
        section = _section(tmp_path, f"[outputs.gpsd]\nlever_arm_m = {bad}\n", "gpsd")
        with pytest.raises(ConfigError, match=words) as err:
            GpsdConfig.from_toml(section)
        assert "outputs.gpsd.lever_arm_m" in str(err.value)


def test_gpsd_and_nmea_report_the_configured_point():
    """The TPV, the NMEA output's GGA and gpsd's NMEA watch all carry the moved position."""
    import pynmeagps

    lever = (2.0, 0.5, -1.0)
    sol, fix = _east_bound(T0 + 1.0), make_fix(T0 + 1.0)
    want = at_point(sol, lever)
    nmea = NmeaOutput(NmeaConfig(port=None, lever_arm_m=lever))
    got = []
    nmea._send = got.append  # what would go to the sinks and clients
    nmea.publish(sol, fix)
    gga = next(pynmeagps.NMEAReader.parse(line) for line in got[0].split(b"\r\n")
               if line[3:6] == b"GGA")
    assert gga.lat == pytest.approx(math.degrees(want.lat), abs=2e-9)
    assert gga.lon == pytest.approx(math.degrees(want.lon), abs=2e-9)
    assert abs(math.degrees(want.lon - sol.lon)) > 1e-5  # 2 m east: well above the resolution
    plain = NmeaOutput(NmeaConfig(port=None))
    server = GpsdServer(GpsdConfig(port=0, lever_arm_m=lever), nmea_sentences=plain.sentences)
    watcher = _Client(_Buffered())  # type: ignore[arg-type]
    watcher.watch = watcher.nmea = True  # gpspipe -r
    server._clients.add(watcher)
    server.publish(sol, fix)
    watched = next(pynmeagps.NMEAReader.parse(line) for line in
                   bytes(watcher.writer.data).split(b"\r\n") if line[3:6] == b"GGA")
    assert (watched.lat, watched.lon) == (gga.lat, gga.lon)
    tpv = server._latest.tpv
    assert tpv["lat"] == pytest.approx(math.degrees(want.lat), abs=1e-9)
    assert tpv["altHAE"] == pytest.approx(want.h, abs=1e-3)
    assert tpv["velN"] == pytest.approx(want.vel_ned[0], abs=1e-3)


def test_export_at_a_lever_arm(tmp_path, capsys):
    from surveynav.dataset import write_dataset
    from surveynav.sim.drive import simulate
    from surveynav.sim.scenario import load_scenario

    folder = tmp_path / "ds"
    write_dataset(simulate(load_scenario("short"), seed=5, duration_s=90.0), folder)
    for name, extra in (("imu", []), ("lidar", ["--lever-arm=-1.5,0,-2"])):
        assert main(["export", str(folder), "--format", "csv", "--out", str(tmp_path / f"{name}.csv"),
                     "--interval", "1", "--no-progress", *extra]) == 0
    imu, lidar = (read_solutions_csv(tmp_path / f"{n}.csv") for n in ("imu", "lidar"))
    assert len(imu) == len(lidar) > 20
    for a, b in zip(imu[::5], lidar[::5]):
        d = ned_offset(a.lat, a.lon, a.h, b.lat, b.lon, b.h)
        # 1.5 m behind the IMU and 2 m above it, turned by the attitude (CSV: 1e-10 deg, 0.1 mm)
        level = (-1.5 * math.cos(a.heading), -1.5 * math.sin(a.heading))
        assert np.hypot(d[0] - level[0], d[1] - level[1]) < 2.0 * abs(math.sin(a.pitch)) + 0.03
        assert d == pytest.approx(dcm_from_euler(a.roll, a.pitch, a.heading) @ [-1.5, 0.0, -2.0],
                                  abs=1e-3)
    # from a `process` CSV, which has no body rates: the position moves, the velocity cannot
    csv = tmp_path / "process.csv"
    assert main(["process", str(folder), "--out", str(csv), "--no-progress"]) == 0
    assert main(["export", str(csv), "--format", "csv", "--out", str(tmp_path / "p.csv"),
                 "--lever-arm=0,10,0"]) == 0
    assert "no body rates" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        main(["export", str(folder), "--format", "csv", "--out", str(tmp_path / "x.csv"),
              "--lever-arm", "1,2"])
    assert stop.value.code == 2
