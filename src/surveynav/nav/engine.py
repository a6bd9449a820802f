"""The navigation engine: typed samples in, one Solution per IMU sample out.

Kumagai et al. (2002) DGPS/INS/VMS integration: core A's wander-azimuth strapdown INS
(:mod:`surveynav.nav.strapdown`) corrected in closed loop by the 18-state error-state Kalman filter
(:mod:`surveynav.nav.filter`, model in :mod:`surveynav.nav.error_model`, observations in
:mod:`surveynav.nav.measurements`, modes in :mod:`surveynav.nav.modes`). Pure: no I/O, clocks or
threads. The caller feeds samples in time order, measurements before the IMU sample whose time
passes them (docs/interfaces.md).

Timing. A GNSS or VMS measurement valid at ``t_m`` between IMU samples is queued and applied
when the IMU sample with ``t >= t_m`` has been integrated: the covariance is propagated to ``t``,
and the INS prediction is taken back to ``t_m`` (position along the velocity, the VMS mean speed by
linear interpolation). The residual error is about ``a dt^2 / 2`` (< 0.1 mm at 100 Hz) for
position and ``jerk dt^2`` for speed; the error state itself is not moved (it changes by
``A x dt``, parts per million over 10 ms).

Cost. Per IMU sample: the strapdown step on floats, six float accumulations and the Solution.
The covariance is propagated once per ``cov_interval_s`` (0.25 s) or measurement epoch with the
interval's mean specific force and attitude, which tests/nav/test_error_model.py shows is as
accurate as propagating at every sample.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FilterError
from ..types import GnssFix, ImuSample, InnovationStats, NavMode, OdometerSpeed, Solution, Strategy
from ..types import WheelTicks
from . import align, earth
from . import error_model as em
from . import measurements as ms
from .engine_config import EngineConfig, OdometerKind
from .engine_setup import initial_p_diag, process_noise, static_alignment_p_diag
from .engine_updates import EngineUpdates
from .filter import ErrorStateFilter, FilterStep
from .modes import ModeLogic, StillDetector, observations, reinitializes
from .states import N_STATES, VMS, S
from .strapdown import Mechanization, nav_state_from_geodetic
from .vms import VmsConditioner, VmsObs

__all__ = ["Engine", "EngineConfig", "OdometerKind", "FilterStep"]

_TWO_PI = 2.0 * math.pi
_TURN_RAD = 0.5 * math.pi  # rad, rotation of one manoeuvre (a 90 deg turn)
_MANOEUVRE_M_S = 10.0  # m/s, velocity change of one manoeuvre
# An IMU interval longer than this many nominal ones means samples were lost (a dropped
# datagram, a frame with a bad checksum): the increments are extrapolated over it (add_imu).
# 1.5 leaves room for time-stamp jitter; a lost sample makes it 2.
IMU_GAP_FACTOR = 1.5
IMU_DT_BLOCK = 256  # samples over which the nominal interval (their smallest) is taken
# s: the longest gap bridged so; a longer one (the bridge or the port was down, or the IMU's time
# jumped) cannot be integrated from one sample: the engine restarts there (add_imu)
IMU_BRIDGE_MAX_S = 0.1
# s: up to this long a restart carries the position along the last velocity; beyond it the gap
# is more likely a fault of the IMU's time than a drive, and the position is kept
IMU_RESTART_CARRY_S = 10.0
RESTART_TILT_SIGMA_RAD = math.radians(5.0)  # roll/pitch sigma after such a restart


class Engine(EngineUpdates):
    """Kumagai 2002 DGPS/INS/VMS navigation; see the module docstring and docs/filter.md.

    Attributes
    ----------
    mode : NavMode, the current navigation mode.
    stats : InnovationStats, counters of accepted/rejected updates and the last NIS.
    history : list[FilterStep] | None, one record per covariance step (``record_history``).
    nav : NavState | None, the strapdown state (None while aligning).
    """

    def __init__(self, config: EngineConfig, strategy: Strategy = Strategy.PROPOSED) -> None:
        self.config = config
        self.strategy = Strategy(strategy)
        self.mode = NavMode.ALIGNING
        self.stats = InnovationStats()
        self.history: list[FilterStep] | None = [] if config.record_history else None
        self.nav = None
        self._mech = Mechanization()
        self._qc = process_noise(config)
        self._p0 = initial_p_diag(config)
        self._filter = ErrorStateFilter(self._p0, config.gate_probability)
        self._a = em.new_a(config.bias_tau_s, config.vms_tau_s)
        self._sensors = [0.0] * 9  # applied: eps_a, eps_s, eps_p, b (3) m/s^2, d (3) rad/s
        self._logic = ModeLogic(config.gnss_timeout_s, config.ins_vms_windows)
        self._still = StillDetector(config.still_window_s, config.still_gyro_rad_s,
                                    config.still_accel_m_s2)
        self._vms_in = VmsConditioner(config.vms_update_interval_s, config.pulses_per_rev,
                                      config.wheel_circumference_m)
        self._gnss_q: list[GnssFix] = []
        self._vms_q: list[VmsObs] = []
        self._next_due = math.inf
        self._last_fix: GnssFix | None = None
        self._align_sum = [0.0] * 6
        self._align_t0: float | None = None
        self._t = None
        # Nominal IMU interval (s): the smallest of the previous block of IMU_DT_BLOCK samples
        # and of this block so far (see add_imu on lost samples).
        self._dt_nominal = math.inf
        self._dt_block_min = math.inf
        self._dt_block_n = 0
        self.imu_gaps = 0  # IMU intervals longer than IMU_GAP_FACTOR nominal: samples were lost
        self.imu_restarts = 0  # gaps longer than IMU_BRIDGE_MAX_S: the filter started again
        self._reset_accumulators()
        # (t, wheel velocity in b, C_nb floats, v_n) at the start of the current VMS interval
        self._u_b_last: tuple[float, tuple, list, tuple] | None = None
        self._last_zupt_t = -math.inf
        self._last_gnss_t = -math.inf
        self._moved = False
        self._rate = (0.0, 0.0, 0.0)
        self._f_b = (0.0, 0.0, 0.0)  # m/s^2, the last sample's corrected specific force
        self.gnss_vel_counts = [0, 0]  # accepted, rejected velocity blocks
        self.zupt_counts = [0, 0]  # accepted, rejected zero-velocity updates
        self.course_inits = 0  # headings taken from the GNSS course (COURSE_INIT_SIGMA_RAD)
        self._cache_outputs()

    # ------------------------------------------------------------------ initialization ----------
    def initialize(self, t: float, lat: float, lon: float, h: float, vel_ned, roll: float,
                   pitch: float, heading: float) -> None:
        """Start from a given IMU state (rad, m, m/s NED, rad) at GPS time ``t``; no alignment."""
        self.nav = nav_state_from_geodetic(t, lat, lon, h, vel_ned, roll, pitch, heading)
        self._start(t, initial_p_diag(self.config))
        self._moved = math.hypot(vel_ned[0], vel_ned[1]) > 0.5

    def _start(self, t: float, p0) -> None:
        self._p0 = np.asarray(p0, dtype=float)
        self._filter.reset(self._p0, self._active(NavMode.INS_VMS))
        self._t = t
        self._mech.reset()
        self._reset_accumulators()
        self.mode = NavMode.ALIGNING  # until the first filter cycle names the mode
        self._cache_outputs()

    def _align_step(self, s: ImuSample) -> None:
        """Accumulate the static period; align once ``align_s`` has passed and a fix is known.

        A turning wheel or a mean specific force far from 1 g (the vehicle was not at rest)
        restarts the accumulation instead of producing a wrong attitude.
        """
        if self._align_t0 is None or self._still.wheel_moved_t > self._align_t0:
            self._align_t0 = self._t if self._t is not None else s.t
            self._align_sum = [0.0] * 6
        a = self._align_sum
        for i in range(3):
            a[i] += s.dtheta[i]
            a[i + 3] += s.dvel[i]
        self._t = s.t
        span = s.t - self._align_t0
        fix = self._last_fix
        if span < self.config.align_s or fix is None:
            return
        rate = [x / span for x in a[:3]]
        force = [x / span for x in a[3:]]
        try:
            roll, pitch, heading = align.coarse_align(rate, force, fix.lat)
        except (ValueError, FilterError):  # not at rest (or at a pole): start the static period again
            self._align_t0 = None
            return
        nav = nav_state_from_geodetic(s.t, fix.lat, fix.lon, fix.h, (0.0, 0.0, 0.0), roll, pitch, heading)
        lever_n = nav.mat_nb @ np.asarray(self.config.gnss_lever_arm_b, dtype=float)
        dx = np.zeros(N_STATES)
        dx[S.DRX], dx[S.DRY], dx[S.DH] = lever_n[0], lever_n[1], lever_n[2]
        em.correct_nav(nav, dx)  # antenna -> IMU: the IMU is -lever_n from the antenna
        self.nav = nav
        self._start(s.t, static_alignment_p_diag(self.config, span, fix.lat))
        # The fix the position came from counts for the mode, as a fix used as a measurement
        # does: a good one makes the first mode DGPS/INS, not INS/VMS until the next fix (a
        # second of dead reckoning reported at every start; under `previous` also a
        # re-initialization at that next fix).
        self._register_fix(fix)

    # ------------------------------------------------------------------ inputs -----------------
    def add_gnss(self, f: GnssFix) -> None:
        """Queue a fix; it is applied when the IMU sample whose time passes ``f.t`` arrives."""
        self._last_fix = f
        if self.nav is not None:
            self._gnss_q.append(f)
            self._next_due = min(self._next_due, f.t)

    def add_wheel(self, w: WheelTicks) -> None:
        """Queue cumulative encoder pulses (``odometer_kind`` COUNTS)."""
        obs, moved = self._vms_in.wheel(w)
        self._vms_seen(w.t, obs, moved)

    def add_odometer(self, o: OdometerSpeed) -> None:
        """Queue a forward-speed reading (``odometer_kind`` SPEED)."""
        obs, moved = self._vms_in.odometer(o)
        self._vms_seen(o.t, obs, moved)

    def _vms_seen(self, t: float, obs: VmsObs | None, moved: bool) -> None:
        if not self.config.use_vms:
            return
        self._logic.vms_seen(t)
        if moved:
            self._still.wheel_moved(t)
            self._moved = True
        if obs is not None and self.nav is not None:
            self._vms_q.append(obs)
            self._next_due = min(self._next_due, obs.t)

    # ------------------------------------------------------------------ the IMU path -----------
    def add_imu(self, s: ImuSample) -> Solution | None:
        """Integrate one IMU sample and apply the measurements it passes; its Solution, or None
        while aligning."""
        if self.nav is None:
            self._align_step(s)
            return None
        t = s.t
        dt = t - self._t
        if not dt > 0.0:
            if dt == 0.0 and self._t == self.nav.t:
                return None  # a duplicate of the initial epoch
            raise FilterError(f"IMU sample at {t!r} is not after the previous one at {self._t!r}")
        if dt > IMU_BRIDGE_MAX_S:
            return self._restart_after_gap(t, dt)
        self._t = t
        sen = self._sensors
        th, dv = s.dtheta, s.dvel
        if dt < self._dt_block_min:
            self._dt_block_min = dt
            if dt < self._dt_nominal:
                self._dt_nominal = dt
        self._dt_block_n += 1
        if self._dt_block_n >= IMU_DT_BLOCK:
            self._dt_nominal, self._dt_block_min, self._dt_block_n = self._dt_block_min, math.inf, 0
        if dt > IMU_GAP_FACTOR * self._dt_nominal:
            # Samples were lost: this one's increments cover only its own nominal interval, not
            # the gap before it (integrated as they are, gravity would act over dt against one
            # interval's specific force: g * dt_nominal of false velocity per lost sample).
            # The rate and specific force are taken as constant over the gap.
            k = dt / self._dt_nominal
            th = (th[0] * k, th[1] * k, th[2] * k)
            dv = (dv[0] * k, dv[1] * k, dv[2] * k)
            self.imu_gaps += 1
        gx, gy, gz = th[0] - sen[6] * dt, th[1] - sen[7] * dt, th[2] - sen[8] * dt
        ax, ay, az = dv[0] - sen[3] * dt, dv[1] - sen[4] * dt, dv[2] - sen[5] * dt
        self._mech.step(self.nav, (gx, gy, gz), (ax, ay, az), dt)
        self._sgx += gx
        self._sgy += gy
        self._sgz += gz
        self._sax += ax
        self._say += ay
        self._saz += az
        self._acc_t += dt
        if self._acc_t >= self._cov_dt or t >= self._next_due:
            self._cycle(t)
        return self._solution(t, gx / dt, gy / dt, gz / dt, ax / dt, ay / dt, az / dt)

    def _restart_after_gap(self, t: float, dt: float) -> None:
        """No IMU data for ``dt`` > IMU_BRIDGE_MAX_S: nothing says how the vehicle moved, so
        the filter starts again at ``t`` from what it had (attitude, velocity; the position
        carried along the velocity for gaps up to IMU_RESTART_CARRY_S), with the initial
        covariance, so that the next fixes are taken in whole instead of gated out; the sensor
        error estimates are kept. Counted in ``imu_restarts``; the sample itself is not used.
        Integrated as it came, the one sample over seconds (or hours, a time-stamp fault)
        corrupted the state for good."""
        self.imu_restarts += 1
        lat, lon, h, vel, roll, pitch, heading, _wander = self.nav.readout()
        speed = math.hypot(vel[0], vel[1])
        if dt <= IMU_RESTART_CARRY_S:
            r_n, r_e = earth.radii(lat)
            lat += vel[0] * dt / (r_n + h)
            lon += vel[1] * dt / ((r_e + h) * math.cos(lat))
            h -= vel[2] * dt
            reach = speed * dt  # m the vehicle may be off the carried position
        else:
            vel = (0.0, 0.0, 0.0)  # more likely a time fault than hours at this speed
            reach = speed * IMU_RESTART_CARRY_S
        # What the gap leaves unknown: the position within the distance driven, the velocity to
        # the speed, the heading entirely (a turn): a heading sigma above COURSE_INIT_SIGMA_RAD
        # makes the next moving fix set it from the GNSS course (engine_updates._course_init).
        p0 = initial_p_diag(self.config)
        for i in (S.DRX, S.DRY, S.DH):
            p0[i] = max(p0[i], (reach + 1.0) ** 2)
        for i in (S.DVX, S.DVY, S.DVZ):
            p0[i] = max(p0[i], (speed + 1.0) ** 2)
        p0[S.DTZ] = max(p0[S.DTZ], math.pi ** 2)
        for i in (S.DTX, S.DTY):  # roll and pitch change with the road over a gap too
            p0[i] = max(p0[i], RESTART_TILT_SIGMA_RAD ** 2)
        self.nav = nav_state_from_geodetic(t, lat, lon, h, vel, roll, pitch, heading)
        self._start(t, p0)
        self._moved = speed > 0.5
        self._dt_nominal, self._dt_block_min, self._dt_block_n = math.inf, math.inf, 0
        return None

    def _set_next_due(self) -> None:
        """Earliest queued measurement time (inf if none): one float compare per IMU sample."""
        g = self._gnss_q[0].t if self._gnss_q else math.inf
        v = self._vms_q[0].t if self._vms_q else math.inf
        self._next_due = min(g, v)

    def _reset_accumulators(self) -> None:
        self._sgx = self._sgy = self._sgz = self._sax = self._say = self._saz = 0.0
        self._acc_t = 0.0
        self._cov_dt = self.config.cov_interval_s - 1e-6
        self._c_start = list(self.nav._c) if self.nav is not None else None  # core A's floats

    # ------------------------------------------------------------------ one filter cycle -------
    def _cycle(self, t: float) -> None:
        """Propagate P over the accumulated interval, switch modes, update, feed back, record."""
        t_prev = t - self._acc_t
        phi, qd = self._propagate()
        fixes, vms = self._take_due(t)
        self._set_next_due()
        reset = self._update_mode(t)
        if fixes and observations(self.strategy, self.mode).gnss:
            self._course_init(fixes)
        held = self._hold_unknown_heading()
        p_prior = self._filter.P.copy() if self.history is not None else None
        dx = self._measure(t, fixes, vms)
        self._release_heading(held)
        if dx is not None:
            self._feedback(dx)
        if vms:  # the start of the next VMS interval
            nav = self.nav
            self._u_b_last = (t, ms.wheel_velocity_b(nav, self._rate, self.config.vms_lever_arm_b),
                              list(nav._c), tuple(nav._v))
        if self.history is not None:
            self.history.append(FilterStep(
                t, t_prev, phi, qd, p_prior, self._filter.P.copy(),
                np.zeros(N_STATES) if dx is None else dx, self.nav.copy(),
                np.array(self._sensors), reset))
        self._reset_accumulators()
        self._cache_outputs()

    def _propagate(self):
        """P over the accumulated interval with its mean attitude and specific force; the applied
        sensor estimates decay as their Markov model says (eq. (4)), so the residuals stay Markov."""
        cfg = self.config
        nav, dt = self.nav, self._acc_t
        cm = [0.5 * (a + b) for a, b in zip(self._c_start, nav._c)]
        sx, sy, sz = self._sax, self._say, self._saz
        nx = cm[0] * sx + cm[1] * sy + cm[2] * sz
        ny = cm[3] * sx + cm[4] * sy + cm[5] * sz
        nz = cm[6] * sx + cm[7] * sy + cm[8] * sz
        em.build_a(self._a, nav, (nx / dt, ny / dt, nz / dt), cm)
        phi, qd = em.discretize(self._a, self._qc, dt)
        # unmodelled scale factor and misalignment (Kumagai 2002 Table 1; no states for them) as
        # noise growing with the interval's rotation and kinematic velocity change; the variance
        # per rad (per m/s) is set so that one manoeuvre -- a 90 deg turn (a 10 m/s speed change)
        # -- accumulates the variance of a constant error of that size (docs/filter.md)
        sm2 = cfg.imu_scale_misalign_sigma ** 2
        rot = math.sqrt(self._sgx ** 2 + self._sgy ** 2 + self._sgz ** 2)
        nz += earth.GAMMA_E * dt  # remove gravity (to 0.5 %, plenty for a noise level)
        diag = qd.reshape(-1)[::N_STATES + 1]  # a view of the diagonal
        diag[5:8] += sm2 * rot * _TURN_RAD  # DTX..DTZ
        diag[2:5] += sm2 * math.sqrt(nx * nx + ny * ny + nz * nz) * _MANOEUVRE_M_S  # DVX..DVZ
        self._filter.propagate(phi, qd)
        decay_b = math.exp(-dt / cfg.bias_tau_s)
        decay_v = math.exp(-dt / cfg.vms_tau_s)
        sen = self._sensors
        for i in range(3):
            sen[i] *= decay_v
        for i in range(3, 9):
            sen[i] *= decay_b
        self._still.feed(self._t, rot / dt, sx / dt, sy / dt, sz / dt)
        return phi, qd

    def _active(self, mode: NavMode) -> np.ndarray:
        active = np.ones(N_STATES, dtype=bool)
        if not observations(self.strategy, mode).vms_states:
            active[VMS] = False
        return active

    def _update_mode(self, t: float) -> bool:
        """Name the mode; under ``previous`` a switch re-initializes (returns True then)."""
        new = self._logic.mode(t)
        old, self.mode = self.mode, new
        if new is old:
            return False
        if reinitializes(self.strategy, old, new):
            # the paper's previous method (Fig. 1): a new state set, P and VMS estimates restarted
            self._sensors[0:3] = [0.0, 0.0, 0.0]
            self._filter.reset(self._p0, self._active(new))
            self._u_b_last = None
            return True
        self._filter.set_active(self._active(new))
        return False
