"""Data sets: a folder in the KF-GINS layout, written by the simulator and read for processing.

Layout (issue 3; every file whitespace-separated text, no header, ``#`` starts a comment):

``imu.txt``         ``t dtheta_x dtheta_y dtheta_z dvel_x dvel_y dvel_z``: GPS s, increments over
                    (previous t, t] in rad and m/s, body frame x forward, y right, z down.
``gnss.txt``        ``t lat lon h sigma_n sigma_e sigma_d`` (s, deg, deg, m, m, m, m), optionally
                    followed by ``vn ve vd sigma_vn sigma_ve sigma_vd`` (m/s). A sigma <= 0 means
                    "not given" (the engine's defaults apply).
``odo.txt``         ``t speed`` (forward speed, m/s), or ``wheel.txt``: ``t count`` (cumulative pulses).
``truth.txt``       optional: ``week t lat lon h vn ve vd roll pitch yaw`` (deg, m, m/s), KF-GINS truth.nav.
``dataset.toml``    the sensor description (see :func:`load_config` for every key and its default).
``gnss_status.txt`` optional (surveynav extension): ``t quality num_sats pdop correction_age_s`` per
                    fix (NMEA GGA quality numbers); without it every fix counts as DGPS.
``vms_truth.txt``   optional (simulator output): ``t scale_factor_ppm boresight_azimuth_deg
                    boresight_pitch_deg``, the true VMS errors.

``dataset.toml`` keys (all optional; defaults in brackets, chosen for real vehicles):

``[imu]``       ``rate_hz`` [100], ``gyro_bias_deg_h`` [0.03], ``gyro_arw_deg_rt_h`` [0.008],
                ``accel_bias_ug`` [80], ``accel_vrw_m_s_rt_h`` [0.01], ``bias_tau_s`` [300]
                (Kumagai 2002 Table 1: give your IMU's values for anything else)
``[gnss]``      ``lever_arm_m`` [0, 0, 0] body frame, IMU -> antenna; position/velocity sigmas come
                from gnss.txt (a sigma <= 0 there: the engine's defaults)
``[odometer]``  ``kind`` ["speed" if odo.txt, "counts" if wheel.txt is present; no odometer if neither],
                ``sigma_m_s`` [0.05], ``lever_arm_m`` [0, 0, 0] body frame, IMU -> wheel contact,
                ``pulses_per_rev`` [500], ``wheel_circumference_m`` [1.9], ``scale_sigma_ppm``
                [10000: scale factor errors up to 2 %], ``boresight_sigma_deg`` [0.5: up to 1 deg]
``[init]``      ``mode`` ["static": align on the first ``static_s`` [60] s; "given": start at ``t``
                (GPS s) from ``lat_deg lon_deg h_m vn_m_s ve_m_s vd_m_s roll_deg pitch_deg yaw_deg``,
                all required then]
``[source]``    provenance, written by the simulator: ``generator``, ``scenario``, ``seed``,
                ``motion_start_t_s`` (GPS s the vehicle starts to move; evaluation starts there),
                ``gps_week`` (the GPS week of the seconds-of-week time stamps, for the UTC dates of
                ``surveynav export``; add it to a recorded set's dataset.toml)

Time: the simulator writes GPS seconds of the week (as KF-GINS data sets do); the engine only needs
time to increase. Frames and units inside the program: :mod:`surveynav.conventions`.
"""

from __future__ import annotations

import enum
import logging
import math
import tomllib
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .config import TomlSection, load_toml
from .errors import DatasetError
from .sim.drive import SimDrive, Truth
from .types import SECONDS_PER_WEEK, FixQuality, GnssFix, ImuSample, OdometerSpeed, WheelTicks

_log = logging.getLogger(__name__)
DEG = math.pi / 180.0
G0 = 9.80665  # m/s^2 per g (micro-g specifications)
IMU_FILE, GNSS_FILE, ODO_FILE, WHEEL_FILE = "imu.txt", "gnss.txt", "odo.txt", "wheel.txt"
TRUTH_FILE, TOML_FILE, STATUS_FILE, VMS_TRUTH_FILE = ("truth.txt", "dataset.toml", "gnss_status.txt",
                                                      "vms_truth.txt")


