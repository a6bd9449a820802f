"""The engine end to end on seeded simulated drives: alignment, accuracy, gating counters,
strategy switching, given initialization, measurement timing, history."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from surveynav.errors import FilterError
from surveynav.nav import earth
from surveynav.nav import measurements as ms
from surveynav.nav.engine import Engine, EngineConfig, FilterStep
from surveynav.nav.states import VMS
from surveynav.nav.strapdown import nav_state_from_geodetic
from surveynav.runner import feed_in_time_order
from surveynav.sim.drive import simulate
from surveynav.sim.scenario import load_scenario
from surveynav.types import GnssFix, ImuSample, NavMode, Strategy


@functools.lru_cache(maxsize=2)
def _drive(seed=1):
    return simulate(load_scenario("short"), seed)


def _config(drive, **kw):
    sc = drive.scenario
    return EngineConfig(gnss_lever_arm_b=tuple(sc.gnss.lever_arm_m),
                        vms_lever_arm_b=tuple(sc.vms.lever_arm_m), align_s=30.0, **kw)


def _run(drive, cfg, strategy=Strategy.PROPOSED, gnss=None, start=None):
    """Feed the drive in time order (measurements first on ties); returns (engine, solutions)."""
    eng = Engine(cfg, strategy)
    if start is not None:
        eng.initialize(*start)
    t0 = start[0] if start is not None else -math.inf
    ev = [(s.t, 1, s) for s in drive.imu if s.t > t0]
    ev += [(f.t, 0, f) for f in (drive.gnss if gnss is None else gnss) if f.t > t0]
    ev += [(w.t, 0, w) for w in drive.wheel if w.t > t0]
    ev.sort(key=lambda e: (e[0], e[1]))
    sols = []
    for _, kind, x in ev:
        if kind == 1:
            sols.append(eng.add_imu(x))
        elif isinstance(x, GnssFix):
            eng.add_gnss(x)
        else:
            eng.add_wheel(x)
    return eng, sols


def _horizontal_errors(drive, sols):
    tr = drive.truth
    out = []
    for s in sols:
        if s is None or s.t < drive.motion_start_t:
            continue
        i = tr.index_at(s.t)
        d = earth.ned_offset(tr.lat[i], tr.lon[i], tr.h[i], s.lat, s.lon, s.h)
        out.append(math.hypot(d[0], d[1]))
    return np.array(out)


@functools.lru_cache(maxsize=4)
def _baseline(strategy=Strategy.PROPOSED, windows=()):
    drive = _drive()
    return _run(drive, _config(drive, record_history=True, ins_vms_windows=windows), strategy)


def test_aligns_statically_then_navigates_to_dgps_accuracy():
    drive = _drive()
    eng, sols = _baseline()
    first = next(i for i, s in enumerate(sols) if s is not None)
    assert drive.imu[first].t - drive.imu[0].t == pytest.approx(30.0, abs=0.02)
    assert all(s is None for s in sols[:first])
    assert {s.mode for s in sols[first + 20:]} >= {NavMode.DGPS_INS, NavMode.INS_VMS}
    err = _horizontal_errors(drive, sols)
    assert np.sqrt(np.mean(err ** 2)) < 1.0 and err.max() < 2.5
    tr = drive.truth
    last = sols[-1]
    dh = (last.heading - tr.heading[tr.index_at(last.t)] + math.pi) % (2 * math.pi) - math.pi
    assert abs(dh) < math.radians(0.3)
    assert eng.zupt_counts[0] > 20  # fine alignment on the remaining static period


def test_solution_fields():
    _, sols = _baseline()
    s = sols[-1]
    assert all(x > 0 for x in s.sigma_pos_ned + s.sigma_vel_ned + s.sigma_att)
    assert 0.0 <= s.heading < 2 * math.pi
    assert abs(s.accel_body[2] + 9.8) < 0.2  # standing still at the end
    assert s.innovations.gnss_accepted > 50 and s.innovations.vms_accepted > 300


def test_outlier_fixes_are_rejected_counted_and_harmless():
    drive = _drive()
    gnss = list(drive.gnss)
    bad_t = []
    for k, f in enumerate(gnss):  # 50 m jumps while driving, outside the degraded period
        if round(f.t - drive.start_t) in (71, 77, 83, 89, 95, 131):
            gnss[k] = dataclasses.replace(f, lat=f.lat + 50.0 / earth.A)
            bad_t.append(f.t)
    eng, sols = _run(drive, _config(drive), gnss=gnss)
    clean, _ = _baseline()
    assert eng.stats.gnss_rejected - clean.stats.gnss_rejected == len(bad_t)
    err = _horizontal_errors(drive, sols)
    assert err.max() < 2.5


def test_vms_outliers_are_rejected_and_counted():
    drive = _drive()
    eng = Engine(_config(drive))
    ev = sorted([(s.t, 1, s) for s in drive.imu] + [(f.t, 0, f) for f in drive.gnss]
                + [(w.t, 0, w) for w in drive.wheel], key=lambda e: (e[0], e[1]))
    jumped = 0
    for _, kind, x in ev:
        if kind == 1:
            eng.add_imu(x)
        elif isinstance(x, GnssFix):
            eng.add_gnss(x)
        else:
            if 100.0 < x.t - drive.start_t < 100.6:  # a burst of slip: +30 m of counts
                x = dataclasses.replace(x, count=x.count + 8000)
                jumped += 1
            eng.add_wheel(x)
    assert jumped > 0 and eng.stats.vms_rejected >= 1


def test_previous_reinitializes_at_switches_proposed_does_not():
    drive = _drive()
    ms0 = drive.motion_start_t
    windows = ((ms0 + 30.0, ms0 + 38.0),)
    prev, prev_sols = _baseline(Strategy.PREVIOUS, windows)
    prop, prop_sols = _baseline(Strategy.PROPOSED, windows)
    resets = [st.t for st in prev.history if st.reset]
    assert any(abs(t - (ms0 + 30.0)) < 0.3 for t in resets)  # entering INS/VMS
    assert any(abs(t - (ms0 + 38.0)) < 1.1 for t in resets)  # back to DGPS/INS
    assert not any(st.reset for st in prop.history)
    # previous: VMS estimates restart from zero at the switch; proposed keeps its calibration
    at = next(s for s in prev_sols if s is not None and s.t > ms0 + 30.05)
    assert at.vms_scale_factor == pytest.approx(0.0, abs=1e-3) and at.mode is NavMode.INS_VMS
    before = next(s for s in prop_sols if s is not None and s.t > ms0 + 29.9)
    after = next(s for s in prop_sols if s is not None and s.t > ms0 + 30.05)
    assert abs(after.vms_scale_factor - before.vms_scale_factor) < 1e-4
    assert after.sigma_vms[1] < 0.5 * EngineConfig().vms_scale_sigma
    # previous DGPS/INS mode carries no VMS states at all
    dg = next(st for st in prev.history if st.t > ms0 + 20.0)
    assert np.all(dg.p_post[VMS, :] == 0.0)


def test_given_initialization_starts_at_once():
    drive = _drive()
    tr = drive.truth
    i = tr.index_at(drive.motion_start_t + 20.0)
    start = (tr.t[i], tr.lat[i], tr.lon[i], tr.h[i], tuple(tr.vel_ned[i]), tr.roll[i], tr.pitch[i],
             tr.heading[i])
    eng, sols = _run(drive, _config(drive), start=start)
    assert sols[0] is not None
    err = _horizontal_errors(drive, sols)
    assert np.sqrt(np.mean(err ** 2)) < 1.5


def test_out_of_order_imu_raises():
    drive = _drive()
    eng = Engine(_config(drive))
    tr = drive.truth
    eng.initialize(tr.t[0], tr.lat[0], tr.lon[0], tr.h[0], (0, 0, 0), tr.roll[0], tr.pitch[0], tr.heading[0])
    eng.add_imu(drive.imu[0])
    with pytest.raises(FilterError):
        eng.add_imu(ImuSample(drive.imu[0].t - 0.005, drive.imu[0].dtheta, drive.imu[0].dvel))


def test_fix_between_imu_samples_is_taken_back_along_the_velocity():
    """A fix valid 7 ms before the IMU epoch: predicted from the INS at the fix time, not at t."""
    drive = _drive()
    tr = drive.truth
    i = tr.index_at(drive.motion_start_t + 40.0)
    nav = nav_state_from_geodetic(tr.t[i], tr.lat[i], tr.lon[i], tr.h[i], tr.vel_ned[i], tr.roll[i],
                                  tr.pitch[i], tr.heading[i])
    # the true IMU position 7 ms earlier, by interpolation of the truth
    a = 0.3
    lat = tr.lat[i - 1] + a * (tr.lat[i] - tr.lat[i - 1])
    lon = tr.lon[i - 1] + a * (tr.lon[i] - tr.lon[i - 1])
    h = tr.h[i - 1] + a * (tr.h[i] - tr.h[i - 1])
    dt_back = (1 - a) * (tr.t[i] - tr.t[i - 1])
    y_naive, _, _ = ms.gnss_position(nav, lat, lon, h, (1, 1, 1), (0, 0, 0), 0.0)
    y, _, _ = ms.gnss_position(nav, lat, lon, h, (1, 1, 1), (0, 0, 0), dt_back)
    assert np.linalg.norm(y_naive) > 0.05  # 7 ms at ~10 m/s
    assert np.linalg.norm(y) < 2e-3


def test_fix_velocity_between_imu_samples_is_taken_back_along_the_acceleration():
    """In a 3.3 m/s^2 turn a fix valid 7 ms before the IMU epoch is compared with the INS velocity
    at the fix time: its innovation equals that of a fix at the epoch itself (the engine's own
    acceleration, from the interval's specific force, takes the INS velocity back)."""
    drive = _drive()
    tr = drive.truth
    i = tr.index_at(tr.t[0] + 99.13)  # in the turn of the `short` drive
    eng = Engine(_config(drive))
    j = tr.index_at(drive.motion_start_t - 1.0)
    eng.initialize(tr.t[j], tr.lat[j], tr.lon[j], tr.h[j], tuple(tr.vel_ned[j]), tr.roll[j],
                   tr.pitch[j], tr.heading[j])
    for s in drive.imu:
        if tr.t[j] < s.t <= tr.t[i] + 1e-6:
            eng.add_imu(s)

    def fix_at(k0, a):  # the truth between samples k0 and k0 + 1, a of the way
        lerp = lambda x: x[k0] + a * (x[k0 + 1] - x[k0])  # noqa: E731
        return GnssFix(t=float(lerp(tr.t)), lat=float(lerp(tr.lat)), lon=float(lerp(tr.lon)),
                       h=float(lerp(tr.h)), vel_ned=tuple(map(float, lerp(tr.vel_ned))))

    def vel_innovation(fix):
        block = next(b for b in eng._gnss_blocks(fix, tr.t[i]) if b.kind == "gnss_vel")
        return block.y

    now, back = fix_at(i - 1, 1.0), fix_at(i - 1, 0.3)
    change = np.asarray(now.vel_ned) - np.asarray(back.vel_ned)
    assert np.linalg.norm(change) > 0.02  # 7 ms at 3.3 m/s^2
    assert np.linalg.norm(vel_innovation(back) - vel_innovation(now)) < 0.003


def test_history_holds_what_a_smoother_needs():
    eng, _ = _baseline()
    hist = eng.history
    assert len(hist) > 500 and isinstance(hist[0], FilterStep)
    st = next(s for s in hist if np.any(s.x_post != 0.0))
    assert st.phi.shape == st.q.shape == st.p_prior.shape == st.p_post.shape == (18, 18)
    assert st.x_post.shape == (18,) and st.sensors.shape == (9,)
    assert np.trace(st.p_post) < np.trace(st.p_prior)
    for s in hist[::50]:
        assert np.linalg.eigvalsh(s.p_post).min() > -1e-12
        assert s.t > s.t_prev
    assert all(b.t_prev == pytest.approx(a.t, abs=1e-9) for a, b in zip(hist[:200], hist[1:201]))


def test_odometer_speed_input():
    """An odometer delivering speeds (data sets' odo.txt) instead of encoder counts."""
    from surveynav.nav.engine import OdometerKind
    from surveynav.types import OdometerSpeed

    drive = _drive()
    w = drive.wheel
    mpp = drive.scenario.vms.wheel_circumference_m / drive.scenario.vms.pulses_per_rev
    speeds = [OdometerSpeed(b.t, (b.count - a.count) * mpp / (b.t - a.t)) for a, b in zip(w[:-1], w[1:])]
    eng = Engine(_config(drive, odometer_kind=OdometerKind.SPEED, vms_sigma_m_s=0.1))
    sols = feed_in_time_order(eng, drive.imu, drive.gnss, odometer=speeds)
    assert eng.stats.vms_accepted > 300
    err = _horizontal_errors(drive, sols)
    assert np.sqrt(np.mean(err ** 2)) < 1.0


def test_without_odometer_dgps_outage_is_free_inertial():
    drive = _drive()
    eng, sols = _run(drive, _config(drive, use_vms=False))
    modes = {s.mode for s in sols if s is not None}
    assert NavMode.INS_ONLY in modes and NavMode.INS_VMS not in modes  # the 10 s outage
    assert eng.stats.vms_accepted == 0
    err = _horizontal_errors(drive, sols)
    assert np.sqrt(np.mean(err ** 2)) < 1.5


def test_alignment_restarts_when_the_wheel_turns():
    """A wheel that turns during the static period restarts the alignment window."""
    drive = _drive()
    eng = Engine(_config(drive))
    ev = sorted([(s.t, 1, s) for s in drive.imu] + [(f.t, 0, f) for f in drive.gnss]
                + [(w.t, 0, w) for w in drive.wheel], key=lambda e: (e[0], e[1]))
    first = None
    for _, kind, x in ev:
        if kind == 1:
            if eng.add_imu(x) is not None and first is None:
                first = x.t
        elif isinstance(x, GnssFix):
            eng.add_gnss(x)
        else:
            if abs(x.t - drive.start_t - 10.0) < 1e-6:  # a nudge of the wheel at 10 s
                x = dataclasses.replace(x, count=x.count + 1)
            eng.add_wheel(x)
    assert first - drive.start_t == pytest.approx(40.0, abs=0.1)  # 10 s + align_s


def test_heading_from_gnss_course_when_it_is_unknown():
    """A given start 170 deg off in heading (the EKF alone diverges: 164 m rms, every VMS update
    rejected); the GNSS course restores it."""
    drive = _drive()
    tr = drive.truth
    i = tr.index_at(drive.motion_start_t + 12.0)  # accelerating straight
    start = (tr.t[i], tr.lat[i], tr.lon[i], tr.h[i], tuple(tr.vel_ned[i]), tr.roll[i], tr.pitch[i],
             tr.heading[i] + math.radians(170.0))
    eng, sols = _run(drive, _config(drive, init_heading_sigma_rad=math.radians(90.0)), start=start)
    assert eng.course_inits == 1
    tail = [s for s in sols if s is not None and s.t > start[0] + 30.0]
    dh = [(s.heading - tr.heading[tr.index_at(s.t)] + math.pi) % (2 * math.pi) - math.pi for s in tail]
    assert max(abs(x) for x in dh) < math.radians(0.5)
    err = _horizontal_errors(drive, tail)
    assert np.sqrt(np.mean(err ** 2)) < 1.5 and eng.stats.vms_rejected < 10


def test_a_disturbed_static_period_restarts_the_alignment_instead_of_raising():
    """Samples missing from the static period make the mean specific force wrong (coarse_align
    refuses it with a FilterError): the accumulation restarts, no sample raises, and the engine
    aligns once the data are clean again."""
    drive = _drive()
    eng = Engine(dataclasses.replace(_config(drive), align_s=10.0))
    t0 = drive.imu[0].t
    # one sample in 30 missing over the first 11 s: the mean force is 3 % short at 10 s
    disturbed = [s for k, s in enumerate(drive.imu) if s.t - t0 > 11.0 or k % 30 != 29]
    sols = feed_in_time_order(eng, disturbed, drive.gnss, drive.wheel)  # no FilterError
    assert sols and t0 + 19.9 < sols[0].t < t0 + 21.0  # restarted at 10 s, 10 s more


def test_lost_imu_samples_are_bridged_not_integrated_as_a_free_fall():
    """A lost sample (dropped datagram, bad frame) leaves a 2-interval gap: the next sample's
    increments are extrapolated over it. Integrated as they came, each loss would add about
    g * dt_nominal (0.098 m/s at 100 Hz) of vertical velocity. Free inertial, 10 s of driving,
    one sample in 50 lost: the solution stays within centimetres per second of the full feed."""
    drive = _drive()
    tr = drive.truth
    i = tr.index_at(drive.motion_start_t + 20.0)
    start = (tr.t[i], tr.lat[i], tr.lon[i], tr.h[i], tuple(tr.vel_ned[i]), tr.roll[i], tr.pitch[i],
             tr.heading[i])
    imu = [s for s in drive.imu if start[0] < s.t <= start[0] + 10.0]

    def final(samples):
        eng = Engine(_config(drive))
        eng.initialize(*start)
        sols = [eng.add_imu(s) for s in samples]
        return eng, sols[-1]

    full_eng, full = final(imu)
    lossy_eng, lossy = final([s for k, s in enumerate(imu) if k % 50 != 25])
    assert full_eng.imu_gaps == 0 and lossy_eng.imu_gaps == len(imu) // 50
    dv = np.subtract(lossy.vel_ned, full.vel_ned)
    assert np.max(np.abs(dv)) < 0.02, dv  # unbridged: ~ 20 x 0.098 m/s down
    d = earth.ned_offset(full.lat, full.lon, full.h, lossy.lat, lossy.lon, lossy.h)
    assert np.max(np.abs(d)) < 0.1, d


def test_a_long_imu_gap_restarts_the_filter_instead_of_corrupting_it():
    """5 s without IMU data while driving (a bridge down), and a 3 h jump of the IMU's time
    (a time-stamp fault): neither is integrated from one sample. The filter starts again from
    its attitude and velocity with the initial covariance, keeps producing solutions, never
    raises, and with DGPS the position is back to metres."""
    drive = _drive()
    t_gap = drive.motion_start_t + 40.0
    keep = [s for s in drive.imu if not t_gap < s.t <= t_gap + 5.0]
    gapped = dataclasses.replace(drive, imu=keep)
    eng, sols = _run(gapped, _config(drive))
    assert eng.imu_restarts == 1
    after = [s for s in sols if s is not None and s.t > t_gap + 20.0]
    assert after
    err = _horizontal_errors(drive, after)
    assert np.sqrt(np.mean(err ** 2)) < 3.0

    # the IMU's time jumps 3 h ahead (and stays there): samples go on without an exception
    eng = Engine(_config(drive))
    tr = drive.truth
    i = tr.index_at(drive.motion_start_t + 20.0)
    eng.initialize(tr.t[i], tr.lat[i], tr.lon[i], tr.h[i], tuple(tr.vel_ned[i]), tr.roll[i],
                   tr.pitch[i], tr.heading[i])
    imu = [s for s in drive.imu if tr.t[i] < s.t <= tr.t[i] + 4.0]
    jumped = imu[:200] + [ImuSample(s.t + 10800.0, s.dtheta, s.dvel) for s in imu[200:]]
    out = [eng.add_imu(s) for s in jumped]
    assert eng.imu_restarts == 1 and out[-1] is not None
    assert all(math.isfinite(x) for x in (out[-1].lat, out[-1].lon, out[-1].h))
    d = earth.ned_offset(tr.lat[i], tr.lon[i], tr.h[i], out[-1].lat, out[-1].lon, out[-1].h)
    assert math.hypot(d[0], d[1]) < 100.0  # held where it was, not carried 3 h along


def test_a_good_aligning_fix_makes_the_first_mode_dgps_ins():
    """The fix the static alignment took its position from counts for the mode: with a good
    DGPS fix the first solutions are DGPS/INS (they were INS/VMS until the next fix, a second of
    dead reckoning shown at every start, and under `previous` a re-initialization at that fix);
    with a fix below the quality threshold they are not."""
    import dataclasses

    drive = _drive()
    eng, sols = _baseline(Strategy.PREVIOUS)
    first = next(s for s in sols if s is not None)
    assert first.mode is NavMode.DGPS_INS
    assert not [st.t for st in eng.history if st.reset and st.t < first.t + 5.0]
    # only plain GPS fixes (quality 1) while the config asks for DGPS (2): never DGPS-aided
    plain = [dataclasses.replace(f, quality=1) for f in drive.gnss]
    _, sols = _run(drive, _config(drive), gnss=plain)
    first = next(s for s in sols if s is not None)
    assert first.mode is NavMode.INS_VMS
