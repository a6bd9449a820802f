"""Plays a simulated drive to a daemon in another process, in real time, for the benchmarks.

IMU samples go out as Chapter 10 1553 packets on UDP with a time packet at every whole GPS second
(the bridge's PPS-latched time tag), NMEA epochs on a pseudo-terminal. Past the end of the drive
the vehicle stays parked: the last second of (static) samples is repeated with advancing time, so
a soak run can last as long as wanted. ``on_sent(t, monotonic_ns)`` reports each IMU sample as it
leaves, for latency measurements.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import socket
import threading
import time
from typing import Callable, Iterator

from ..protocols import ch10_1553 as c10
from ..protocols.nmea_build import DEFAULT_LEAP_SECONDS, fix_to_nmea
from ..sim.drive import SimDrive
from ..sim.imu_encode import ch10_messages, encode_packet, encode_time_packet, encode_udp
from ..types import GnssFix, ImuSample


#: s after its epoch that the feeder writes a fix's NMEA (and what its configs declare)
NMEA_LATENCY_S = 0.05


def parked_forever(drive: SimDrive, rate_hz: float) -> Iterator[ImuSample]:
    """The drive's IMU samples, then its last second repeated with advancing time."""
    yield from drive.imu
    n = max(1, round(rate_hz))
    tail, k = drive.imu[-n:], 1
    while True:
        for s in tail:
            yield dataclasses.replace(s, t=s.t + k * n / rate_hz)
        k += 1


def fixes_forever(drive: SimDrive) -> Iterator[GnssFix]:
    yield from drive.gnss
    last, k = drive.gnss[-1], 1
    while True:
        yield dataclasses.replace(last, t=last.t + k)
        k += 1


class LiveFeeder:
    """Sends IMU datagrams to ``udp_addr`` and NMEA to ``nmea_write`` at the drive's own pace."""

    def __init__(self, drive: SimDrive, ins_map: c10.InsMap, udp_addr: tuple[str, int], *,
                 rate_hz: float, nmea_write: Callable[[bytes], None] | None = None,
                 on_sent: Callable[[float, int], None] | None = None,
                 nmea_latency_s: float = NMEA_LATENCY_S) -> None:
        self.drive, self.map, self.addr, self.rate_hz = drive, ins_map, udp_addr, rate_hz
        self.nmea_write, self.on_sent, self.nmea_latency_s = nmea_write, on_sent, nmea_latency_s
        self.sent = 0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def start(self) -> "LiveFeeder":
        start = time.monotonic() + 0.2
        self._threads = [threading.Thread(target=self._imu, args=(start,), daemon=True)]
        if self.nmea_write is not None:
            self._threads.append(threading.Thread(target=self._gnss, args=(start,), daemon=True))
        for th in self._threads:
            th.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(2.0)
        self._sock.close()

    def _wait(self, due: float) -> bool:
        delay = due - time.monotonic()
        return delay > 0 and self._stop.wait(delay)

    def _imu(self, start: float) -> None:
        t0 = self.drive.imu[0].t
        rtc_hz, modulus = self.map.rtc_hz, self.map.counter_modulus or 1 << 16
        next_second = math.ceil(t0)
        for i, s in enumerate(parked_forever(self.drive, self.rate_hz)):
            if self._wait(start + (s.t - t0)) or self._stop.is_set():
                return
            rtc = round((s.t - t0) * rtc_hz)
            packets = encode_packet(ch10_messages(s, i % modulus, self.map, rtc,
                                                      mounting=self.map.mounting),
                                        channel_id=self.map.channel_id or 1, sequence=i, rtc=rtc)
            if s.t >= next_second:
                when = c10.GPS_EPOCH + _dt.timedelta(seconds=next_second)
                packets += encode_time_packet(when, round((next_second - t0) * rtc_hz), sequence=i)
                next_second += 1
            datagram = encode_udp(packets, i)
            # Taken before the send: a receiver of higher priority (SCHED_FIFO) runs the moment
            # the datagram lands, before this thread returns from sendto.
            sent_ns = time.monotonic_ns()
            try:
                self._sock.sendto(datagram, self.addr)
            except OSError:
                continue
            self.sent += 1
            if self.on_sent is not None:
                self.on_sent(s.t, sent_ns)

    def _gnss(self, start: float) -> None:
        t0 = self.drive.imu[0].t
        for fix in fixes_forever(self.drive):
            if self._wait(start + (fix.t - t0) + self.nmea_latency_s) or self._stop.is_set():
                return
            try:
                self.nmea_write(fix_to_nmea(fix))
            except OSError:
                return


