"""``surveynav listen [--endpoint E] [--topic T] [--json]``: print what a running daemon publishes."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "print what a running daemon publishes"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--endpoint", default="tcp://127.0.0.1:5557",
                        help="the daemon's ZeroMQ PUB endpoint (default %(default)s)")
    parser.add_argument("--topic", action="append", choices=("solution", "status"),
                        help="only this topic (repeatable; default: all)")
    parser.add_argument("--json", action="store_true",
                        help="one JSON object per line: {\"topic\": ..., \"message\": {...}}")
    parser.add_argument("--count", type=int, default=0, metavar="N",
                        help="exit after N messages (default: run until interrupted)")
    parser.add_argument("--timeout", type=float, default=0.0, metavar="S",
                        help="exit with status 1 if nothing arrives for S seconds (0: wait forever)")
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


def run(args: argparse.Namespace) -> int:
    from ..service.publisher import subscribe

    import zmq

    from ..errors import ConfigError
    try:
        sock = subscribe(args.endpoint, args.topic, args.curve_secret, args.curve_server)
    except zmq.ZMQError as exc:
        raise ConfigError("<command line>", "--endpoint", args.endpoint,
                          f"{exc} (a ZeroMQ endpoint such as tcp://127.0.0.1:5557)") from None
    n = 0
    try:
        while args.count == 0 or n < args.count:
            if args.timeout and not sock.poll(int(args.timeout * 1000)):
                print(f"surveynav listen: nothing from {args.endpoint} for {args.timeout} s",
                      file=sys.stderr)
                return 1
            topic_b, body = sock.recv_multipart()[:2]
            topic, msg = topic_b.decode(), json.loads(body)
            if args.json:
                print(json.dumps({"topic": topic, "message": msg}), flush=True)
            else:
                print(_human(topic, msg), flush=True)
            n += 1
    except KeyboardInterrupt:
        pass
    finally:
        sock.close(linger=0)
    return 0
