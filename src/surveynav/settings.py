"""The daemon's configuration: one TOML file -> frozen dataclasses, validated once at start-up.

Read through :class:`surveynav.config.TomlSection`, so an unknown or misspelled key, a wrong type or
an out-of-range value stops start-up with a :class:`~surveynav.errors.ConfigError` naming the file,
the key and the value. Relative paths in the file are relative to the file's own directory.
``config/vehicle.example.toml`` documents every key with its unit.

``[filter]`` keys are the fields of :class:`surveynav.nav.engine.EngineConfig`, by name and in its
units (SI, the unit is in the name); the sensor sections add the lever arms, the odometer's pulses
and wheel size, and the GNSS quality thresholds, which end up in the same EngineConfig.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from .config import TomlSection, load_toml
from .nav.engine import EngineConfig
from .nav.engine_config import invalid_fields
from .outputs.gpsd_server import GpsdConfig
from .outputs.nmea_out import NmeaConfig
from .types import Vec3

_DEG = math.pi / 180.0


class ImuProtocol(enum.Enum):
    CH10 = "ch10"  # IRIG 106 Ch10 1553 packets from a bridge (UDP)
    XSENS = "xsens"  # Xsens MTData2 over serial
    KVH = "kvh"  # KVH 1750 over serial


class PpsSource(enum.Enum):
    NONE = "none"  # no PPS: host clock stamped by the receiver's time messages only
    SIM = "sim"  # the simulator's PPS (demo and tests)
    SERIAL_DCD = "serial_dcd"  # DCD line of a serial port (TIOCMIWAIT)
    KERNEL = "kernel"  # /dev/ppsN (RFC 2783)


class InitMode(enum.Enum):
    ALIGN = "align"  # static alignment from the first filter.align_s seconds of IMU data
    GIVEN = "given"  # start from the [initial] state below


@dataclass(frozen=True, slots=True)
class Source:
    """Where a sensor's bytes come from, as a transport URL (``serial://``, ``udp://``...)."""

    url: str
    description: str  # for humans: "serial /dev/ttyUSB0 @ 115200"


@dataclass(frozen=True, slots=True)
class ImuSettings:
    protocol: ImuProtocol
    source: Source
    rate_hz: float  # Hz, nominal sample rate
    message_map: Path | None  # ch10: the 1553 message map (drivers/ins-1553.toml)
    mounting_rpy_deg: Vec3 | None  # deg, sensor axes w.r.t. body (None: the driver's own)
    latency_s: float  # s, transport delay subtracted from the arrival time when unstamped
    # kvh: the output units the unit is configured for (its CONFIG commands): rad or deg for
    # the angle increments, m/s or g (g*s) for the velocity increments
    gyro_units: str = "rad"
    accel_units: str = "m/s"


@dataclass(frozen=True, slots=True)
class GnssSettings:
    source: Source
    rate_hz: float  # Hz, epochs per second
    leap_seconds: int  # s, GPS - UTC
    end_sentence: str | None  # the last sentence of an epoch (closes it at once), or None
    idle_flush_s: float  # s, silence after which an epoch is closed
    nmea_latency_s: float = 0.0  # s, epoch -> arrival of its NMEA; the host clock without PPS


@dataclass(frozen=True, slots=True)
class CorrectionSettings:
    enabled: bool
    caster: str  # ntrip://host:port/MOUNTPOINT?version=2&gga_interval=10
    credentials_file: Path | None  # "user:password" on one line; never logged
    # or a raw RTCM 3 stream: a base radio on a serial port, a TCP server, a capture file
    source: str = ""


@dataclass(frozen=True, slots=True)
class WheelSettings:
    enabled: bool
    interface: str  # python-can interface: socketcan, virtual, udp_multicast
    channel: str  # can0, or the virtual bus name
    dbc: Path
    decode: "WheelCanConfig"  # message and signal names in the DBC
    rate_hz: float  # Hz, frames per second
    latency_s: float  # s, from the encoder's sample to the frame's arrival