# -- a daemon in its own process, fed by a LiveFeeder (benchmarks) ---------------------------------
def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def initial_section(drive: SimDrive) -> str:
    """``[initial]`` given as the truth at the drive's first IMU epoch (no alignment needed)."""
    tr = drive.truth
    i = tr.index_at(drive.imu[0].t - 1.0 / 200.0)
    v = ", ".join(f"{x:.6f}" for x in tr.vel_ned[i])
    return (f'[initial]\nmode = "given"\nlat_deg = {math.degrees(tr.lat[i]):.10f}\n'
            f"lon_deg = {math.degrees(tr.lon[i]):.10f}\nh_m = {tr.h[i]:.4f}\n"
            f"vel_ned_m_s = [{v}]\nroll_deg = {math.degrees(tr.roll[i]):.6f}\n"
            f"pitch_deg = {math.degrees(tr.pitch[i]):.6f}\n"
            f"heading_deg = {math.degrees(tr.heading[i]) % 360.0:.6f}\n")


def bench_config(folder, *, rate_hz: float, gnss: bool, align_s: float, message_map: str,
                 log: bool = True, initial: str = "") -> tuple[str, int, str, str | None]:
    """A daemon config for the benchmarks; returns (path, udp port, endpoint, pty link)."""
    from pathlib import Path

    folder = Path(folder)
    udp, endpoint = free_port(socket.SOCK_DGRAM), f"tcp://127.0.0.1:{free_port()}"
    link = str(folder / "ttyGNSS") if gnss else None
    gnss_part = (f'[gnss]\ndevice = "{link}"\nrate_hz = 1.0\nend_sentence = "ZDA"\n'
                 f"nmea_latency_s = {NMEA_LATENCY_S}\nlever_arm_m = [0.3, -0.1, -1.2]\n") if gnss else ""
    text = (f'[daemon]\n[imu]\nprotocol = "ch10"\nport = {udp}\n'
            f'message_map = "{message_map}"\nrate_hz = {rate_hz}\n{gnss_part}'
            f"[filter]\nalign_s = {align_s}\n[publish]\nendpoint = \"{endpoint}\"\n"
            f'[log]\nenabled = {"true" if log else "false"}\ndirectory = "{folder}/runs"\n'
            + initial)
    path = folder / "bench.toml"
    path.write_text(text)
    return str(path), udp, endpoint, link


# -- a raw log written faster than real time, through the daemon's own data path -----------------
class NullEngine:
    """Takes samples, returns nothing: recording (and a test of the data path) needs the data
    path, not the filter."""

    mode = None

    def add_imu(self, s):
        return None

    def add_gnss(self, f):
        pass

    def add_wheel(self, w):
        pass

    def add_odometer(self, o):
        pass

    def initialize(self, *args):
        pass


def record_log_offline(drive: SimDrive, settings, folder) -> "Path":
    """Write the MCAP log the daemon would write for ``drive`` (bridge, NMEA, encoder bytes with
    their stamps), as fast as the pipeline goes; arrival times are synthetic but consistent."""
    from pathlib import Path

    from ..protocols.ch10_1553 import load_ins_map
    from ..sim.standin_bridge import bridge_datagrams
    from ..sim.standin_can import encoder_frames
    from .pipeline import Pipeline
    from .rawlog import LogSettings, RawLog
    from .recipe import build_channels, recipe_metadata
    from .sensors import Stamping
    from .sources import can_frame_bytes
    from .timing import TimeKeeper

    t0 = drive.imu[0].t
    host = lambda t, lag: 10**12 + round((t - t0 + lag) * 1e9)
    events = [(host(t0 + dt, 0.002), "imu", d) for dt, d in
              bridge_datagrams(drive.imu, load_ins_map(str(settings.imu.message_map)))]
    leap = settings.gnss.leap_seconds if settings.gnss is not None else DEFAULT_LEAP_SECONDS
    events += [(host(f.t, NMEA_LATENCY_S), "gnss", fix_to_nmea(f, leap_seconds=leap))
               for f in drive.gnss]
    if settings.wheel is not None and settings.wheel.enabled:
        events += [(host(m.timestamp, 0.001), "wheel", can_frame_bytes(m))
                   for m in encoder_frames(drive.wheel)]
    events.sort(key=lambda e: e[0])
    log = RawLog(LogSettings(Path(folder), queue_max=10**7), metadata=recipe_metadata(settings))
    log.start()
    tk = TimeKeeper(use_pps=False, gnss_latency_ns=round(NMEA_LATENCY_S * 1e9))
    channels = build_channels(settings)
    stamps = {n: Stamping(c.kind, tk.host, 100.0, 0.0) for n, c in channels.items()}
    pipe = Pipeline(channels, stamps, tk, NullEngine(), settings.daemon.reorder_window_s,
                    lambda sol: None, log,
                    nominal_hz={"imu": settings.imu.rate_hz, "gnss": 1.0, "wheel": 50.0})
    for host_ns, name, raw in events:
        pipe.on_bytes(name, raw, host_ns)
    log.close(timeout=120.0)
    return log.path