class InitMode(enum.Enum):
    """How processing starts."""

    STATIC = "static"  # align from the first static_s seconds of IMU data
    GIVEN = "given"  # start at [init].t from the given state


class OdometerFile(enum.Enum):
    """Which odometer file the data set holds (dataset.toml [odometer] kind)."""

    SPEED = "speed"  # odo.txt
    COUNTS = "counts"  # wheel.txt


@dataclass(frozen=True, slots=True)
class InitialState:
    """A given initial state: GPS s, rad, m, NED m/s, rad (heading true)."""

    t: float
    lat: float
    lon: float
    h: float
    vel_ned: tuple[float, float, float]
    roll: float
    pitch: float
    heading: float


@dataclass(frozen=True, slots=True)
class DatasetConfig:
    """The contents of dataset.toml with defaults for real vehicles (units in the names)."""

    imu_rate_hz: float = 100.0
    gyro_bias_deg_h: float = 0.03  # Kumagai 2002 Table 1 (navigation grade)
    gyro_arw_deg_rt_h: float = 0.008
    accel_bias_ug: float = 80.0
    accel_vrw_m_s_rt_h: float = 0.01
    bias_tau_s: float = 300.0
    gnss_lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    odometer: OdometerFile | None = None  # None: no odometer file in the data set
    odometer_sigma_m_s: float = 0.05
    odometer_lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pulses_per_rev: float = 500.0
    wheel_circumference_m: float = 1.9
    odometer_scale_sigma_ppm: float = 10000.0  # 1-sigma: real tyres are off by up to 2 %
    odometer_boresight_sigma_deg: float = 0.5  # 1-sigma: mountings are off by up to 1 deg
    init_mode: InitMode = InitMode.STATIC
    static_s: float = 60.0
    initial: InitialState | None = None
    motion_start_t: float | None = None  # [source] motion_start_t_s, GPS s (simulated sets)
    source: str = ""  # [source] generator description
    gps_week: int | None = None  # [source] gps_week: the week of the seconds-of-week stamps


@dataclass
class Dataset:
    """A loaded data set (what :func:`load_dataset` and ``load_mcap_dataset`` return)."""

    imu: list[ImuSample]
    gnss: list[GnssFix]
    wheel: list[WheelTicks] | None = None
    odometer: list[OdometerSpeed] | None = None
    truth: Truth | None = None
    config: DatasetConfig = field(default_factory=DatasetConfig)
    folder: Path | None = None

    @property
    def init(self) -> InitMode:
        return self.config.init_mode

    def engine_config(self, **overrides):
        """The :class:`surveynav.nav.engine.EngineConfig` this data set describes (+ overrides)."""
        from .nav.engine import EngineConfig, OdometerKind
        c = self.config
        base = EngineConfig()
        values = dict(
            gyro_bias_sigma_rad_s=c.gyro_bias_deg_h * DEG / 3600.0,
            gyro_arw_rad_rt_s=c.gyro_arw_deg_rt_h * DEG / 60.0,
            accel_bias_sigma_m_s2=c.accel_bias_ug * 1e-6 * G0,
            accel_vrw_m_s_rt_s=c.accel_vrw_m_s_rt_h / 60.0,
            bias_tau_s=c.bias_tau_s,
            gnss_lever_arm_b=c.gnss_lever_arm_m,
            odometer_kind=OdometerKind.SPEED if c.odometer is OdometerFile.SPEED else OdometerKind.COUNTS,
            pulses_per_rev=float(c.pulses_per_rev),
            wheel_circumference_m=c.wheel_circumference_m,
            vms_sigma_m_s=c.odometer_sigma_m_s,
            vms_lever_arm_b=c.odometer_lever_arm_m,
            vms_scale_sigma=c.odometer_scale_sigma_ppm * 1e-6,
            vms_boresight_sigma_rad=(c.odometer_boresight_sigma_deg * DEG, 0.0,
                                     c.odometer_boresight_sigma_deg * DEG),
            use_vms=c.odometer is not None and bool(self.wheel or self.odometer),
            align_s=c.static_s,
        )
        values.update(overrides)
        return replace(base, **values)