@dataclass(frozen=True, slots=True)
class PpsSettings:
    source: PpsSource
    device: str
    message_late_s: float = 0.0  # s, extra lateness of the receiver's time messages after the edge


@dataclass(frozen=True, slots=True)
class InitialState:
    mode: InitMode
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    h_m: float = 0.0
    vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    heading_deg: float = 0.0


@dataclass(frozen=True, slots=True)
class PublishSettings:
    endpoint: str  # ZeroMQ endpoint to bind
    sndhwm: int  # messages per subscriber queue
    solution_rate_hz: float  # Hz, 0 = every IMU epoch
    status_rate_hz: float  # Hz
    curve_key_dir: Path | None  # required when binding beyond loopback


@dataclass(frozen=True, slots=True)
class LogSection:
    enabled: bool
    directory: Path
    rotate_mb: float  # MB (10^6 bytes)
    rotate_min: float  # minutes
    chunk_kb: float  # kB (10^3 bytes)
    flush_s: float  # s


@dataclass(frozen=True, slots=True)
class DaemonSettings:
    reorder_window_s: float  # s of GPS time a measurement may lag the IMU and still be merged
    sensor_wait_s: float  # s, wait for all sensors at start-up before going on without some
    sensor_timeout_s: float  # s, silence after which a sensor counts as lost
    reopen_min_s: float  # s, first retry of a vanished device
    reopen_max_s: float  # s, backoff ceiling


@dataclass(frozen=True, slots=True)
class Settings:
    file: Path
    text: str  # the TOML as read (logged in the MCAP metadata)
    daemon: DaemonSettings
    imu: ImuSettings
    gnss: GnssSettings | None
    corrections: CorrectionSettings
    wheel: WheelSettings | None
    pps: PpsSettings
    initial: InitialState
    engine: EngineConfig
    publish: PublishSettings
    log: LogSection
    gpsd: GpsdConfig
    nmea: NmeaConfig


# -- sources ---------------------------------------------------------------------------------
def _source(s: TomlSection, default_transport: str, transports: tuple[str, ...]) -> Source:
    kind = s.str("transport", default_transport, choices=transports)
    if kind == "serial":
        device, baud = s.str("device"), s.int("baud", 115200, min=50, max=4_000_000)
        path = _path(s, device)  # a relative device (a stand-in's link) is relative to the file
        return Source(f"serial://{path}?baud={baud}", f"serial {path} @ {baud}")  # as opened
    if kind in ("udp", "tcp"):
        host = s.str("host", "127.0.0.1")
        port = s.int("port", min=1, max=65535)
        return Source(f"{kind}://{host}:{port}", f"{kind} {host}:{port}")
    path = s.str("path")
    return Source(f"file://{_path(s, path)}", f"file {path}")


def _path(s: TomlSection, value: str) -> Path:
    p = Path(value).expanduser()
    return p if p.is_absolute() else (Path(s.file).parent / p).resolve()


def _imu(s: TomlSection) -> ImuSettings:
    proto = ImuProtocol(s.str("protocol", "ch10", choices=tuple(p.value for p in ImuProtocol)))
    default = "udp" if proto is ImuProtocol.CH10 else "serial"
    source = _source(s, default, ("udp", "serial", "tcp", "file"))
    mmap = s.str("message_map", "../drivers/ins-1553.toml")
    mount = s.vec3("mounting_rpy_deg", None) if s.has("mounting_rpy_deg") else None
    units = {}
    for key, choices in (("gyro_units", ("rad", "deg")), ("accel_units", ("m/s", "g"))):
        if s.has(key):
            if proto is not ImuProtocol.KVH:
                raise s.error(key, s.str(key, ""), "only for protocol = \"kvh\" (the others "
                              "say their units in their frames)")
            units[key] = s.str(key, choices[0], choices=choices)
    out = ImuSettings(proto, source, s.float("rate_hz", 100.0, positive=True, max=2000.0),
                      _path(s, mmap) if proto is ImuProtocol.CH10 else None, mount,
                      s.float("latency_s", 0.0, min=0.0, max=1.0), **units)
    if out.message_map is not None and not out.message_map.is_file():
        raise s.error("message_map", mmap, "file not found")
    s.finish()
    return out


