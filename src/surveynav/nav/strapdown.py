"""Wander-azimuth strapdown mechanization on WGS84: attitude, velocity, position matrix and height.

The algorithm is Savage's (*Strapdown Inertial Navigation Integration Algorithm Design*, Part 1:
Attitude Algorithms, and Part 2: Velocity and Position Algorithms, J. Guidance, Control and Dynamics
21(1) and 21(2), 1998; also in his *Strapdown Analytics*, 2nd ed. 2000) with the two-sample
(previous-interval) coning and sculling corrections, written for this project's frames
(:mod:`surveynav.conventions`: b = x fwd/y right/z down, n = wander azimuth with z down and
rho_z = 0). Titterton & Weston (*Strapdown Inertial Navigation Technology*, 2nd ed. 2004, ch. 3
and 11) and Groves (*Principles of GNSS, Inertial and Multisensor Integrated Navigation Systems*,
2nd ed. 2013, ch. 5) give the same equations in other notations. References are to those
chapters and papers as a whole: equation numbers were not checked against the printed texts.

One step over (t_{m-1}, t_m] with increments ``alpha = dtheta`` and ``nu = dvel`` (b frame):

attitude
    ``phi = alpha + (alpha_{m-1} x alpha) / 12`` (coning), ``zeta = (omega_ie^n + rho^n) dt``,
    ``mat_nb <- exp(-[zeta x]) mat_nb exp([phi x])`` (Savage 1998 Part 1; T&W ch. 11).
velocity
    ``dv_b = nu + (alpha x nu) / 2 + alpha x (alpha x nu) / 6``
    ``+ (alpha_{m-1} x nu + nu_{m-1} x alpha) / 12``
    (rotation, its second-order term, sculling), ``dv_n = (I - [zeta x] / 2) mat_nb dv_b`` and
    ``vel_n <- vel_n + dv_n + (g^n - (2 omega_ie^n + rho^n) x vel_mid) dt`` (Savage 1998 Part 2).
position
    ``mat_en <- mat_en exp([xi x])`` with ``xi = rho(vel_avg) dt`` and the trapezoidal
    ``vel_avg = (vel_{m-1} + vel_m) / 2``; ``h <- h - vz_avg dt`` (Savage 1998 Part 2).

The second-order rotation term is not in Savage's algorithm; it is the next term of
``int_0^T exp([omega tau x]) f dtau = nu + alpha x nu / 2 + alpha x (alpha x nu) / 6 + O(alpha^3)``
(constant rate and specific force over the interval), kept because under angular vibration it
rectifies into a bias larger than the sculling term itself (see tests/nav/test_strapdown.py).

The transport rate in the wander frame is ``rho = J F_c v_h`` (``J = [[0, 1], [-1, 0]]``, i.e.
``rho = (f12 vx + f22 vy, -(f11 vx + f12 vy), 0)``; docs/filter.md section 1) with the horizontal
curvature matrix ``F_c`` built from the third row of ``mat_en`` without trigonometry and without a
singularity at the poles (Savage's wander-azimuth formulation); Earth rate is
``omega_ie^n = OMEGA_IE * mat_en[2]``.

Performance: one step costs a few microseconds because the state is held as Python floats and
the step is straight-line :mod:`math` code (numpy costs about 1 us per call on 3-vectors). The
numpy views of the state (:attr:`NavState.mat_nb` ...) are built on demand and are copies.
"""

from __future__ import annotations

import math

import numpy as np

from . import earth, rotation

_OMEGA = earth.OMEGA_IE
_TWO_PI = 2.0 * math.pi
_TWELFTH = 1.0 / 12.0  # two-sample coning/sculling coefficient (Savage 1998 Parts 1, 2)
_SIXTH = 1.0 / 6.0