# ----------------------------------------------------------------------------------- reading --
def load_config(path: Path) -> DatasetConfig:
    """Read dataset.toml; unknown keys and bad values are ConfigErrors naming file/key/value."""
    return config_from_toml(load_toml(path))


def config_from_toml(root: TomlSection) -> DatasetConfig:
    """The DatasetConfig of a parsed dataset.toml (every key optional, defaults in DatasetConfig)."""
    d = DatasetConfig()
    imu, gnss, odo, init, src = (root.section(k) for k in ("imu", "gnss", "odometer", "init", "source"))
    kind = odo.str("kind", None, choices=("speed", "counts"))
    cfg = DatasetConfig(
        imu_rate_hz=imu.float("rate_hz", d.imu_rate_hz, min=1.0, max=10000.0),
        gyro_bias_deg_h=imu.float("gyro_bias_deg_h", d.gyro_bias_deg_h, min=0.0),
        gyro_arw_deg_rt_h=imu.float("gyro_arw_deg_rt_h", d.gyro_arw_deg_rt_h, min=0.0),
        accel_bias_ug=imu.float("accel_bias_ug", d.accel_bias_ug, min=0.0),
        accel_vrw_m_s_rt_h=imu.float("accel_vrw_m_s_rt_h", d.accel_vrw_m_s_rt_h, min=0.0),
        bias_tau_s=imu.float("bias_tau_s", d.bias_tau_s, positive=True),
        gnss_lever_arm_m=gnss.vec3("lever_arm_m", d.gnss_lever_arm_m),
        odometer=OdometerFile(kind) if kind else None,
        odometer_sigma_m_s=odo.float("sigma_m_s", d.odometer_sigma_m_s, positive=True),
        odometer_lever_arm_m=odo.vec3("lever_arm_m", d.odometer_lever_arm_m),
        pulses_per_rev=odo.float("pulses_per_rev", d.pulses_per_rev, positive=True),
        wheel_circumference_m=odo.float("wheel_circumference_m", d.wheel_circumference_m, positive=True),
        odometer_scale_sigma_ppm=odo.float("scale_sigma_ppm", d.odometer_scale_sigma_ppm, positive=True),
        odometer_boresight_sigma_deg=odo.float("boresight_sigma_deg", d.odometer_boresight_sigma_deg,
                                               positive=True),
        init_mode=InitMode(init.str("mode", d.init_mode.value, choices=("static", "given"))),
        static_s=init.float("static_s", d.static_s, positive=True),
        initial=None,
        motion_start_t=src.float("motion_start_t_s", None),
        source=src.str("generator", ""),
        gps_week=src.int("gps_week", None, min=0),
    )
    if cfg.init_mode is InitMode.GIVEN:
        cfg = replace(cfg, initial=_given_state(init))
    src.str("scenario", "")
    src.int("seed", 0)
    for sec in (imu, gnss, odo, init, src, root):
        sec.finish()
    return cfg


def _given_state(init: TomlSection) -> InitialState:
    return InitialState(
        t=init.float("t"), lat=init.float("lat_deg", min=-90.0, max=90.0) * DEG,
        lon=init.float("lon_deg", min=-180.0, max=360.0) * DEG, h=init.float("h_m"),
        vel_ned=(init.float("vn_m_s"), init.float("ve_m_s"), init.float("vd_m_s")),
        roll=init.float("roll_deg") * DEG, pitch=init.float("pitch_deg") * DEG,
        heading=(init.float("yaw_deg") * DEG) % (2.0 * math.pi))


def read_table(path: Path, columns: tuple[int, ...], dtype=float) -> np.ndarray:
    """Read a whitespace-separated numeric table with one of the allowed column counts.

    Raises DatasetError naming the file when it is missing, malformed or has the wrong width.
    """
    if not path.exists():
        raise DatasetError(f"{path}: file not found")
    try:
        with warnings.catch_warnings():  # an empty table is the caller's to judge ("fewer than 2 ...")
            warnings.filterwarnings("ignore", message="loadtxt: input contained no data",
                                    category=UserWarning)
            data = np.loadtxt(path, dtype=dtype, comments="#", ndmin=2)
    except ValueError as exc:
        raise DatasetError(f"{path}: not a numeric table: {exc}") from None
    if data.shape[0] and data.shape[1] not in columns:
        raise DatasetError(f"{path}: {data.shape[1]} columns, expected "
                           f"{' or '.join(str(c) for c in columns)}")
    return data