def _gnss(s: TomlSection) -> GnssSettings:
    source = _source(s, "serial", ("serial", "tcp", "file"))
    end = s.str("end_sentence", "")
    out = GnssSettings(source, s.float("rate_hz", 1.0, positive=True, max=100.0),
                       s.int("leap_seconds", 18, min=0, max=60), end or None,
                       s.float("idle_flush_s", 0.02, positive=True, max=1.0),
                       s.float("nmea_latency_s", 0.0, min=0.0, max=1.0))
    return out


def _corrections(s: TomlSection) -> CorrectionSettings:
    enabled = s.bool("enabled", False)
    caster = s.str("caster", "")
    source = s.str("source", "")
    if enabled:
        from .errors import DriverError
        from .transports.base import open_transport
        from .transports.ntrip import parse_ntrip_url

        if caster and source:
            raise s.error("source", source, "name either caster (NTRIP) or source (a raw RTCM "
                          "stream: serial://, tcp://, file://), not both")
        try:  # the clients' own parsers: what passes here is what the daemon can connect to
            if source:
                open_transport(source)
            else:
                parse_ntrip_url(caster)
        except (DriverError, ValueError) as exc:
            key, value = ("source", source) if source else ("caster", caster)
            raise s.error(key, value, str(exc).removeprefix(f"{value}: ")) from None
    cred = s.str("credentials_file", "")
    out = CorrectionSettings(enabled, caster, _path(s, cred) if cred else None, source)
    if enabled and out.credentials_file is not None and not out.credentials_file.is_file():
        from .transports.ntrip import ENV_USER

        if ENV_USER not in os.environ:
            raise s.error("credentials_file", cred, f"file not found (and no {ENV_USER} in the "
                          "environment to use instead)")
        out = dataclasses.replace(out, credentials_file=None)  # the environment's, as documented
    s.finish()
    return out


# [wheel] keys that describe a DBC message of one's own: they need ``signals`` (config_from_toml)
DECODE_KEYS = ("message", "kind", "counter_mode", "direction_signal", "reverse_values",
               "rolling_counter_signal", "status_signal", "fault_values")


def _wheel(s: TomlSection) -> WheelSettings:
    from .protocols.wheel_can import ENCODER_CONFIG, config_from_toml

    dbc = s.str("dbc", "../drivers/wheel-encoder.dbc")
    if not s.has("signals"):
        for key in DECODE_KEYS:
            if s.has(key):
                raise s.error(key, s.data[key], "needs signals too (the DBC signal names to "
                              "read); without them the default encoder message is decoded")
    decode = config_from_toml(s)[1] if s.has("signals") else ENCODER_CONFIG
    out = WheelSettings(s.bool("enabled", True), s.str("interface", "socketcan"),
                        s.str("channel", "can0"), _path(s, dbc), decode,
                        s.float("rate_hz", 50.0, positive=True, max=1000.0),
                        s.float("latency_s", 0.0, min=0.0, max=1.0))
    if out.enabled and not out.dbc.is_file():
        raise s.error("dbc", dbc, "file not found")
    return out


def _pps(s: TomlSection) -> PpsSettings:
    src = PpsSource(s.str("source", "none", choices=tuple(p.value for p in PpsSource)))
    out = PpsSettings(src, s.str("device", ""), s.float("message_late_s", 0.0, min=0.0, max=0.99))
    if src in (PpsSource.SERIAL_DCD, PpsSource.KERNEL) and not out.device:
        raise s.error("device", "", f"required for source = {src.value}")
    s.finish()
    return out


