"""``surveynav listen [--endpoint E] [--topic T] [--json]``: print what a running daemon publishes."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from urllib.parse import urlsplit

from .argtypes import non_negative_int, non_negative_seconds

HELP = "print what a running daemon publishes"
QUIET_NOTE_S = 5.0  # s of silence after which listen says (once) that nothing is arriving


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--endpoint", default="tcp://127.0.0.1:5557",
                        help="the daemon's ZeroMQ PUB endpoint (default %(default)s)")
    parser.add_argument("--topic", action="append", choices=("solution", "status"),
                        help="only this topic (repeatable; default: all)")
    parser.add_argument("--json", action="store_true",
                        help="one JSON object per line: {\"topic\": ..., \"message\": {...}}")
    parser.add_argument("--count", type=non_negative_int, default=0, metavar="N",
                        help="exit after N messages (default: run until interrupted)")
    parser.add_argument("--timeout", type=non_negative_seconds, default=0.0, metavar="S",
                        help="exit with status 1 if nothing arrives for S seconds (0: wait "
                             f"forever, saying so on stderr after {QUIET_NOTE_S:g} s of silence)")
    parser.add_argument("--curve-secret", type=Path, metavar="FILE",
                        help="this client's CURVE secret key file (zmq.auth certificate)")
    parser.add_argument("--curve-server", type=Path, metavar="FILE",
                        help="the daemon's CURVE public key file")


def _human(topic: str, msg: dict) -> str:
    from ..service.status import status_line

    if topic == "status":
        return "status   " + status_line(msg, None).strip() + \
            f"  log {msg['log'].get('state')} {msg['log'].get('size_bytes', 0)} B"
    if msg.get("lat_deg") is None:
        return f"solution {msg.get('mode')}"
    return (f"solution {msg['gps_week']}:{msg['gps_sow_s']:.3f} {msg['mode']:<9} "
            f"{msg['lat_deg']:.8f} {msg['lon_deg']:.8f} {msg['h_m']:.3f} "
            f"rpy {msg['roll_deg']:.3f} {msg['pitch_deg']:.3f} {msg['heading_deg']:.3f}")


def _check_endpoint(endpoint: str) -> None:
    """A tcp:// endpoint's port must be one (ZeroMQ takes 99999 and never connects)."""
    from ..errors import ConfigError

    parts = urlsplit(endpoint)
    if parts.scheme != "tcp":
        return
    try:
        port = parts.port
    except ValueError:
        port = None
    if port is None or not 1 <= port <= 65535:
        raise ConfigError("<command line>", "--endpoint", endpoint,
                          "expected tcp://HOST:PORT with PORT 1-65535")


def _decode(frames: list[bytes]) -> tuple[str, dict] | str:
    """(topic, message) of a surveynav message, or why it is not one."""
    if len(frames) < 2:
        return f"{len(frames)} frame(s), not topic and body"
    topic = frames[0].decode("utf-8", "replace")
    try:
        msg = json.loads(frames[1])
    except ValueError:
        return f"topic {topic!r}: the body is not JSON"
    if not isinstance(msg, dict) or msg.get("schema") != 1:
        return f"topic {topic!r}: not surveynav schema 1"
    return topic, msg


def run(args: argparse.Namespace) -> int:
    from ..service.publisher import subscribe

    import zmq

    from ..errors import ConfigError
    _check_endpoint(args.endpoint)
    try:
        sock = subscribe(args.endpoint, args.topic, args.curve_secret, args.curve_server)
    except zmq.ZMQError as exc:
        raise ConfigError("<command line>", "--endpoint", args.endpoint,
                          f"{exc} (a ZeroMQ endpoint such as tcp://127.0.0.1:5557)") from None
    n = 0
    noted: set[str] = set()
    try:
        while args.count == 0 or n < args.count:
            if args.timeout:
                if not sock.poll(int(args.timeout * 1000)):
                    print(f"surveynav listen: nothing from {args.endpoint} for {args.timeout:g} s",
                          file=sys.stderr)
                    return 1
            elif not sock.poll(int(QUIET_NOTE_S * 1000)):
                print(f"surveynav listen: nothing from {args.endpoint} for {QUIET_NOTE_S:g} s; "
                      "still waiting (is the daemon running? systemctl status surveynav; "
                      "--endpoint names another)", file=sys.stderr, flush=True)
                sock.poll()  # wait on, silently, until something comes
            got = _decode(sock.recv_multipart())
            if isinstance(got, str):
                if got not in noted:  # once per kind: a foreign publisher may send many
                    noted.add(got)
                    print(f"surveynav listen: skipped a message from {args.endpoint}: {got}",
                          file=sys.stderr, flush=True)
                continue
            topic, msg = got
            if args.json:
                print(json.dumps({"topic": topic, "message": msg}), flush=True)
            else:
                try:
                    line = _human(topic, msg)
                except (KeyError, TypeError, ValueError, AttributeError):
                    line = f"{topic} {json.dumps(msg)}"  # a field missing: print it whole
                print(line, flush=True)
            n += 1
    except KeyboardInterrupt:
        pass
    finally:
        sock.close(linger=0)
    return 0
