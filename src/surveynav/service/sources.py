"""Driver tasks: bytes from transports into the daemon without blocking the loop.

* :class:`StreamSource` -- any :class:`~surveynav.transports.base.Transport` (serial, TCP, UDP,
  file) behind :class:`~surveynav.transports.backoff.Reopening`. While the device is open the
  loop waits on its ``fileno()`` (``loop.add_reader``); while it is down (or has no descriptor)
  a light poll lets ``Reopening`` retry with backoff; while it is open but silent it is read
  every ``_IDLE_CHECK_S`` anyway, so that a UDP bridge's silence is noticed and its socket
  rebound. A vanished device never stops the others.
* :class:`CanSource` -- python-can with a :class:`can.Notifier` bound to the asyncio loop
  (python-can reads in its own thread where the interface blocks), each frame serialized as a
  16-byte SocketCAN ``can_frame`` so that the log holds what the bus carried.
* Thread-based sources (PPS on TIOCMIWAIT, the NTRIP client) hand their events over with
  ``loop.call_soon_threadsafe``.

Every callback receives ``(raw, host_ns)`` with ``host_ns`` the host monotonic ns at arrival:
``time.monotonic_ns()`` when the loop reads a stream, the frame's own receive time for CAN
(:func:`arrival_ns`).
"""

from __future__ import annotations

import asyncio
import logging
import struct
import time
from typing import Callable

from ..transports.backoff import Backoff, LinkState, Reopening
from ..transports.base import Transport, open_transport

log = logging.getLogger(__name__)

OnBytes = Callable[[bytes, int], None]

# While a device is down (or a transport has no descriptor) it is polled this often: often
# enough to pick a stand-in or a replugged receiver up within a tenth of a second.
_POLL_S = 0.05
# Reads per wake-up before yielding to the other drivers (a flood on one port cannot starve them).
_MAX_READS = 64
# While a device is open but says nothing, it is read this often anyway: a transport that can
# only tell its failure by silence (a UDP bridge, ``?silence=S``) raises on such a read, and
# Reopening then rebinds it; for the others a read of an idle device is an empty read.
_IDLE_CHECK_S = 0.5
CAN_FRAME = struct.Struct("<IB3x8s")  # struct can_frame: can_id (with EFF/RTR/ERR flags), dlc, data
CAN_EFF_FLAG = 0x80000000


class StreamSource:
    """Reads one transport from the asyncio loop and hands every chunk to ``on_bytes``."""

    def __init__(self, name: str, transport: Transport | str, on_bytes: OnBytes, *,
                 backoff: Backoff | None = None, read_size: int = 65536) -> None:
        self.name = name
        inner = open_transport(transport) if isinstance(transport, str) else transport
        self.link = Reopening(inner, backoff=backoff, name=name)
        self.on_bytes = on_bytes
        self.read_size = read_size
        self.bytes = 0
        self._fd: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._poll: asyncio.TimerHandle | None = None
        self._idle: asyncio.TimerHandle | None = None
        self._quiet = True  # nothing read since the last idle check
        self._closed = False

    @property
    def state(self) -> LinkState:
        return self.link.state

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self.link.open()
        self._rearm()

    def write(self, data: bytes) -> None:
        """Send to the device (e.g. RTCM corrections to the receiver); dropped while it is down."""
        self.link.write(data)

    def _rearm(self) -> None:
        """Wait on the descriptor if there is one, else poll."""
        if self._closed:
            return
        fd = self.link.fileno()
        if fd != self._fd:
            if self._fd is not None:
                self._loop.remove_reader(self._fd)
            self._fd = fd
            if fd is not None:
                self._loop.add_reader(fd, self._readable)
        if fd is None and self._poll is None:
            self._poll = self._loop.call_later(_POLL_S, self._polled)
        if fd is not None and self._idle is None:
            self._idle = self._loop.call_later(_IDLE_CHECK_S, self._idle_check)

    def _polled(self) -> None:
        self._poll = None
        self._readable()

    def _idle_check(self) -> None:
        self._idle = None
        if self._quiet:
            self._readable()  # nothing came: let the transport notice its silence
        else:
            self._quiet = True
            self._rearm()

    def _readable(self) -> None:
        for _ in range(_MAX_READS):
            data = self.link.read(self.read_size)
            if not data:
                break
            self._quiet = False
            self.bytes += len(data)
            self.on_bytes(data, time.monotonic_ns())
        self._rearm()

    def close(self) -> None:
        self._closed = True
        if self._fd is not None and self._loop is not None:
            self._loop.remove_reader(self._fd)
            self._fd = None
        for handle in (self._poll, self._idle):
            if handle is not None:
                handle.cancel()
        self._poll = self._idle = None
        self.link.close()