def _initial(s: TomlSection) -> InitialState:
    mode = InitMode(s.str("mode", "align", choices=tuple(m.value for m in InitMode)))
    if mode is InitMode.ALIGN:
        s.finish()
        return InitialState(mode)
    out = InitialState(mode, s.float("lat_deg", min=-90.0, max=90.0),
                       s.float("lon_deg", min=-180.0, max=360.0), s.float("h_m", min=-1000.0),
                       s.vec3("vel_ned_m_s", (0.0, 0.0, 0.0)), s.float("roll_deg", 0.0),
                       s.float("pitch_deg", 0.0), s.float("heading_deg", 0.0, min=0.0, max=360.0))
    s.finish()
    return out


def _publish(s: TomlSection) -> PublishSettings:
    keys = s.str("curve_key_dir", "")
    out = PublishSettings(s.str("endpoint", "tcp://127.0.0.1:5557"),
                          s.int("sndhwm", 1000, min=1, max=1_000_000),
                          s.float("solution_rate_hz", 0.0, min=0.0, max=2000.0),
                          s.float("status_rate_hz", 1.0, positive=True, max=100.0),
                          _path(s, keys) if keys else None)
    from .service.publisher import is_loopback_endpoint, server_key_files  # no zmq import here

    if not is_loopback_endpoint(out.endpoint) and out.curve_key_dir is None:
        raise s.error("endpoint", out.endpoint,
                      "binding beyond loopback requires curve_key_dir (CURVE authentication)")
    if out.curve_key_dir is not None:
        secret, authorized = server_key_files(out.curve_key_dir)
        if not secret.is_file():
            raise s.error("curve_key_dir", keys, f"no {secret.name} in it")
        if not authorized.is_dir():
            raise s.error("curve_key_dir", keys, f"no {authorized.name}/ folder of client keys "
                          "in it (an unknown subscriber would get nothing, and neither would any)")
    s.finish()
    return out


def _log(s: TomlSection) -> LogSection:
    out = LogSection(s.bool("enabled", True), _path(s, s.str("directory", "/var/log/surveynav")),
                     s.float("rotate_mb", 1000.0, positive=True), s.float("rotate_min", 60.0, positive=True),
                     s.float("chunk_kb", 256.0, positive=True, max=16384.0),
                     s.float("flush_s", 1.0, positive=True, max=10.0))
    s.finish()
    return out


def _daemon(s: TomlSection) -> DaemonSettings:
    out = DaemonSettings(s.float("reorder_window_s", 1.0, positive=True, max=5.0),
                         s.float("sensor_wait_s", 30.0, min=0.0),
                         s.float("sensor_timeout_s", 1.0, positive=True),
                         s.float("reopen_min_s", 0.5, positive=True),
                         s.float("reopen_max_s", 10.0, positive=True))
    s.finish()
    return out


# -- the filter ------------------------------------------------------------------------------
def _engine_field(s: TomlSection, f: dataclasses.Field, default):
    """Read one EngineConfig field in the type of its default."""
    name = f.name
    if isinstance(default, bool):
        return s.bool(name)
    if isinstance(default, enum.Enum):
        choices = tuple(m.name.lower() for m in type(default))
        return type(default)[s.str(name, choices=choices).upper()]
    if isinstance(default, int) and not isinstance(default, float):
        return s.int(name)
    if isinstance(default, float):
        return s.float(name)
    if name == "ins_vms_windows":
        value = s.list(name)
        if not all(isinstance(w, list) and len(w) == 2 and all(isinstance(x, (int, float)) for x in w)
                   for w in value):
            raise s.error(name, value, "expected a list of [start_s, end_s] pairs")
        return tuple((float(a), float(b)) for a, b in value)
    if isinstance(default, tuple) and len(default) == 3:
        return s.vec3(name)
    raise s.error(name, s.data[name], "this filter setting cannot be set from a config file")


def engine_config(filt: TomlSection, overrides: dict) -> EngineConfig:
    """EngineConfig from ``[filter]`` (field names as keys) plus the sensor sections' values."""
    base = EngineConfig()
    values = {}
    for f in dataclasses.fields(EngineConfig):
        if filt.has(f.name):
            if f.name in overrides:
                raise filt.error(f.name, filt.data[f.name], "set in the sensor section instead")
            values[f.name] = _engine_field(filt, f, getattr(base, f.name))
    filt.finish()
    values.update(overrides)
    cfg = dataclasses.replace(base, **values)
    for name, value, reason in invalid_fields(cfg):
        raise filt.error(name, value, reason)
    return cfg