HALF_WEEK_S = SECONDS_PER_WEEK / 2


def unwrap_week(t, t_ref: float):
    """Seconds-of-week time stamps (a float or an array) made continuous with ``t_ref`` (the data
    set's first IMU sample): a set recorded over the end of a GPS week restarts at 0 after
    604799.9, and those times get a week added (more than half a week before the reference means
    after the wrap). Times since 1980, and a reference that is one, are left as they are."""
    if not t_ref < SECONDS_PER_WEEK:  # (also a NaN or infinite reference)
        return t
    return np.where((t >= 0.0) & (t < SECONDS_PER_WEEK) & (t < t_ref - HALF_WEEK_S),
                    t + SECONDS_PER_WEEK, t)


def _clean(path: Path, data: np.ndarray, tcol: int = 0, t_ref: float | None = None) -> np.ndarray:
    """Drop rows with non-finite numbers or a time not after the previous kept one.

    Recorded logs do repeat or reorder a sample now and then; those are dropped with a warning
    (logged, naming the file and the first line) instead of stopping the whole run. Seconds of
    the week that wrap at the end of the week are unwrapped first (:func:`unwrap_week`, with
    ``t_ref`` the data set's first IMU time; the IMU file's own first time for itself).
    """
    if data.shape[0] == 0:
        return data
    col = data[:, tcol]
    unwrapped = unwrap_week(col, float(col[0]) if t_ref is None else t_ref)
    if unwrapped is not col and (unwrapped != col).any():
        data = data.copy()
        data[:, tcol] = unwrapped
    finite = np.isfinite(data).all(axis=1)
    t = np.where(finite, data[:, tcol], -np.inf)
    prev_max = np.maximum.accumulate(np.concatenate([[-np.inf], t[:-1]]))
    keep = finite & (t > prev_max)
    if not keep.all():
        first = int(np.flatnonzero(~keep)[0])
        _log.warning("%s: dropped %d of %d lines (non-finite values or time not increasing; first: line %d)",
                     path, int((~keep).sum()), keep.size, first + 1)
    return data[keep]


def read_imu(path: Path) -> list[ImuSample]:
    data = read_table(path, (7,))
    if data.shape[0] < 2:
        raise DatasetError(f"{path}: fewer than 2 IMU samples")
    rows = _clean(path, data).tolist()
    if len(rows) < 2:
        raise DatasetError(f"{path}: fewer than 2 usable IMU samples")
    # positional arguments: 3x faster than keywords for 1e5 frozen dataclasses
    return [ImuSample(r[0], (r[1], r[2], r[3]), (r[4], r[5], r[6])) for r in rows]


def read_gnss(path: Path, status_path: Path, t_ref: float | None = None) -> list[GnssFix]:
    data = _clean(path, read_table(path, (7, 13)), t_ref=t_ref)
    status = {}
    if status_path.exists():
        st = read_table(status_path, (5,))
        ref = t_ref if t_ref is not None else (float(data[0, 0]) if len(data) else math.inf)
        status = {float(unwrap_week(row[0], ref)): row for row in st.tolist()}
    fixes = []
    for r in data.tolist():
        sig = (r[4], r[5], r[6]) if min(r[4:7]) > 0.0 else None
        vel = (r[7], r[8], r[9]) if len(r) == 13 else None
        svel = (r[10], r[11], r[12]) if len(r) == 13 and min(r[10:13]) > 0.0 else None
        s = status.get(r[0])
        extra = {}
        if s is not None:
            extra = dict(quality=FixQuality(int(s[1])), num_sats=int(s[2]), pdop=s[3], correction_age=s[4])
        fixes.append(GnssFix(t=r[0], lat=r[1] * DEG, lon=r[2] * DEG, h=r[3], sigma_ned=sig, vel_ned=vel,
                             sigma_vel_ned=svel, **extra))
    return fixes


