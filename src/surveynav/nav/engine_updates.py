"""The measurement side of the engine: due measurements -> gated blocks -> update -> feedback,
and the per-sample Solution. A mixin of :class:`surveynav.nav.engine.Engine` (split for size)."""

from __future__ import annotations

import math

import numpy as np

from ..types import GnssFix, InnovationStats, Solution, new_solution
from . import earth
from . import error_model as em
from . import measurements as ms
from .filter import Block
from .modes import dgps_good, observations
from .states import S

_TWO_PI = 2.0 * math.pi
# rad: above this heading sigma the EKF's small-angle linearization is no longer trustworthy
# (a 5 deg error leaves 0.4 % in sin/cos), so the heading is taken from the GNSS course instead
COURSE_INIT_SIGMA_RAD = math.radians(5.0)
# Above this heading sigma the heading is unknown (the engine restarted after a long IMU gap):
# the course is taken even in a turn, and until then fixes do not update the heading.
HEADING_UNKNOWN_SIGMA_RAD = math.radians(30.0)

class EngineUpdates:
    """Methods of Engine that deal with measurements and outputs (see engine.py for the state)."""

    # ------------------------------------------------------------------ due measurements -------
    def _take_due(self, t: float):
        """Pop the queued fixes and VMS observations valid at or before t; register the fixes."""
        fixes = []
        while self._gnss_q and self._gnss_q[0].t <= t:
            f = self._gnss_q.pop(0)
            if self._register_fix(f):
                fixes.append(f)
            if f.vel_ned is not None and math.hypot(f.vel_ned[0], f.vel_ned[1]) > 1.0:
                self._moved = True
        vms = []
        while self._vms_q and self._vms_q[0].t <= t:
            vms.append(self._vms_q.pop(0))
        return fixes, vms

    def _register_fix(self, f: GnssFix) -> bool:
        """Tell the mode logic of a fix; True if it is good DGPS usable as a measurement now."""
        cfg = self.config
        good = dgps_good(f, cfg.gnss_min_quality, cfg.gnss_max_pdop,
                         cfg.gnss_max_correction_age_s, cfg.gnss_min_sats)
        return self._logic.usable(f.t, good)

    def _course_init(self, fixes) -> None:
        """Heading from the GNSS course when it is too uncertain for the EKF's linearization
        (sigma above ``COURSE_INIT_SIGMA_RAD``: an IMU that cannot gyrocompass): on the first fix
        with a velocity, driving straight at >= 5 m/s, attitude and velocity are turned about the
        vertical onto the course and their covariance restarted (sideslip allowance 1 deg)."""
        P = self._filter.P
        if P[S.DTZ, S.DTZ] <= COURSE_INIT_SIGMA_RAD ** 2:
            return
        unknown = P[S.DTZ, S.DTZ] > HEADING_UNKNOWN_SIGMA_RAD ** 2
        for f in fixes:
            # Not in a turn, unless the heading is unknown (a restart after an IMU gap): the
            # course is then far better than nothing, the car's sideslip a degree or two.
            if f.vel_ned is None or (abs(self._rate[2]) > 0.05 and not unknown):  # rad/s
                continue
            speed = math.hypot(f.vel_ned[0], f.vel_ned[1])
            if speed < 5.0:
                continue
            nav = self.nav
            turn = math.atan2(f.vel_ned[1], f.vel_ned[0]) - nav.euler()[2]
            turn = (turn + math.pi) % _TWO_PI - math.pi
            nav.rotate_attitude_n((0.0, 0.0, turn))
            alpha = nav.wander()
            ca, sa = math.cos(alpha), math.sin(alpha)
            vn, ve, vd = f.vel_ned
            nav.vel_n = (ca * vn + sa * ve, -sa * vn + ca * ve, vd)
            sv = f.sigma_vel_ned if f.sigma_vel_ned is not None else self.config.gnss_sigma_vel_m_s
            for i, var in ((S.DTZ, (max(sv[0], sv[1]) / speed) ** 2 + math.radians(1.0) ** 2),
                           (S.DVX, sv[0] ** 2), (S.DVY, sv[1] ** 2), (S.DVZ, sv[2] ** 2)):
                P[i, :] = 0.0
                P[:, i] = 0.0
                P[i, i] = var
            self.course_inits += 1
            return

    def _hold_unknown_heading(self) -> float | None:
        """While the heading is unknown (no course yet: too slow, or INS/VMS only), keep it out
        of this cycle's update: its row and column of P are zeroed, so that the gain leaves it
        alone (neither a fix nor the VMS, whose linearization about a heading tens of degrees
        off is meaningless, may collapse its variance about a wrong value before the course sets
        it). Returns the variance to put back after the update (:meth:`_release_heading`)."""
        P = self._filter.P
        var = P[S.DTZ, S.DTZ]
        if var <= HEADING_UNKNOWN_SIGMA_RAD ** 2:
            return None
        P[S.DTZ, :] = 0.0
        P[:, S.DTZ] = 0.0
        return float(var)

    def _release_heading(self, var: float | None) -> None:
        if var is not None:
            self._filter.P[S.DTZ, S.DTZ] = var

    def _measure(self, t: float, fixes, vms) -> np.ndarray | None:
        """Build, gate and apply the blocks the current mode observes; returns dx or None."""
        obs = observations(self.strategy, self.mode)
        blocks = []
        if obs.gnss:
            for f in fixes:
                blocks += self._gnss_blocks(f, t)
        if obs.vms:
            for o in vms:
                b = self._vms_block(o, t)
                if b is not None:
                    blocks.append(b)
        cfg = self.config
        if cfg.zupt and t - self._last_zupt_t >= cfg.zupt_interval_s - 1e-6 and self._is_still(t):
            self._last_zupt_t = t
            y, H, R = ms.zero_velocity(self.nav, cfg.zupt_sigma_m_s)
            blocks.append(Block(y, H, R, "zupt"))
        if not blocks:
            return None
        dx, results = self._filter.gated_update(blocks)
        for b, (ok, nis) in zip(blocks, results):
            self._count(b.kind, ok, nis)
        return dx

    def _gnss_blocks(self, f, t: float) -> list[Block]:
        cfg = self.config
        sigma = f.sigma_ned if f.sigma_ned is not None else cfg.gnss_sigma_pos_m
        y, H, R = ms.gnss_position(self.nav, f.lat, f.lon, f.h, sigma, cfg.gnss_lever_arm_b, t - f.t)
        if cfg.gnss_pos_correlation_s > 0.0:
            R = R * self._correlation_inflation(f.t)
        blocks = [Block(y, H, R, "gnss")]
        if cfg.gnss_use_velocity and f.vel_ned is not None:
            sv = f.sigma_vel_ned if f.sigma_vel_ned is not None else cfg.gnss_sigma_vel_m_s
            nav = self.nav
            accel_n = nav.mat_nb @ np.asarray(self._f_b)  # kinematic: specific force + gravity
            accel_n[2] += earth.gravity(nav.lat(), nav.h)
            y, H, R = ms.gnss_velocity(nav, f.vel_ned, sv, cfg.gnss_lever_arm_b, self._rate,
                                       accel_n, t - f.t)
            blocks.append(Block(y, H, R, "gnss_vel"))
        return blocks

    def _correlation_inflation(self, t_fix: float) -> float:
        """Variance factor (1 + r) / (1 - r), r = exp(-dt / tau): the information that fixes dt
        apart carry about an error of correlation time tau (no DGPS error states in Table 2)."""
        dt = min(max(t_fix - self._last_gnss_t, 1e-3), 1e3)
        self._last_gnss_t = t_fix
        r = math.exp(-dt / self.config.gnss_pos_correlation_s)
        return (1.0 + r) / (1.0 - r)

    def _vms_block(self, o, t: float) -> Block | None:
        """VMS block; the mean over (t0, t] interpolates the wheel velocity linearly in time."""
        cfg = self.config
        u_start = start = None
        w_end = 1.0
        if o.mean:
            last = self._u_b_last
            if last is None or abs(last[0] - o.t0) > 0.05 or t <= last[0]:
                return None  # no start value to average with (first interval, gap or reset)
            ts, u_start, c_start, v_start = last
            start = (c_start, v_start)
            w_end = (0.5 * (o.t0 + o.t) - ts) / (t - ts)
        eps = self._sensors[0:3]
        y, H, R = ms.vms(self.nav, o.speed, eps, self._rate, cfg.vms_lever_arm_b, cfg.vms_sigma_m_s,
                         cfg.vms_nhc_sigma_m_s, u_b_start=u_start, w_end=w_end, nav_start=start)
        return Block(y, H, R, "vms")

    def _is_still(self, t: float) -> bool:
        if t - self._still.wheel_moved_t < self._still.window_s:
            return False  # cheap test first: the wheel turned recently
        if not self._still.still(t):
            return False
        if t - self._logic.last_vms_t < 1.0 or not self._moved:
            return True  # a live wheel that has not turned, or not yet driven at all
        f = self._last_fix
        return (f is not None and f.vel_ned is not None and t - f.t < 2.0
                and math.hypot(f.vel_ned[0], f.vel_ned[1]) < 0.2)

    # ------------------------------------------------------------------ feedback / counters ----
    def _feedback(self, dx: np.ndarray) -> None:
        """Closed loop: nav errors into the INS, sensor errors into the applied estimates."""
        d = dx.tolist()
        em.correct_nav(self.nav, d)
        sen = self._sensors
        for i in range(9):
            sen[i] += d[9 + i]

    def _count(self, kind: str, ok: bool, nis: float) -> None:
        st = self.stats
        if kind == "vms":
            self.stats = InnovationStats(st.gnss_accepted, st.gnss_rejected, st.vms_accepted + ok,
                                         st.vms_rejected + (not ok), st.last_gnss_nis, nis)
        elif kind == "gnss":
            self.stats = InnovationStats(st.gnss_accepted + ok, st.gnss_rejected + (not ok),
                                         st.vms_accepted, st.vms_rejected, nis, st.last_vms_nis)
        elif kind == "gnss_vel":
            self.gnss_vel_counts[0 if ok else 1] += 1
        else:
            self.zupt_counts[0 if ok else 1] += 1

    # ------------------------------------------------------------------ outputs ----------------
    def _cache_outputs(self) -> None:
        """Sigmas (P rotated into NED), VMS and bias estimates: recomputed once per filter cycle."""
        P = self._filter.P
        d = [v if v > 0.0 else 0.0 for v in P.diagonal().tolist()]  # round-off can't crash sqrt
        pxy, vxy, txy = float(P[0, 1]), float(P[2, 3]), float(P[5, 6])
        nav = self.nav
        alpha, yaw = 0.0, 0.0
        if nav is not None:
            c = nav._c  # core A's float attitude rows
            alpha, yaw = nav.wander(), math.atan2(c[3], c[0])
        self._sig_pos = _rotated_sigmas(d[0], pxy, d[1], alpha) + (math.sqrt(d[S.DH]),)
        self._sig_vel = _rotated_sigmas(d[2], vxy, d[3], alpha) + (math.sqrt(d[S.DVZ]),)
        # roll and pitch errors: the tilt about the levelled body x and y axes (yaw in n)
        self._sig_att = _rotated_sigmas(d[5], txy, d[6], -yaw) + (math.sqrt(d[S.DTZ]),)
        sen = self._sensors
        self._sig_vms = (math.sqrt(d[S.EPS_A]), math.sqrt(d[S.EPS_S]), math.sqrt(d[S.EPS_P]))
        self._acc_b = (sen[3], sen[4], sen[5])
        self._gyr_b = (sen[6], sen[7], sen[8])

    def _solution(self, t, gx, gy, gz, ax, ay, az) -> Solution:
        """The Solution at t from the strapdown floats (core A's NavState internals, for speed)."""
        nav = self.nav
        c, p, v = nav._c, nav._p, nav._v
        lat = math.atan2(-p[8], math.hypot(p[2], p[5]))
        lon = math.atan2(-p[5], -p[2])
        alpha = math.atan2(-p[7], p[6])
        ca, sa = math.cos(alpha), math.sin(alpha)
        s6 = c[6] if -1.0 <= c[6] <= 1.0 else math.copysign(1.0, c[6])
        self._rate = (gx, gy, gz)
        self._f_b = (ax, ay, az)
        sen = self._sensors
        return new_solution(
            t, lat, lon, nav.h, (ca * v[0] - sa * v[1], sa * v[0] + ca * v[1], v[2]),
            math.atan2(c[7], c[8]), -math.asin(s6), (math.atan2(c[3], c[0]) + alpha) % _TWO_PI,
            self._sig_pos, self._sig_vel, self._sig_att, self.mode, sen[1], sen[0], sen[2],
            self._sig_vms, self._acc_b, self._gyr_b, alpha, (ax, ay, az), (gx, gy, gz), self.stats)


def _rotated_sigmas(pxx: float, pxy: float, pyy: float, angle: float) -> tuple[float, float]:
    """1-sigma along the axes of a 2x2 covariance rotated by ``angle`` (rad): ``R P R^T`` diagonal
    with ``R = [[cos, -sin], [sin, cos]]``."""
    ca, sa = math.cos(angle), math.sin(angle)
    a = ca * ca * pxx - 2.0 * ca * sa * pxy + sa * sa * pyy
    b = sa * sa * pxx + 2.0 * ca * sa * pxy + ca * ca * pyy
    return math.sqrt(max(a, 0.0)), math.sqrt(max(b, 0.0))
