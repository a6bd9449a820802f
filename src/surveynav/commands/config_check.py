"""``surveynav run --config FILE --check``: what a valid config sets up, and what is absent now.

A config that loads is valid (:func:`surveynav.settings.load_settings` raised otherwise, naming
the file, key and value). What this adds is the state of the machine the config points at, as an
integrator checks it before enabling the service (or in ``ExecStartPre=``): which devices are
there *now*, whether the log directory can be written. Those are warnings, not errors: the daemon
waits for a missing device and reopens it with backoff, and it navigates on when logging fails.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from urllib.parse import urlsplit

from ..nav.engine_config import EngineConfig
from ..settings import SENSOR_FIELDS, Settings
from .argtypes import OutputPathError, check_output_dir


@dataclasses.dataclass(frozen=True)
class Line:
    """One row of the check: a part of the config, what it sets up, a warning or None."""

    part: str
    what: str
    warning: str | None = None


def _serial_device(url: str) -> Path | None:
    parts = urlsplit(url)
    return Path(parts.path) if parts.scheme == "serial" else None


def _point(lever_arm_m) -> str:
    """Where an output reports, if not at the IMU."""
    if not any(lever_arm_m):
        return ""
    arm = ", ".join(f"{x:g}" for x in lever_arm_m)
    return f", at the point [{arm}] m (x fwd, y right, z down) from the IMU"


def _device_warning(device: Path | None) -> str | None:
    if device is None or device.exists():
        return None
    return f"{device} is not there now (the daemon waits for it and reopens it with backoff)"


def _can_warning(interface: str, channel: str) -> str | None:
    if interface != "socketcan" or Path("/sys/class/net", channel).exists():
        return None
    return f"no CAN interface {channel} now (ip link; the daemon reopens the bus with backoff)"


def _log_warning(directory: Path) -> str | None:
    """Whether the daemon could create and write files in ``directory`` (created if missing):
    the check the offline commands make of an output folder."""
    try:
        check_output_dir(directory)
    except OutputPathError as exc:
        return f"{exc}: no raw log (navigation goes on; the service's tmpfiles entry creates its log directory)"
    return None


def _rate(hz: float, every: str) -> str:
    return every if hz == 0.0 else f"{hz:g} Hz"


def _same(a, b) -> bool:
    """Equal, floats to the 6 digits a config file writes them with (1.45444e-07 rad/s is the
    default 0.03 deg/h, not a change of it)."""
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        try:
            return math.isclose(float(a), float(b), rel_tol=1e-5, abs_tol=0.0)
        except (TypeError, ValueError):
            return False
    return a == b


def check_lines(settings: Settings) -> list[Line]:
    """The rows of the check, in the config's order of sections."""
    s = settings
    imu = s.imu
    lines = [Line("imu", f"{imu.protocol.value}, {imu.source.description}, {imu.rate_hz:g} Hz",
                  _device_warning(_serial_device(imu.source.url)))]
    if s.gnss is None:
        lines.append(Line("gnss", "none (INS/VMS or free inertial only)"))
    else:
        g = s.gnss
        lines.append(Line("gnss", f"NMEA, {g.source.description}, {g.rate_hz:g} Hz, GPS-UTC "
                                  f"{g.leap_seconds} s", _device_warning(_serial_device(g.source.url))))
    c = s.corrections
    if c.enabled:
        what = c.source or c.caster
        if c.credentials_file is not None:
            what += f" (credentials {c.credentials_file})"
        lines.append(Line("corrections", what))
    else:
        lines.append(Line("corrections", "off"))
    if s.wheel is None or not s.wheel.enabled:
        lines.append(Line("wheel", "none (no VMS: DGPS/INS or free inertial)"))
    else:
        w = s.wheel
        lines.append(Line("wheel", f"CAN {w.interface} {w.channel}, DBC {w.dbc}, {w.rate_hz:g} Hz",
                          _can_warning(w.interface, w.channel)))
    p = s.pps
    if p.source.value in ("serial_dcd", "kernel"):  # the sources that open a device
        lines.append(Line("pps", f"{p.source.value} {p.device}", _device_warning(Path(p.device))))
    else:
        lines.append(Line("pps", p.source.value))
    init = s.initial
    lines.append(Line("initial", "static alignment" if init.mode.value == "align" else
                      f"given state at {init.lat_deg:.7f} deg, {init.lon_deg:.7f} deg, "
                      f"{init.h_m:.2f} m, heading {init.heading_deg:.2f} deg"))
    default = EngineConfig()
    changed = [f"{f.name} = {getattr(s.engine, f.name)!r}" for f in dataclasses.fields(EngineConfig)
               if f.name not in SENSOR_FIELDS
               and not _same(getattr(s.engine, f.name), getattr(default, f.name))]
    lines.append(Line("filter", f"{len(changed)} setting(s) differ from the defaults"
                      + (": " + ", ".join(changed) if changed else "")))
    pub = s.publish
    lines.append(Line("publish", f"ZeroMQ PUB {pub.endpoint}"
                      + (f", CURVE keys {pub.curve_key_dir}" if pub.curve_key_dir else "")
                      + f", solution {_rate(pub.solution_rate_hz, 'every IMU epoch')}, status "
                        f"{pub.status_rate_hz:g} Hz"))
    gpsd = s.gpsd
    lines.append(Line("gpsd", f"gpsd protocol on {gpsd.bind}:{gpsd.port}, {gpsd.rate_hz:g} Hz"
                      + _point(gpsd.lever_arm_m) if gpsd.enabled else "off"))
    n = s.nmea
    if n.enabled:
        where = [f"TCP {n.bind}:{n.port}"] if n.port is not None else []
        if n.serial_device:
            where.append(f"serial {n.serial_device} @ {n.baud}")
        lines.append(Line("nmea", f"{', '.join(n.sentences)} at {n.rate_hz:g} Hz on "
                          + " and ".join(where) + _point(n.lever_arm_m),
                          _device_warning(Path(n.serial_device)) if n.serial_device
                          and "://" not in n.serial_device else None))
    else:
        lines.append(Line("nmea", "off"))
    log = s.log
    if log.enabled:
        lines.append(Line("log", f"MCAP in {log.directory}, a new file every {log.rotate_mb:g} MB "
                                 f"or {log.rotate_min:g} min", _log_warning(log.directory)))
    else:
        lines.append(Line("log", "off (no raw log: the run cannot be reprocessed)"))
    return lines


def format_check(settings: Settings, lines: list[Line]) -> str:
    """The text ``--check`` prints: a verdict line, then one row per part with its warnings."""
    width = max(len(x.part) for x in lines)
    out = [f"{settings.file}: valid"]
    for x in lines:
        out.append(f"  {x.part:<{width}}  {x.what}")
        if x.warning:
            out.append(f"  {'':<{width}}  warning: {x.warning}")
    warned = sum(1 for x in lines if x.warning)
    out.append(f"{warned} warning(s)" if warned else "no warnings")
    return "\n".join(out)