class NavState:
    """The strapdown navigation state (mutable; one per engine). SI units, frames of ``conventions``.

    Attributes
    ----------
    t : float
        GPS s of the state.
    h : float
        m, ellipsoidal height.
    mat_nb : ndarray (3, 3)
        b -> n attitude DCM (property: a *copy*; assign a whole matrix to set it).
    mat_en : ndarray (3, 3)
        n -> e position matrix, wander angle included (property, copy; assign to set).
    vel_n : ndarray (3,)
        m/s in the wander frame n (property, copy; ``state.vel_n += dv`` works).

    Internally the matrices are row-major 9-lists of floats (``_c`` = mat_nb, ``_p`` = mat_en) and
    the velocity a 3-list (``_v``) so that :class:`Mechanization` runs on plain floats. The engine's
    per-sample Solution reads these lists directly for speed, so their layout is part of the
    contract within ``nav`` (outside it, use the properties and methods).
    """

    __slots__ = ("t", "h", "_c", "_p", "_v")

    def __init__(self, t: float, mat_nb, mat_en, h: float, vel_n) -> None:
        self.t = float(t)
        self.h = float(h)
        self.mat_nb = mat_nb
        self.mat_en = mat_en
        self.vel_n = vel_n

    # ----- numpy views -------------------------------------------------------------------------
    @property
    def mat_nb(self) -> np.ndarray:
        return np.array(self._c).reshape(3, 3)

    @mat_nb.setter
    def mat_nb(self, value) -> None:
        self._c = np.asarray(value, dtype=float).reshape(9).tolist()

    @property
    def mat_en(self) -> np.ndarray:
        return np.array(self._p).reshape(3, 3)

    @mat_en.setter
    def mat_en(self, value) -> None:
        self._p = np.asarray(value, dtype=float).reshape(9).tolist()

    @property
    def vel_n(self) -> np.ndarray:
        return np.array(self._v)

    @vel_n.setter
    def vel_n(self, value) -> None:
        self._v = np.asarray(value, dtype=float).reshape(3).tolist()

    def __repr__(self) -> str:
        roll, pitch, heading = self.euler()
        vn, ve, vd = self.vel_ned().tolist()
        return (f"NavState(t={self.t:.3f}, lat={math.degrees(self.lat()):.8f} deg, "
                f"lon={math.degrees(self.lon()):.8f} deg, h={self.h:.3f} m, "
                f"vel_ned=({vn:.3f}, {ve:.3f}, {vd:.3f}) m/s, rph=({math.degrees(roll):.4f}, "
                f"{math.degrees(pitch):.4f}, {math.degrees(heading):.4f}) deg, "
                f"wander={math.degrees(self.wander()):.4f} deg)")

    def copy(self) -> "NavState":
        """An independent copy (for perturbation tests and the filter's bookkeeping)."""
        new = object.__new__(NavState)
        new.t, new.h = self.t, self.h
        new._c, new._p, new._v = list(self._c), list(self._p), list(self._v)
        return new

    # ----- geodetic read-outs ------------------------------------------------------------------
    def lat(self) -> float:
        """Geodetic latitude, rad. The n-frame down axis in ECEF is
        ``mat_en[:, 2] = -(cos(lat) cos(lon), cos(lat) sin(lon), sin(lat))``."""
        p = self._p
        return math.atan2(-p[8], math.hypot(p[2], p[5]))

    def lon(self) -> float:
        """Longitude, rad in (-pi, pi] (undefined at the poles, where it returns some value)."""
        p = self._p
        return math.atan2(-p[5], -p[2])

    def wander(self) -> float:
        """Wander angle alpha, rad: x_n = cos(alpha) north + sin(alpha) east.

        From the up (ECEF z) components of x_n and y_n: ``mat_en[2] = cos(lat) (cos a, -sin a, *)``.
        """
        p = self._p
        return math.atan2(-p[7], p[6])

    def _cos_sin_wander(self) -> tuple[float, float]:
        """(cos a, sin a) of the wander angle straight from ``mat_en[2]`` (see :meth:`wander`)."""
        p = self._p
        r = math.hypot(p[6], p[7])
        return p[6] / r, -p[7] / r

    def mat_gn(self) -> np.ndarray:
        """DCM n -> geographic NED (3, 3): a rotation by the wander angle about down."""
        ca, sa = self._cos_sin_wander()
        return np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])

    def vel_ned(self) -> np.ndarray:
        """Velocity (3,) m/s in north, east, down."""
        ca, sa = self._cos_sin_wander()
        vx, vy, vz = self._v
        return np.array([ca * vx - sa * vy, sa * vx + ca * vy, vz])

    def euler(self) -> tuple[float, float, float]:
        """(roll, pitch, heading) rad of b with respect to NED; heading true, in [0, 2 pi).

        ``mat_gb = Rz(alpha) mat_nb`` shares its last row with mat_nb, and its heading is mat_nb's
        plus alpha (formulas of :func:`rotation.euler_from_dcm`, on floats).
        """
        c = self._c
        p = self._p
        roll = math.atan2(c[7], c[8])
        pitch = math.atan2(-c[6], math.hypot(c[7], c[8]))
        heading = (math.atan2(c[3], c[0]) + math.atan2(-p[7], p[6])) % _TWO_PI
        return roll, pitch, heading

    def readout(self) -> tuple:
        """Everything a :class:`~surveynav.types.Solution` needs, as floats, in one cheap call:
        ``(lat, lon, h, (vn, ve, vd), roll, pitch, heading, wander)`` (rad, m, m/s)."""
        ca, sa = self._cos_sin_wander()
        vx, vy, vz = self._v
        roll, pitch, heading = self.euler()
        return (self.lat(), self.lon(), self.h, (ca * vx - sa * vy, sa * vx + ca * vy, vz),
                roll, pitch, heading, self.wander())

    # ----- wander-frame Earth quantities (for the error model) ---------------------------------
    def curvature(self) -> tuple[float, float, float]:
        """Horizontal curvature matrix ``F_c = [[f11, f12], [f12, f22]]`` of the n frame, 1/m.

        ``f11 = sin^2 a / (R_E + h) + cos^2 a / (R_N + h)`` is the curvature along x_n, ``f22`` the
        one along y_n (sin and cos swapped) and ``f12 = sin a cos a (1/(R_E+h) - 1/(R_N+h))``. Built
        from ``mat_en[2]`` (:func:`earth.wander_curvature`): no trigonometry, no polar singularity
        (Savage). Transport rate: ``rho = (f12 vx + f22 vy, -(f11 vx + f12 vy), 0)``.
        """
        return earth.wander_curvature(self._p[6], self._p[7], self._p[8], self.h)

    def radii_n(self) -> tuple[float, float]:
        """``(R_x, R_y) = (1/f11, 1/f22)``: radii of curvature along x_n and y_n (height included), m.

        These are the paper's R_x, R_y; with alpha != 0 the off-diagonal ``f12`` of
        :meth:`curvature` is also non-zero (it vanishes when alpha is 0 or 90 deg).
        """
        f11, _, f22 = self.curvature()
        return 1.0 / f11, 1.0 / f22

    def transport_rate(self) -> np.ndarray:
        """rho_n = omega_en^n (3,) rad/s, z component 0 by construction of the wander frame."""
        f11, f12, f22 = self.curvature()
        vx, vy, _ = self._v
        return np.array([f12 * vx + f22 * vy, -(f11 * vx + f12 * vy), 0.0])

    def earth_rate_n(self) -> np.ndarray:
        """omega_ie^n (3,) rad/s = mat_en^T (0, 0, OMEGA_IE)."""
        p = self._p
        return np.array([_OMEGA * p[6], _OMEGA * p[7], _OMEGA * p[8]])

    def gravity_n(self) -> np.ndarray:
        """Normal gravity vector (3,) m/s^2 in n: ``(0, 0, g(lat, h))`` (z down)."""
        return np.array([0.0, 0.0, earth.gravity(self.lat(), self.h)])

    # ----- correction primitives (the filter decides the error definitions and signs) ----------
    def rotate_attitude_n(self, rotvec_n) -> None:
        """``mat_nb <- exp([rotvec_n x]) @ mat_nb``: rotate the body attitude about n-frame axes, rad."""
        self.mat_nb = rotation.rotvec_to_dcm(rotvec_n) @ self.mat_nb

    def rotate_position_n(self, rotvec_n) -> None:
        """``mat_en <- mat_en @ exp([rotvec_n x])``: turn the n frame (position and wander angle)
        relative to the Earth by a rotation vector expressed in n, rad. A horizontal displacement
        ``d`` (m, in n) is ``rotvec_n = (f12 d_x + f22 d_y, -(f11 d_x + f12 d_y), 0)`` with the
        :meth:`curvature` terms (the transport-rate relation integrated); a z component adds
        ``rotvec_n[2]`` to the wander angle. ``mat_nb`` is left as is, i.e. it is then relative
        to the *new* n frame.
        """
        self.mat_en = self.mat_en @ rotation.rotvec_to_dcm(rotvec_n)

    def add_velocity_n(self, dv_n) -> None:
        """``vel_n <- vel_n + dv_n`` (m/s, n frame)."""
        v = self._v
        self._v = [v[0] + float(dv_n[0]), v[1] + float(dv_n[1]), v[2] + float(dv_n[2])]

    def add_height(self, dh: float) -> None:
        """``h <- h + dh`` (m, up positive)."""
        self.h += float(dh)

    def orthonormalize(self) -> None:
        """Restore the orthonormality of mat_nb and mat_en (numpy; :class:`Mechanization` already
        does it every 1000 steps against the ~3e-16 per step round-off drift)."""
        self.mat_nb = rotation.orthonormalize(self.mat_nb)
        self.mat_en = rotation.orthonormalize(self.mat_en)


