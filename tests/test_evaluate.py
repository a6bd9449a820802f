"""evaluate(): known errors in, known figures out."""

import math

import numpy as np
import pytest

from surveynav.evaluate import evaluate, motion_start
from surveynav.sim.drive import Truth
from surveynav.sim.trajectory import radii_np
from surveynav.solution_io import read_solutions_csv, write_solutions_csv
from surveynav.types import NavMode, Solution

LAT0, LON0, H0 = math.radians(35.0), math.radians(136.0), 50.0


def _truth(n=1001, dt=0.1, speed=10.0, still=100):
    t = 1000.0 + np.arange(n) * dt
    v = np.where(np.arange(n) < still, 0.0, speed)
    north = np.concatenate([[0.0], np.cumsum(v[1:] * dt)])
    r_n, _ = radii_np(np.array([LAT0]))
    vel = np.column_stack([v, np.zeros(n), np.zeros(n)])
    z = np.zeros(n)
    return Truth(t=t, lat=LAT0 + north / r_n[0], lon=z + LON0, h=z + H0, vel_ned=vel, roll=z, pitch=z, heading=z)


def _solutions(truth, err_ned):
    r_n, r_e = radii_np(truth.lat)
    out = []
    for i in range(truth.t.size):
        dn, de, dd = err_ned[i]
        out.append(Solution(t=float(truth.t[i]), lat=float(truth.lat[i] + dn / (r_n[i] + H0)),
                            lon=float(truth.lon[i] + de / ((r_e[i] + H0) * math.cos(truth.lat[i]))),
                            h=float(H0 - dd), vel_ned=(0.0, 0.0, 0.0), roll=0.0, pitch=0.0, heading=0.0,
                            sigma_pos_ned=(1.0, 1.0, 1.0), sigma_vel_ned=(0.1, 0.1, 0.1),
                            sigma_att=(0.0, 0.0, 0.0), mode=NavMode.DGPS_INS))
    return out


def test_constant_error_3_4_5():
    tr = _truth()
    err = np.tile([3.0, 4.0, -2.0], (tr.t.size, 1))
    err[:100] = 100.0  # standing still: not part of the evaluation
    r = evaluate(_solutions(tr, err), tr)
    assert r["motion_start_t"] == pytest.approx(tr.t[100])
    assert r["horizontal_rms_m"] == pytest.approx(5.0, rel=1e-6)
    assert r["vertical_rms_m"] == pytest.approx(2.0, rel=1e-6)
    assert r["cep50_m"] == pytest.approx(5.0, rel=1e-6)
    assert r["outages"] == [] and r["outage_max_horizontal_rms_m"] == 0.0


def test_rms_median_and_outage_maxima():
    tr = _truth(still=0)
    n = tr.t.size
    hor = np.arange(n) % 10  # 0..9 m east, repeating: rms sqrt(28.5), median 4.5
    err = np.column_stack([np.zeros(n), hor, np.zeros(n)]).astype(float)
    err[300:400, 1] = np.linspace(0.0, 20.0, 100)  # a drift inside the first outage (t0 + 30..40 s)
    r = evaluate(_solutions(tr, err), tr, outages=((30.0, 40.0), (60.0, 70.0)), motion_start_t=tr.t[0],
                 t0=tr.t[0])
    base = np.concatenate([hor[:300], np.linspace(0.0, 20.0, 100), hor[400:]])
    assert r["horizontal_rms_m"] == pytest.approx(math.sqrt(np.mean(base**2)), rel=1e-6)
    assert r["cep50_m"] == pytest.approx(np.median(base), rel=1e-6)
    assert [o["max_horizontal_error_m"] for o in r["outages"]] == pytest.approx([20.0, 9.0], rel=1e-6)
    assert r["outage_max_horizontal_rms_m"] == pytest.approx(math.sqrt((400 + 81) / 2), rel=1e-6)


def test_motion_start_from_speed():
    tr = _truth(still=250)
    assert motion_start(tr) == pytest.approx(tr.t[250])


def test_solution_csv_round_trip(tmp_path):
    tr = _truth(n=20)
    sols = _solutions(tr, np.tile([1.0, -2.0, 0.5], (20, 1)))
    path = tmp_path / "s.csv"
    write_solutions_csv(path, sols)
    back = read_solutions_csv(path)
    assert path.read_text().splitlines()[0].startswith("t_gps_s,lat_deg,lon_deg,h_m,vn_m_s")
    assert len(back) == 20 and back[5].mode is NavMode.DGPS_INS
    assert back[5].lat == pytest.approx(sols[5].lat, abs=1e-12) and back[5].h == pytest.approx(sols[5].h, abs=1e-4)


