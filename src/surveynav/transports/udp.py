"""``udp://HOST:PORT``: receive datagrams (the 1553 bridge's Chapter 10 stream), non-blocking.

``open()`` binds ``HOST:PORT`` (``udp://127.0.0.1:5555``; ``0.0.0.0`` for every interface). A
multicast group as HOST (224.0.0.0/4) is joined on the interface ``?iface=ADDR`` (default any).
``read()`` returns **one datagram** per call (``b""`` when none is waiting), so that a parser that
needs datagram boundaries (:class:`~surveynav.protocols.ch10_1553.Ch10UdpParser`) gets them.

UDP has no connection to lose: a bridge that stops sending is only noticed by its silence. After
``?silence=S`` seconds (default 2) without a datagram, once this socket has had one (a bridge
not started yet is not an outage, and a socket rebound after one waits for the bridge quietly),
``read()`` raises
:class:`~surveynav.errors.DriverError`; wrapped in
:class:`~surveynav.transports.backoff.Reopening`, that reports the outage and rebinds the socket
with backoff, which also recovers from an interface that went down and came back.
"""

from __future__ import annotations

import ipaddress
import socket
import struct
import time
from typing import Callable
from urllib.parse import parse_qs, urlsplit

from ..errors import DriverError

# The bridge sends 100-400 packets/s; two seconds without one is an outage, not jitter.
SILENCE_TIMEOUT = 2.0  # s
# Kernel receive buffer: about a second of a busy bridge, so that a slow loop iteration
# loses nothing.
RECV_BUFFER = 1 << 20  # bytes
MAX_DATAGRAM = 65535  # bytes, the largest UDP payload


class UdpTransport:
    def __init__(self, url: str, *, clock: Callable[[], float] = time.monotonic) -> None:
        parts = urlsplit(url)
        if parts.scheme != "udp" or parts.hostname is None or parts.port is None:
            raise DriverError(f"{url}: expected udp://HOST:PORT")
        self.url = url
        self.host, self.port = parts.hostname, parts.port
        query = parse_qs(parts.query)
        try:
            self.silence = float(query.get("silence", [SILENCE_TIMEOUT])[0])
        except ValueError:
            raise DriverError(f"{url}: silence must be a number of seconds") from None
        self.iface = query.get("iface", ["0.0.0.0"])[0]
        self.clock = clock
        self.datagrams = 0
        self.last_peer: tuple[str, int] | None = None
        self._sock: socket.socket | None = None
        self._last_rx = 0.0
        self._heard = False  # a datagram came since the last open

    @property
    def bound_port(self) -> int:
        """The port actually bound (useful with ``udp://127.0.0.1:0`` in tests)."""
        if self._sock is None:
            raise DriverError(f"{self.url}: not open")
        return self._sock.getsockname()[1]

    def open(self) -> None:
        if self._sock is not None:
            return
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECV_BUFFER)
            multicast = ipaddress.ip_address(self.host).is_multicast
            sock.bind(("" if multicast else self.host, self.port))
            if multicast:
                mreq = struct.pack("4s4s", socket.inet_aton(self.host), socket.inet_aton(self.iface))
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
        except (OSError, ValueError) as exc:
            sock.close()
            raise DriverError(f"{self.url}: cannot bind: {exc}") from None
        sock.setblocking(False)
        self._sock = sock
        self._last_rx = self.clock()
        self._heard = False

    def read(self, max_bytes: int = MAX_DATAGRAM) -> bytes:
        if self._sock is None:
            raise DriverError(f"{self.url}: not open")
        try:
            data, peer = self._sock.recvfrom(max(max_bytes, MAX_DATAGRAM))
        except (BlockingIOError, InterruptedError):
            if self._heard and self.clock() - self._last_rx > self.silence:
                raise DriverError(f"{self.url}: no datagram for {self.silence:g} s") from None
            return b""
        except OSError as exc:
            raise DriverError(f"{self.url}: {exc}") from None
        self._last_rx = self.clock()
        self._heard = True
        self.datagrams += 1
        self.last_peer = peer
        return data

    def write(self, data: bytes) -> None:
        """Send to the last sender (bridges ignore it; kept for symmetric tests); else drop."""
        if self._sock is not None and self.last_peer is not None:
            try:
                self._sock.sendto(data, self.last_peer)
            except OSError as exc:
                raise DriverError(f"{self.url}: {exc}") from None

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def fileno(self) -> int | None:
        return None if self._sock is None else self._sock.fileno()
