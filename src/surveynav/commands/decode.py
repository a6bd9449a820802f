"""``surveynav decode FORMAT FILE``: a capture -> one JSON object per decoded record, then a summary.

Output (stdout, one JSON object per line)::

    {"type": "imu", "source": "xsens", ...}          one per record (gnss_fix, rtcm3, imu, can)
    {"type": "summary", "records": N, "bad_frames": N, "bytes": N}

IMU increments are printed in the sensor's frame unless the 1553 map (``--config``, ch10) gives a
mounting. For ``can`` the capture is a python-can log (candump ``.log``, ``.asc``, ``.blf``), decoded
with ``--dbc`` and ``--message``; ``bytes`` then counts the payload bytes of every frame read and
``bad_frames`` the frames of the chosen message that its DBC layout cannot decode.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable, Iterable, TextIO

from ..errors import ConfigError, DatasetError

HELP = "decode a capture (nmea, rtcm3, xsens, kvh, ch10, can) to JSON"
FORMATS = ("nmea", "rtcm3", "xsens", "kvh", "ch10", "can")
# The 1553 message map: drivers/ of a checkout, else where `pip install` puts drivers/
# (pyproject.toml's data-files: <prefix>/share/surveynav/drivers).
_MAP_PLACES = (Path(__file__).resolve().parents[3] / "drivers" / "ins-1553.toml",
               Path(sys.prefix) / "share" / "surveynav" / "drivers" / "ins-1553.toml")
DEFAULT_INS_MAP = next((p for p in _MAP_PLACES if p.is_file()), _MAP_PLACES[0])
_CHUNK = 65536  # bytes per read: small enough to stream a long capture, large enough to be fast


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("format", choices=FORMATS, metavar="FORMAT", help=", ".join(FORMATS))
    parser.add_argument("file", metavar="FILE", help="the capture (raw bytes; a CAN log for can)")
    parser.add_argument("--dbc", metavar="FILE", help="can: the DBC file describing the frames")
    parser.add_argument("--message", metavar="NAME", help="can: the DBC message to decode")
    parser.add_argument("--config", metavar="FILE",
                        help=f"ch10: the 1553 message map (default {DEFAULT_INS_MAP.name} in drivers/)")


def run(args: argparse.Namespace, out: TextIO | None = None) -> int:
    out = sys.stdout if out is None else out
    path = Path(args.file)
    if not path.is_file():
        raise DatasetError(f"{path}: no such file")
    if args.config is not None and args.format != "ch10":
        raise ConfigError("<command line>", "--config", args.config,
                          "only ch10 reads a message map (xsens and kvh frames describe themselves)")
    if args.format == "can":
        records, bad, nbytes = _decode_can(path, args.dbc, args.message, out)
    else:
        parser, to_json = _byte_decoder(args.format, args.config)
        records = 0
        with path.open("rb") as fh:
            for raw, record in _records(parser, fh):
                obj = to_json(raw, record)
                if obj is not None:
                    _emit(out, obj)
                    records += 1
        bad, nbytes = parser.stats.bad_frames, parser.stats.bytes
    _emit(out, {"type": "summary", "records": records, "bad_frames": bad, "bytes": nbytes})
    if records == 0 and nbytes > 0:  # a capture of another format, or of nothing but noise
        print(f"surveynav decode: warning: no {args.format} record in the {nbytes} bytes of "
              f"{path.name} ({bad} bad frame(s)): is it a {args.format} capture?", file=sys.stderr)
    return 0


def _records(parser, fh) -> Iterable[tuple[bytes, object]]:
    while chunk := fh.read(_CHUNK):
        yield from parser.feed(chunk)
    flush = getattr(parser, "flush", None)  # NMEA: the last epoch closes at the end of the file
    if flush is not None:
        yield from flush()


def _emit(out: TextIO, obj: dict) -> None:
    out.write(json.dumps(obj, separators=(", ", ": ")) + "\n")


def imu_json(record) -> dict:
    """The JSON object of an :class:`~surveynav.protocols.imu_frames.ImuRecord`."""
    out = {"type": "imu", "source": record.source, "counter": record.counter,
           "time_ns": record.time_ns, "dtheta": list(record.dtheta), "dvel": list(record.dvel),
           "status": record.status, "missed": record.missed}
    if record.temperature is not None:
        out["temperature"] = record.temperature
    return out


def time_json(record) -> dict:
    """The JSON object of a Chapter 10 time packet (:class:`~surveynav.protocols.ch10_1553.Ch10Time`)."""
    return {"type": "ch10_time", "rtc_ns": record.rtc_ns, "time": record.time.isoformat(),
            "time_format": record.time_format, "source": record.source}


def _byte_decoder(fmt: str, config: str | None) -> tuple[object, Callable[[bytes, object], dict | None]]:
    if fmt == "xsens":
        from ..protocols.xsens import XsensParser
        return XsensParser(), lambda raw, r: imu_json(r)
    if fmt == "kvh":
        from ..protocols.kvh import KvhParser
        return KvhParser(), lambda raw, r: imu_json(r)
    if fmt == "ch10":
        from ..protocols.ch10_1553 import Ch10Parser, Ch10Time, load_ins_map
        return Ch10Parser(load_ins_map(config or str(DEFAULT_INS_MAP))), lambda raw, r: (
            time_json(r) if isinstance(r, Ch10Time) else imu_json(r))
    if fmt == "nmea":
        from ..protocols import nmea
        # one record per epoch: the parser also yields each sentence, which decode does not print
        return nmea.NmeaParser(), lambda raw, r: (None if isinstance(r, nmea.NmeaSentence)
                                                  else nmea.decode_json(r))
    from ..protocols import rtcm
    return rtcm.Rtcm3Parser(), lambda raw, r: rtcm.decode_json(r, raw)


def _decode_can(path: Path, dbc: str | None, message: str | None, out: TextIO) -> tuple[int, int, int]:
    import can

    if not dbc or not message:
        raise ConfigError("<command line>", "--dbc/--message", (dbc, message),
                          "decode can needs --dbc FILE and --message NAME")
    from ..protocols.wheel_can import load_dbc

    db = load_dbc(dbc)  # an unreadable or unknown-format file: ConfigError naming it
    try:
        spec = db.get_message_by_name(message)
    except KeyError:
        raise ConfigError(dbc, "--message", message, "no such message in the DBC") from None
    records = bad = nbytes = 0
    for msg in _can_frames(can, path):
        nbytes += len(msg.data)
        if msg.arbitration_id != spec.frame_id or msg.is_error_frame or msg.is_remote_frame:
            continue
        try:
            signals = spec.decode(bytes(msg.data), decode_choices=False, scaling=True)
        except Exception:  # cantools raises DecodeError, ValueError, struct.error on bad payloads
            bad += 1
            continue
        _emit(out, {"type": "can", "t": msg.timestamp, "id": msg.arbitration_id,
                    "signals": {k: _plain(v) for k, v in signals.items()}})
        records += 1
    return records, bad, nbytes


def _can_frames(can, path: Path) -> Iterable:
    if path.suffix.lower() not in (".log", ".asc", ".blf"):
        raise DatasetError(f"{path}: decode can reads candump .log, .asc or .blf")
    try:
        yield from can.LogReader(str(path))
    except ValueError as exc:  # a malformed line: python-can stops the file there
        raise DatasetError(f"{path}: {exc}") from None


def _plain(value: object) -> int | float | str:
    if isinstance(value, (int, float)):
        return value
    return str(value)
