"""A pseudo-terminal serial device fed from a byte stream: a GNSS receiver (or serial IMU) stand-in.

:class:`PtyStandin` opens a pty, puts it in raw mode and, from a thread, writes the chunks of a
schedule ``[(t_rel_s, bytes), ...]`` at their times (divided by ``speed``). The driver under test
opens :attr:`PtyStandin.path` with pyserial like a real port. What the driver writes (e.g. RTCM
forwarded to the receiver) is collected in :attr:`PtyStandin.received`.

With ``link`` (e.g. ``/tmp/x/ttyGNSS``) the slave is reached through a symlink, as a udev rule
gives a stable name to a USB receiver: :meth:`vanish` closes the pty (the driver sees the device
disappear) and :meth:`reappear` opens a new one behind the same link.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty
from pathlib import Path
from typing import Iterable, Sequence

from ..protocols.nmea import DEFAULT_LEAP_SECONDS
from ..protocols.nmea_build import fix_to_nmea
from ..types import GnssFix

Schedule = Sequence[tuple[float, bytes]]


def nmea_schedule(fixes: Iterable[GnssFix], *, leap_seconds: int = DEFAULT_LEAP_SECONDS,
                  talker: str = "GN") -> list[tuple[float, bytes]]:
    """One epoch of NMEA per fix, at the fix's time relative to the first fix."""
    out: list[tuple[float, bytes]] = []
    t0: float | None = None
    for fix in fixes:
        t0 = fix.t if t0 is None else t0
        out.append((fix.t - t0, fix_to_nmea(fix, talker=talker, leap_seconds=leap_seconds)))
    return out


def file_schedule(path: str | Path, *, bps: float = 11520.0, chunk: int = 256) -> list[tuple[float, bytes]]:
    """A recorded capture cut into chunks paced at ``bps`` bytes/s (11520: 115200 baud, 8N1).
    Lines starting with ``#`` (the provenance header) are left out."""
    data = b"".join(line for line in Path(path).read_bytes().splitlines(True)
                    if not line.startswith(b"#"))
    return [(i / bps, data[i : i + chunk]) for i in range(0, len(data), chunk)]


class PtyStandin:
    def __init__(self, schedule: Schedule = (), *, speed: float = 1.0,
                 link: str | Path | None = None, loop: bool = False) -> None:
        self.schedule = list(schedule)
        self.speed = speed
        self.link = Path(link) if link is not None else None
        self.loop = loop
        self.received = bytearray()
        self.written = 0  # bytes handed to the driver side
        self._master: int | None = None
        self._slave: int | None = None
        self._slave_name = ""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._extra = bytearray()  # bytes queued with write()
        self._open_pty()

    @property
    def path(self) -> str:
        """What the driver opens: the stable link if one was given, else /dev/pts/N."""
        return str(self.link) if self.link is not None else self._slave_name

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no CR/LF translation: bytes pass through unchanged
        os.set_blocking(master, False)
        with self._lock:
            self._master, self._slave = master, slave
            self._slave_name = os.ttyname(slave)
        if self.link is not None:
            tmp = self.link.with_name(self.link.name + ".new")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self._slave_name)
            tmp.replace(self.link)  # atomic: the driver never sees a half-made link

    def start(self, at_ns: int | None = None) -> "PtyStandin":
        """Play the schedule from now, or with its time 0 at host ``time.monotonic_ns()`` ``at_ns``
        (so that it agrees with other stand-ins scheduled from the same anchor)."""
        if self._thread is not None:
            return self
        self._stop.clear()
        start = time.monotonic() if at_ns is None else at_ns / 1e9
        self._thread = threading.Thread(target=self._run, args=(start,), name="pty-standin",
                                        daemon=True)
        self._thread.start()
        return self

    def write(self, data: bytes) -> None:
        """Queue bytes to send as soon as possible (in addition to the schedule)."""
        with self._lock:
            self._extra += data

    def vanish(self) -> None:
        """Close the pty: the device disappears from under the driver (reads fail with EIO)."""
        if self.link is not None:  # first, so a reopen cannot reach the dying pty
            self.link.unlink(missing_ok=True)
        with self._lock:
            fds, self._master, self._slave = (self._master, self._slave), None, None
        for fd in fds:
            if fd is not None:
                os.close(fd)

    def reappear(self) -> None:
        """A new pty behind the same link, as when a USB receiver is plugged back in."""
        self._open_pty()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        self.vanish()

    def __enter__(self) -> "PtyStandin":
        """Only closes on exit; call :meth:`start` once the driver has opened the port, since
        pyserial flushes the input buffer on open (bytes sent before would be lost)."""
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self, start: float) -> None:
        index = 0
        while not self._stop.is_set():
            if index >= len(self.schedule) and self.loop and self.schedule:
                index, start = 0, time.monotonic()
            now = time.monotonic()
            if index < len(self.schedule) and now >= start + self.schedule[index][0] / self.speed:
                # every chunk that is due goes out now, not after the next wait: a serial IMU's
                # frames must leave at their own times (arrival is what stamps them)
                while (index < len(self.schedule)
                       and now >= start + self.schedule[index][0] / self.speed):
                    self.write(self.schedule[index][1])
                    index += 1
                self._pump(0.0)
                continue
            due = (start + self.schedule[index][0] / self.speed
                   if index < len(self.schedule) else now + 0.05)
            self._pump(max(0.0, min(0.05, due - now)))

    def _pump(self, timeout: float) -> None:
        """Send queued bytes and collect what the driver wrote, waiting at most ``timeout``."""
        with self._lock:
            master = self._master
        if master is None:
            time.sleep(timeout)
            return
        try:
            readable, _, _ = select.select([master], [], [], timeout)
            if readable:
                self.received += os.read(master, 65536)
            with self._lock:
                if self._extra:
                    sent = os.write(master, self._extra)
                    del self._extra[:sent]
                    self.written += sent
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:  # closed by vanish() meanwhile; the next loop sees master None
            pass