def mat_en_from_geodetic(lat: float, lon: float, wander: float = 0.0) -> np.ndarray:
    """Position matrix n -> e (3, 3) for a geodetic position and wander angle (rad); see earth.mat_en."""
    return earth.mat_en(lat, lon, wander)


def nav_state_from_geodetic(t: float, lat: float, lon: float, h: float, vel_ned, roll: float,
                            pitch: float, heading: float, wander: float = 0.0) -> NavState:
    """Build a :class:`NavState` from geodetic position (rad, m), NED velocity (m/s) and Euler
    angles (rad; heading true). The n frame is NED rotated by ``wander`` about down."""
    ca, sa = math.cos(wander), math.sin(wander)
    mat_ng = np.array([[ca, sa, 0.0], [-sa, ca, 0.0], [0.0, 0.0, 1.0]])
    vel_n = mat_ng @ np.asarray(vel_ned, dtype=float)
    mat_nb = mat_ng @ rotation.dcm_from_euler(roll, pitch, heading)
    return NavState(t, mat_nb, mat_en_from_geodetic(lat, lon, wander), h, vel_n)


class Mechanization:
    """The strapdown integrator. Keeps the previous increments for the two-sample corrections.

    Parameters
    ----------
    coning, sculling : bool
        Apply the two-sample coning and sculling corrections (on by default; off only to show
        what they are worth).

    The two-sample corrections assume equal sample intervals; after a gap (``dt`` differs from the
    previous one by more than half) or after :meth:`reset`, the previous increments are taken as
    zero for one step, which drops the corrections for that step only.
    """

    __slots__ = ("coning", "sculling", "_prev", "_prev_dt", "_count")

    def __init__(self, coning: bool = True, sculling: bool = True) -> None:
        self.coning = coning
        self.sculling = sculling
        self.reset()

    def reset(self) -> None:
        """Forget the previous increments (after a re-initialization or a data gap)."""
        self._prev = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._prev_dt = 0.0
        self._count = 0

    def step(self, state: NavState, dtheta, dvel, dt: float) -> None:
        """Advance ``state`` in place over one IMU interval; ``state.t`` increases by ``dt``.

        Parameters
        ----------
        state : NavState, at t_{m-1} on entry and at t_m on return.
        dtheta : 3 floats, rad, body angular increment over (t_{m-1}, t_m] (bias-compensated).
        dvel : 3 floats, m/s, body specific-force increment over the same interval.
        dt : float, s, t_m - t_{m-1} > 0.

        Every 1000th call also re-orthonormalizes ``mat_nb`` and ``mat_en`` against round-off.
        Cost: about 4-5 us in CPython 3.11 (``benchmarks/bench_strapdown.py``).
        """
        ax, ay, az = dtheta
        ux, uy, uz = dvel
        if type(ax) is not float or type(ux) is not float:
            # numpy scalars (e.g. from an array row) would make every operation ~5x slower
            ax, ay, az = float(ax), float(ay), float(az)
            ux, uy, uz = float(ux), float(uy), float(uz)
        if abs(dt - self._prev_dt) > 0.5 * dt:
            px = py = pz = qx = qy = qz = 0.0
        else:
            px, py, pz, qx, qy, qz = self._prev
        self._prev = (ax, ay, az, ux, uy, uz)
        self._prev_dt = dt

        # body-frame velocity increment: rotation (alpha x nu)/2 (Savage Part 2) and its second-order
        # term alpha x (alpha x nu)/6 = (alpha (alpha.nu) - nu |alpha|^2)/6, which Savage drops but
        # which rectifies under angular vibration (0.1 mg at 0.66 rad/s roll oscillation, 100 Hz)
        ad, an = (ax * ux + ay * uy + az * uz) * _SIXTH, (ax * ax + ay * ay + az * az) * _SIXTH
        bx = ux + 0.5 * (ay * uz - az * uy) + ax * ad - ux * an
        by = uy + 0.5 * (az * ux - ax * uz) + ay * ad - uy * an
        bz = uz + 0.5 * (ax * uy - ay * ux) + az * ad - uz * an
        # body rotation vector with the coning term (alpha_{m-1} x alpha)/12 (Savage Part 1)
        fx, fy, fz = ax, ay, az
        if self.coning:
            fx += (py * az - pz * ay) * _TWELFTH
            fy += (pz * ax - px * az) * _TWELFTH
            fz += (px * ay - py * ax) * _TWELFTH
        if self.sculling:
            bx += ((py * uz - pz * uy) + (qy * az - qz * ay)) * _TWELFTH
            by += ((pz * ux - px * uz) + (qz * ax - qx * az)) * _TWELFTH
            bz += ((px * uy - py * ux) + (qx * ay - qy * ax)) * _TWELFTH

        # Earth quantities at t_{m-1} from the third row of mat_en (no trigonometry)
        c0, c1, c2, c3, c4, c5, c6, c7, c8 = state._c
        p = state._p
        p6, p7, p8 = p[6], p[7], p[8]
        h = state.h
        vx, vy, vz = state._v
        # earth.wander_curvature and earth.gravity_sin2, inlined (two calls are 5 % of the step)
        s2 = p8 * p8
        w2 = 1.0 - _E2 * s2
        sw = math.sqrt(w2)
        r_e = _A / sw
        inv_n = 1.0 / (r_e * _1_E2 / w2 + h)
        k = -_E2 * r_e / w2 * inv_n / (r_e + h)
        f11, f12, f22 = inv_n + k * p7 * p7, -k * p6 * p7, inv_n + k * p6 * p6
        hm = h - 0.5 * vz * dt  # gravity at the mid-interval height: it changes by 3e-6 m/s^2 per m
        gdt = _GAMMA_E * (1.0 + _K_SOM * s2) / sw * (1.0 - (_GH0 - _GH1 * s2) * hm + _GH2 * hm * hm) * dt
        wx, wy, wz = _OMEGA * p6, _OMEGA * p7, _OMEGA * p8

        # specific-force increment in n(m-1): mat_nb(m-1) @ dv_b
        nx = c0 * bx + c1 * by + c2 * bz
        ny = c3 * bx + c4 * by + c5 * bz
        nz = c6 * bx + c7 * by + c8 * bz
        # mid-interval velocity predictor for the transport rate and Coriolis (Savage Part 2
        # extrapolates it from earlier cycles; here it is predicted from this one)
        mx, my, mz = vx + 0.5 * nx, vy + 0.5 * ny, vz + 0.5 * (nz + gdt)
        rx, ry = f12 * mx + f22 * my, -(f11 * mx + f12 * my)
        zx, zy, zz = (wx + rx) * dt, (wy + ry) * dt, wz * dt
        # n-frame rotation over the interval: dv_n = (I - [zeta x]/2) mat_nb dv_b
        # and Coriolis -(2 omega_ie + rho) x v_mid dt = -(zeta + omega_ie dt) x v_mid
        ox, oy, oz = zx + wx * dt, zy + wy * dt, 2.0 * zz
        vx2 = vx + nx - 0.5 * (zy * nz - zz * ny) - (oy * mz - oz * my)
        vy2 = vy + ny - 0.5 * (zz * nx - zx * nz) - (oz * mx - ox * mz)
        vz2 = vz + nz - 0.5 * (zx * ny - zy * nx) - (ox * my - oy * mx) + gdt
        state._v = [vx2, vy2, vz2]

        # position: mat_en <- mat_en exp([xi x]), xi = rho(trapezoidal velocity) dt, xi_z = 0
        ex, ey = 0.5 * (vx + vx2), 0.5 * (vy + vy2)
        state._p = _en_update(p, (f12 * ex + f22 * ey) * dt, -(f11 * ex + f12 * ey) * dt)
        state.h = h - 0.5 * (vz + vz2) * dt
        state.t += dt
        state._c = _nb_update(state._c, fx, fy, fz, zx, zy, zz)
        self._count += 1
        if self._count >= _RENORM_STEPS:
            self._count = 0
            state._c = _renorm(state._c)
            state._p = _renorm(state._p)


_E2, _A, _1_E2 = earth.E2, earth.A, 1.0 - earth.E2
_GAMMA_E, _K_SOM = earth.GAMMA_E, earth.K_SOMIGLIANA
_GH0, _GH1, _GH2 = earth._GH0, earth._GH1, earth._GH2
_nb_update = rotation.dcm9_sandwich
_renorm = rotation.dcm9_orthonormalize
# Steps between re-orthonormalizations of mat_nb and mat_en. The updates are orthogonal to far
# below double precision, but round-off drifts systematically by ~3e-16 per step (2e-11 after
# 10 min at 100 Hz); renormalizing every 1000 steps keeps both within ~3e-13 at ~3 ns per step.
_RENORM_STEPS = 1000
_en_update = rotation.dcm9_times_exp_xy