#: EngineConfig fields that come from the sensor sections, not [filter] (_sensor_overrides)
SENSOR_FIELDS = frozenset({"use_vms", "odometer_kind", "gnss_lever_arm_b", "vms_lever_arm_b",
                           "pulses_per_rev", "wheel_circumference_m"})


def _sensor_overrides(gnss: TomlSection | None, wheel: TomlSection | None,
                      wheel_settings: "WheelSettings | None") -> dict:
    from .nav.engine import OdometerKind
    from .protocols.wheel_can import Kind as WheelKind

    enabled = wheel_settings is not None and wheel_settings.enabled
    out: dict = {"use_vms": enabled}
    if enabled:
        speeds = wheel_settings.decode.kind is WheelKind.SPEEDS
        out["odometer_kind"] = OdometerKind.SPEED if speeds else OdometerKind.COUNTS
    if gnss is not None:
        out["gnss_lever_arm_b"] = gnss.vec3("lever_arm_m", (0.0, 0.0, 0.0))
    if wheel is not None:
        out["vms_lever_arm_b"] = wheel.vec3("lever_arm_m", (0.0, 0.0, 0.0))
        out["pulses_per_rev"] = wheel.float("pulses_per_rev", 500.0, positive=True)
        out["wheel_circumference_m"] = wheel.float("circumference_m", 1.9, positive=True)
    return out


# -- the whole file --------------------------------------------------------------------------
def load_settings(path: str | Path) -> Settings:
    """Read and validate a daemon config; raises ConfigError naming file, key and value."""
    root = load_toml(path)
    text = Path(path).read_text(encoding="utf-8")
    gnss_s = root.section("gnss") if root.has("gnss") else None
    wheel_s = root.section("wheel") if root.has("wheel") else None
    gnss = _gnss(gnss_s) if gnss_s is not None else None
    wheel = _wheel(wheel_s) if wheel_s is not None else None
    overrides = _sensor_overrides(gnss_s, wheel_s, wheel)
    for sec in (gnss_s, wheel_s):
        if sec is not None:
            sec.finish()
    outputs = root.section("outputs")
    settings = Settings(
        file=Path(path), text=text, daemon=_daemon(root.section("daemon")),
        imu=_imu(root.section("imu", required=True)), gnss=gnss,
        corrections=_corrections(root.section("corrections")), wheel=wheel,
        pps=_pps(root.section("pps")), initial=_initial(root.section("initial")),
        engine=engine_config(root.section("filter"), overrides),
        publish=_publish(root.section("publish")), log=_log(root.section("log")),
        gpsd=GpsdConfig.from_toml(outputs.section("gpsd")),
        nmea=NmeaConfig.from_toml(outputs.section("nmea")))
    outputs.finish()
    root.finish()
    return settings


# -- EngineConfig <-> JSON (the log records the exact filter settings of a run) -----------------
def engine_config_to_json(cfg: EngineConfig) -> dict:
    out = {}
    for f in dataclasses.fields(EngineConfig):
        v = getattr(cfg, f.name)
        if isinstance(v, enum.Enum):
            v = v.name
        elif isinstance(v, tuple):
            v = [list(x) if isinstance(x, tuple) else x for x in v]
        out[f.name] = v
    return out


def engine_config_from_json(data: dict) -> EngineConfig:
    base = EngineConfig()
    values = {}
    for f in dataclasses.fields(EngineConfig):
        if f.name not in data:
            continue
        default, v = getattr(base, f.name), data[f.name]
        if isinstance(default, enum.Enum):
            v = type(default)[v]
        elif isinstance(default, tuple):
            v = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        values[f.name] = v
    return dataclasses.replace(base, **values)