def test_sparse_truth_in_a_curve_is_interpolated_with_velocity():
    """A 1 Hz truth of a 40 m circle at 10 m/s: Hermite interpolation is good to millimetres."""
    from surveynav.evaluate import truth_at
    t = np.arange(0.0, 20.0, 0.01)
    w = 10.0 / 40.0
    north, east = 40.0 * np.sin(w * t), 40.0 * (1.0 - np.cos(w * t))
    vel = np.column_stack([10.0 * np.cos(w * t), 10.0 * np.sin(w * t), np.zeros_like(t)])
    r_n, r_e = radii_np(np.array([LAT0]))
    lat = LAT0 + north / (r_n[0] + H0)
    lon = LON0 + east / ((r_e[0] + H0) * math.cos(LAT0))
    z = np.zeros_like(t)
    fine = Truth(t=t, lat=lat, lon=lon, h=z + H0, vel_ned=vel, roll=z, pitch=z, heading=z)
    k = slice(0, None, 100)
    sparse = Truth(t=t[k], lat=lat[k], lon=lon[k], h=z[k] + H0, vel_ned=vel[k], roll=z[k], pitch=z[k], heading=z[k])
    la, lo, _ = truth_at(sparse, t[:1901])
    err = np.hypot((la - lat[:1901]) * r_n[0], (lo - lon[:1901]) * r_e[0] * math.cos(LAT0))
    assert err.max() < 0.005
    la, lo, h = truth_at(fine, t[5:7])
    assert la == pytest.approx(lat[5:7], abs=1e-15) and h == pytest.approx([H0, H0])


def _moded(modes, t0=100.0, dt=0.5):
    """Solutions at t0, t0 + dt, ... in the given modes (only .t and .mode matter here)."""
    from types import SimpleNamespace

    return [SimpleNamespace(t=t0 + i * dt, mode=m) for i, m in enumerate(modes)]


def test_unaided_spans_from_the_modes_whatever_the_cause():
    from surveynav.evaluate import unaided_spans

    A, D, V, I = NavMode.ALIGNING, NavMode.DGPS_INS, NavMode.INS_VMS, NavMode.INS_ONLY
    sols = _moded([A, A, V, D, D, V, V, I, D, V])  # t = 100.0, 100.5, ...
    spans = unaided_spans(sols, t0=90.0)
    assert spans == [
        {"start_s": 11.0, "end_s": 11.5, "duration_s": 0.5, "modes": ["INS_VMS"]},  # before the 1st fix
        {"start_s": 12.5, "end_s": 14.0, "duration_s": 1.5, "modes": ["INS_ONLY", "INS_VMS"]},
        {"start_s": 14.5, "end_s": 14.5, "duration_s": 0.0, "modes": ["INS_VMS"]},  # open at the end
    ]
    assert unaided_spans(_moded([A, D, D]), 0.0) == [] and unaided_spans([], 0.0) == []


def test_window_warnings_name_windows_outside_the_navigation():
    from surveynav.evaluate import window_warnings

    A, D = NavMode.ALIGNING, NavMode.DGPS_INS
    sols = _moded([A] * 20 + [D] * 81, t0=0.0, dt=1.0)  # navigating from 20 s to 100 s
    assert window_warnings([(30.0, 60.0), (20.0, 100.0)], sols, 0.0) == []
    before, cut_start, cut_end, after, both = window_warnings(
        [(0.0, 10.0), (10.0, 40.0), (90.0, 120.0), (101.0, 130.0), (5.0, 200.0)], sols, 0.0)
    assert before.startswith("window 0:10 s ends before the navigation starts (at 20.0 s")
    assert cut_start.startswith("window 10:40 s starts before the navigation does (at 20.0 s")
    assert cut_end.startswith("window 90:120 s ends after the last solution (at 100.0 s)")
    assert after.startswith("window 101:130 s starts after the last solution (at 100.0 s")
    assert "starts before" in both and "ends after" in both
    assert window_warnings([(0.0, 1.0)], _moded([A, A]), 0.0) == [
        "window 0:1 s: there is no navigating solution at all"]