# s, the oldest a frame's own receive time may be and still be believed (older: a stamp from
# another clock, or none; the frame is then stamped when the loop takes it)
_MAX_FRAME_AGE_S = 1.0


def arrival_ns(frame_time_s: float, *, now_ns: int | None = None,
               wall_s: float | None = None) -> int:
    """Host monotonic ns at which a CAN frame arrived, from python-can's ``Message.timestamp``
    (wall-clock s: SocketCAN's kernel receive time, the send time on a virtual bus) rather than
    from when the asyncio callback ran: the loop's own stalls (milliseconds) would otherwise
    enter the wheel-speed intervals. A stamp in the future or older than _MAX_FRAME_AGE_S is
    not believed."""
    now_ns = time.monotonic_ns() if now_ns is None else now_ns
    wall_s = time.time() if wall_s is None else wall_s
    age_s = wall_s - frame_time_s
    if not 0.0 <= age_s <= _MAX_FRAME_AGE_S:
        return now_ns
    return now_ns - round(age_s * 1e9)


def can_frame_bytes(msg) -> bytes:
    """A python-can Message as the 16 bytes of a SocketCAN ``struct can_frame``."""
    can_id = msg.arbitration_id | (CAN_EFF_FLAG if msg.is_extended_id else 0)
    return CAN_FRAME.pack(can_id, msg.dlc, bytes(msg.data).ljust(8, b"\0"))


def can_frame_parse(raw: bytes) -> tuple[int, bool, bytes]:
    """(arbitration id, extended, data) of a logged ``can_frame``."""
    can_id, dlc, data = CAN_FRAME.unpack(raw[:CAN_FRAME.size])
    return can_id & 0x1FFFFFFF, bool(can_id & CAN_EFF_FLAG), data[:dlc]


class CanSource:
    """A python-can bus read through a Notifier on the asyncio loop, reopened with backoff."""

    def __init__(self, name: str, interface: str, channel: str, on_bytes: OnBytes, *,
                 backoff: Backoff | None = None) -> None:
        self.name = name
        self.interface, self.channel = interface, channel
        self.on_bytes = on_bytes
        self.backoff = backoff or Backoff()
        self.state = LinkState.CLOSED
        self.failures = 0
        self.last_error: str | None = None
        self._bus = None
        self._notifier = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._retry: asyncio.TimerHandle | None = None
        self._opened_at = 0.0
        self._closed = False

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._open()

    def _open(self) -> None:
        import can

        self._retry = None
        if self._closed:
            return
        try:
            self._bus = can.Bus(interface=self.interface, channel=self.channel)
            self._notifier = can.Notifier(self._bus, [self._on_message], loop=self._loop)
            self._notifier.add_listener(_ErrorListener(self))
        except (can.CanError, OSError, ValueError) as exc:
            self._failed(exc)
            return
        self.state = LinkState.OPEN
        self._opened_at = time.monotonic()

    def _on_message(self, msg) -> None:
        if msg.is_error_frame or msg.is_remote_frame:
            return
        self.on_bytes(can_frame_bytes(msg), arrival_ns(msg.timestamp))

    def _failed(self, exc: BaseException) -> None:
        log.warning("%s: CAN %s/%s failed (%s); retrying with backoff", self.name,
                    self.interface, self.channel, exc)
        self.failures += 1
        self.last_error = str(exc)
        up_s = time.monotonic() - self._opened_at if self.state is LinkState.OPEN else 0.0
        self._shutdown_bus()
        self.state = LinkState.WAITING
        if not self._closed and self._loop is not None:
            self._retry = self._loop.call_later(self.backoff.delay_after(up_s), self._open)

    def _shutdown_bus(self) -> None:
        if self._notifier is not None:
            self._notifier.stop(timeout=0.2)
            self._notifier = None
        if self._bus is not None:
            try:
                self._bus.shutdown()
            except Exception:  # a bus that already failed may fail to shut down too
                pass
            self._bus = None

    def close(self) -> None:
        self._closed = True
        if self._retry is not None:
            self._retry.cancel()
        self._shutdown_bus()
        self.state = LinkState.CLOSED


def _listener_base():
    import can

    return can.Listener


class _ErrorListener(_listener_base()):
    """Turns a Notifier's reader error (the interface went away) into a reopen on the loop."""

    def __init__(self, source: CanSource) -> None:
        self.source = source

    def on_message_received(self, msg) -> None:
        pass

    def on_error(self, exc: Exception) -> None:
        loop = self.source._loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self.source._failed, exc)

    def stop(self) -> None:
        pass