def read_truth(path: Path, t_ref: float | None = None) -> Truth:
    """Read a KF-GINS truth.nav style file (11 columns, degrees)."""
    d = _clean(path, read_table(path, (11,)), tcol=1, t_ref=t_ref)
    if not len(d):
        raise DatasetError(f"{path}: no epochs in this truth file")
    return Truth(t=d[:, 1].copy(), lat=d[:, 2] * DEG, lon=d[:, 3] * DEG, h=d[:, 4].copy(),
                 vel_ned=d[:, 5:8].copy(), roll=d[:, 8] * DEG, pitch=d[:, 9] * DEG,
                 heading=np.mod(d[:, 10] * DEG, 2.0 * math.pi))


def load_dataset(folder, truth_file=None) -> Dataset:
    """Load a data set folder; a missing file or unknown key is an error that names it."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: not a data set folder")
    toml = folder / TOML_FILE
    if not toml.exists():
        raise DatasetError(f"{toml}: file not found (every data set needs its dataset.toml)")
    cfg = load_config(toml)
    if cfg.odometer is None:  # no [odometer] table: use whichever file is there
        if (folder / WHEEL_FILE).exists():
            cfg = replace(cfg, odometer=OdometerFile.COUNTS)
        elif (folder / ODO_FILE).exists():
            cfg = replace(cfg, odometer=OdometerFile.SPEED)
    imu = read_imu(folder / IMU_FILE)
    t_ref = imu[0].t  # seconds of the week past the week's end are unwrapped against it
    gnss = read_gnss(folder / GNSS_FILE, folder / STATUS_FILE, t_ref)
    wheel = odometer = None
    if cfg.odometer is OdometerFile.COUNTS:
        d = _clean(folder / WHEEL_FILE, read_table(folder / WHEEL_FILE, (2,)), t_ref=t_ref)
        wheel = [WheelTicks(t, int(round(c))) for t, c in d.tolist()]
    elif cfg.odometer is OdometerFile.SPEED:
        d = _clean(folder / ODO_FILE, read_table(folder / ODO_FILE, (2,)), t_ref=t_ref)
        odometer = [OdometerSpeed(t, v) for t, v in d.tolist()]
    if cfg.initial is not None:
        cfg = replace(cfg, initial=replace(cfg.initial, t=float(unwrap_week(cfg.initial.t, t_ref))))
    if cfg.motion_start_t is not None:
        cfg = replace(cfg, motion_start_t=float(unwrap_week(cfg.motion_start_t, t_ref)))
    truth_path = Path(truth_file) if truth_file else folder / TRUTH_FILE
    if truth_file and not truth_path.exists():
        raise DatasetError(f"{truth_path}: file not found")
    truth = read_truth(truth_path, t_ref) if truth_path.exists() else None
    return Dataset(imu=imu, gnss=gnss, wheel=wheel, odometer=odometer, truth=truth, config=cfg,
                   folder=folder)


# ----------------------------------------------------------------------------------- writing --
def write_dataset(drive: SimDrive, folder, odometer: OdometerFile = OdometerFile.COUNTS) -> None:
    """Write a simulated drive as a data set folder (:mod:`surveynav.dataset_write`)."""
    from .dataset_write import write_dataset as _write
    _write(drive, folder, odometer)


def dataset_from_drive(drive: SimDrive) -> Dataset:
    """The Dataset a written-then-loaded simulated drive gives, without the files."""
    from .dataset_write import dataset_toml
    cfg = config_from_toml(TomlSection("<simulated>", "", tomllib.loads(dataset_toml(drive))))
    return Dataset(imu=drive.imu, gnss=drive.gnss, wheel=drive.wheel, odometer=None, truth=drive.truth,
                   config=cfg, folder=None)


def run_engine(dataset: Dataset, strategy=None, **kwargs):
    """See :func:`surveynav.runner.run_engine` (kept here as docs/interfaces.md lists it)."""
    from .runner import run_engine as _run
    from .types import Strategy
    return _run(dataset, strategy or Strategy.PROPOSED, **kwargs)
