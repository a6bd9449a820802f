"""What one published epoch costs the daemon's loop in the live outputs, against the number of
connected clients: the gpsd server (JSON watchers) and the NMEA output (TCP clients).

Prints figures, not pass/fail: ``.venv/bin/python benchmarks/bench_live_outputs.py [--clients 1,10,100]``.
Each client is a stand-in for an asyncio StreamWriter that takes the bytes (no sockets: the cost
measured is the outputs' own, what runs on the navigation loop's thread; the kernel's copy to
each socket comes on top). The epochs are admitted by the outputs' rate gates at 20 Hz, so every
publish builds and sends a full epoch (TPV, ATT, GST, and SKY on new fixes; GGA, RMC, VTG, GST,
HDT, ZDA). CPU time of this process, best of several repeats.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from outputs.conftest import T0, make_fix, make_solution  # noqa: E402  (the tests' fused track)

from surveynav.outputs.gpsd_server import GpsdConfig, GpsdServer, _Client  # noqa: E402
from surveynav.outputs.nmea_out import NmeaConfig, NmeaOutput  # noqa: E402

EPOCHS = 400  # 20 s at 20 Hz
REPEATS = 5


class _Transport:
    @staticmethod
    def get_write_buffer_size() -> int:
        return 0


class _Writer:
    """Takes the bytes an output writes to a client, as a connected StreamWriter would."""

    transport = _Transport()

    def __init__(self) -> None:
        self.bytes = 0

    def is_closing(self) -> bool:
        return False

    def write(self, data: bytes) -> None:
        self.bytes += len(data)


def _gpsd(clients: int) -> GpsdServer:
    server = GpsdServer(GpsdConfig(rate_hz=20.0))
    for _ in range(clients):
        client = _Client(_Writer())  # type: ignore[arg-type]
        client.watch = client.json = True
        server._clients.add(client)
    return server


def _nmea(clients: int) -> NmeaOutput:
    out = NmeaOutput(NmeaConfig(port=None, rate_hz=20.0))
    out._writers.update(_Writer() for _ in range(clients))  # type: ignore[arg-type]
    return out


def _cost(output, epochs: list) -> float:
    """CPU ms per published epoch, best of REPEATS."""
    best = math.inf
    for _ in range(REPEATS):
        began = time.process_time()
        for sol, fix in epochs:
            output.publish(sol, fix)
        best = min(best, (time.process_time() - began) / len(epochs))
        output._gate._last_slot = None  # replay the same epochs
    return best * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", default="1,10,100", help="comma-separated client counts")
    args = parser.parse_args()
    epochs = [(make_solution(T0 + k / 20.0), make_fix(T0 + k // 20)) for k in range(EPOCHS)]
    print(f"{'clients':>8} {'gpsd ms/epoch':>14} {'NMEA ms/epoch':>14}   (CPU, best of {REPEATS})")
    for n in (int(x) for x in args.clients.split(",")):
        print(f"{n:>8} {_cost(_gpsd(n), epochs):>14.3f} {_cost(_nmea(n), epochs):>14.3f}")


if __name__ == "__main__":
    main()
