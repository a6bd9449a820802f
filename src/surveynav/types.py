"""Typed records exchanged between drivers, the engine and the outputs.

Frozen, slotted dataclasses; units and frames as in :mod:`surveynav.conventions` (SI, radians,
GPS seconds). Vectors are plain tuples so that records stay hashable and cheap to build.
"""

from __future__ import annotations

import datetime as _dt
import enum
from dataclasses import dataclass, field, fields

Vec3 = tuple[float, float, float]

SECONDS_PER_WEEK = 604800  # s in a GPS week: GPS s since 1980 = week * SECONDS_PER_WEEK + seconds of week


class FixQuality(enum.IntEnum):
    """GNSS fix quality, numbered as the NMEA GGA quality indicator."""

    INVALID = 0
    GPS = 1
    DGPS = 2
    PPS = 3
    RTK_FIXED = 4
    RTK_FLOAT = 5
    DEAD_RECKONING = 6
    MANUAL = 7
    SIMULATION = 8


class NavMode(enum.Enum):
    """What the navigation solution is currently based on."""

    ALIGNING = "ALIGNING"
    DGPS_INS = "DGPS_INS"  # DGPS good: DGPS (and VMS, proposed strategy) observations
    INS_VMS = "INS_VMS"  # DGPS absent or not good: VMS observations only
    INS_ONLY = "INS_ONLY"  # neither DGPS nor VMS: free inertial
    DEGRADED = "DEGRADED"  # sensors or time sync unhealthy; solution flagged


class Strategy(enum.Enum):
    """Kumagai et al. (2002): ``proposed`` never re-initializes; ``previous`` is the baseline."""

    PROPOSED = "proposed"
    PREVIOUS = "previous"


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU output: increments over (t_prev, t] in the body frame."""

    t: float  # GPS s, end of the increment interval
    dtheta: Vec3  # rad
    dvel: Vec3  # m/s
    counter: int | None = None  # the sensor's own sample counter, if it has one


@dataclass(frozen=True, slots=True)
class GnssFix:
    """One receiver epoch (all sentences/messages of that epoch merged)."""

    t: float  # GPS s of the fix
    lat: float  # rad, geodetic
    lon: float  # rad
    h: float  # m, ellipsoidal
    quality: FixQuality = FixQuality.DGPS
    sigma_ned: Vec3 | None = None  # m, 1-sigma position (GST or data set)
    vel_ned: Vec3 | None = None  # m/s
    sigma_vel_ned: Vec3 | None = None  # m/s
    num_sats: int | None = None
    pdop: float | None = None
    hdop: float | None = None
    vdop: float | None = None
    correction_age: float | None = None  # s, age of differential corrections
    station_id: int | None = None
    alt_msl: float | None = None  # m above mean sea level, as the receiver reports it
    utc: _dt.datetime | None = None


@dataclass(frozen=True, slots=True)
class WheelTicks:
    """Cumulative wheel-encoder pulses (unwrapped, signed: reversing counts down)."""

    t: float  # GPS s
    count: int  # pulses since an arbitrary origin


@dataclass(frozen=True, slots=True)
class OdometerSpeed:
    """A forward-speed reading from an odometer or vehicle CAN (already in m/s)."""

    t: float  # GPS s
    speed: float  # m/s along the wheel frame's x axis, negative when reversing


@dataclass(frozen=True, slots=True)
class PpsEdge:
    """A 1PPS edge as seen by one time base."""

    ticks_ns: int  # the edge in the observing time base (host monotonic ns, bridge counter ns...)
    gps_second: int | None = None  # the GPS second it marks, once labelled
    source: str = ""


@dataclass(frozen=True, slots=True)
class InnovationStats:
    """Counters of the measurement updates since start, and the last normalized innovations."""

    gnss_accepted: int = 0
    gnss_rejected: int = 0
    vms_accepted: int = 0
    vms_rejected: int = 0
    last_gnss_nis: float | None = None  # normalized innovation squared, chi-square distributed
    last_vms_nis: float | None = None


@dataclass(frozen=True, slots=True)
class Solution:
    """The navigation solution at one IMU epoch."""

    t: float  # GPS s
    lat: float  # rad
    lon: float  # rad
    h: float  # m, ellipsoidal
    vel_ned: Vec3  # m/s
    roll: float  # rad
    pitch: float  # rad
    heading: float  # rad, true, [0, 2 pi)
    sigma_pos_ned: Vec3  # m, 1-sigma
    sigma_vel_ned: Vec3  # m/s
    sigma_att: Vec3  # rad: roll, pitch, heading
    mode: NavMode
    vms_scale_factor: float = 0.0  # dimensionless error eps_s (measured = true * (1 + eps_s))
    vms_boresight_azimuth: float = 0.0  # rad
    vms_boresight_pitch: float = 0.0  # rad
    sigma_vms: Vec3 = (0.0, 0.0, 0.0)  # 1-sigma of (azimuth rad, scale 1, pitch rad)
    accel_bias: Vec3 = (0.0, 0.0, 0.0)  # m/s^2, body
    gyro_bias: Vec3 = (0.0, 0.0, 0.0)  # rad/s, body
    wander_angle: float = 0.0  # rad
    accel_body: Vec3 = (0.0, 0.0, 0.0)  # m/s^2, specific force, bias-corrected
    rate_body: Vec3 = (0.0, 0.0, 0.0)  # rad/s, bias-corrected
    innovations: InnovationStats = field(default_factory=InnovationStats)


# ----- fast constructors for the records made at sensor rate ---------------------------------
# A frozen dataclass's __init__ sets each field through object.__setattr__ (0.6 us for an
# ImuSample, 2.3 us for a Solution). These build an instance of a plain class with the same slots
# by ordinary attribute stores, one per line (a tuple-unpacking form is 20 % slower), then set its
# class to the record's -- CPython allows that between classes of one layout: the same frozen
# object in a third of the time (tests/test_types.py). Positional arguments in field order; if a
# record gets a __post_init__, other fields or a layout that refuses, its constructor is used.
class _ImuSampleBuilder:
    __slots__ = ImuSample.__slots__


class _WheelTicksBuilder:
    __slots__ = WheelTicks.__slots__


class _SolutionBuilder:
    __slots__ = Solution.__slots__


def _imu_sample(t, dtheta, dvel, counter=None) -> ImuSample:
    o = _ImuSampleBuilder()
    o.t = t
    o.dtheta = dtheta
    o.dvel = dvel
    o.counter = counter
    o.__class__ = ImuSample
    return o


def _wheel_ticks(t, count) -> WheelTicks:
    o = _WheelTicksBuilder()
    o.t = t
    o.count = count
    o.__class__ = WheelTicks
    return o


def _solution(t, lat, lon, h, vel_ned, roll, pitch, heading, sigma_pos_ned, sigma_vel_ned,
              sigma_att, mode, vms_scale_factor, vms_boresight_azimuth, vms_boresight_pitch,
              sigma_vms, accel_bias, gyro_bias, wander_angle, accel_body, rate_body,
              innovations) -> Solution:
    o = _SolutionBuilder()
    o.t = t
    o.lat = lat
    o.lon = lon
    o.h = h
    o.vel_ned = vel_ned
    o.roll = roll
    o.pitch = pitch
    o.heading = heading
    o.sigma_pos_ned = sigma_pos_ned
    o.sigma_vel_ned = sigma_vel_ned
    o.sigma_att = sigma_att
    o.mode = mode
    o.vms_scale_factor = vms_scale_factor
    o.vms_boresight_azimuth = vms_boresight_azimuth
    o.vms_boresight_pitch = vms_boresight_pitch
    o.sigma_vms = sigma_vms
    o.accel_bias = accel_bias
    o.gyro_bias = gyro_bias
    o.wander_angle = wander_angle
    o.accel_body = accel_body
    o.rate_body = rate_body
    o.innovations = innovations
    o.__class__ = Solution
    return o


def _checked(builder, cls):
    """``builder`` if ``cls`` is still what it was written for (its parameters are the fields, in
    order), else ``cls`` itself."""
    code = builder.__code__
    names = code.co_varnames[:code.co_argcount]
    if tuple(f.name for f in fields(cls)) != names or hasattr(cls, "__post_init__"):
        return cls
    try:
        builder(*names)
    except TypeError:  # the layouts differ after all
        return cls
    return builder


new_imu_sample = _checked(_imu_sample, ImuSample)
new_wheel_ticks = _checked(_wheel_ticks, WheelTicks)
new_solution = _checked(_solution, Solution)
