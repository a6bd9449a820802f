"""NTRIP client (rev 1 and 2): RTCM 3 corrections from a caster, checked, forwarded to a receiver.

Why not pygnssutils' GNSSNTRIPClient: it is built around a GUI "app" object, puts its output on a
queue in its own thread, logs through its own verbosity scheme and decides reconnection itself.
We need three things it does not give cleanly: every frame checked by our own
:class:`~surveynav.protocols.rtcm.Rtcm3Parser` (one set of counters for the status topic), the
credentials kept out of every log line and exception, and our backoff policy. The protocol is
small (an HTTP GET, a status line, a raw or chunked byte stream), so this is a ~250-line client.

Threading: one daemon thread per client, because the socket reads block (with a short timeout so
that ``stop()`` and the GGA upload interval are honoured). Frames are handed to ``forward`` (e.g.
the receiver transport's ``write``) from that thread; :attr:`NtripClient.stats` is a snapshot
taken under a lock.

URL: ``ntrip://host:2101/MOUNT?version=2&gga_interval=10``. Credentials are never in the URL (a URL
with user info is rejected): :func:`load_credentials` reads them from a file or the environment.
"""

from __future__ import annotations

import base64
import copy
import enum
import logging
import os
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping
from urllib.parse import parse_qs, urlsplit

from ..errors import DriverError
from ..protocols.rtcm import Rtcm3Parser
from .backoff import Backoff

log = logging.getLogger(__name__)

DEFAULT_PORT = 2101  # IANA-registered NTRIP port
# A caster sends at least one frame a second; 30 s without data means a dead connection.
READ_TIMEOUT = 30.0  # s
POLL = 0.2  # s: socket timeout per recv, the granularity of stop() and of the GGA interval
CONNECT_TIMEOUT = 10.0  # s: casters are on the Internet; more than this is a dead route
MAX_HEADER = 16384  # bytes: a caster's response headers (or sourcetable head) fit easily
USER_AGENT = "NTRIP surveynav/0.1"
ENV_USER, ENV_PASSWORD = "SURVEYNAV_NTRIP_USER", "SURVEYNAV_NTRIP_PASSWORD"


class NtripError(DriverError):
    """The caster refused or broke the session (message never contains credentials)."""


class NtripState(enum.Enum):
    STOPPED = "STOPPED"
    CONNECTING = "CONNECTING"
    STREAMING = "STREAMING"
    WAITING = "WAITING"  # after a failure, until the backoff delay has passed
    UNAUTHORIZED = "UNAUTHORIZED"  # the caster answered 401; still retried, with backoff


@dataclass(frozen=True, slots=True)
class NtripCredentials:
    user: str
    password: str = field(repr=False)

    def __repr__(self) -> str:  # the dataclass repr would already hide it; say so explicitly
        return f"NtripCredentials(user={self.user!r}, password=<hidden>)"

    def authorization(self) -> str:
        token = base64.b64encode(f"{self.user}:{self.password}".encode()).decode()
        return f"Basic {token}"


def load_credentials(path: str | Path | None = None,
                     env: Mapping[str, str] = os.environ) -> NtripCredentials | None:
    """From ``path`` (first non-comment line ``user:password``) else from SURVEYNAV_NTRIP_USER /
    SURVEYNAV_NTRIP_PASSWORD; None when neither is given (open casters)."""
    if path is not None:
        try:
            lines = Path(path).read_text().splitlines()
        except OSError as exc:
            raise DriverError(f"{path}: cannot read NTRIP credentials: {exc.strerror}") from None
        for line in lines:
            line = line.strip()
            if line and not line.startswith("#"):
                user, sep, password = line.partition(":")
                if not sep:
                    raise DriverError(f"{path}: expected one line 'user:password'")
                return NtripCredentials(user, password)
        raise DriverError(f"{path}: no 'user:password' line")
    if ENV_USER in env:
        return NtripCredentials(env[ENV_USER], env.get(ENV_PASSWORD, ""))
    return None


@dataclass(frozen=True, slots=True)
class NtripConfig:
    host: str
    mountpoint: str
    port: int = DEFAULT_PORT
    version: int = 2  # 1: "ICY 200 OK" raw stream; 2: HTTP/1.1, chunked
    gga_interval: float = 0.0  # s between GGA uploads (network RTK/VRS); 0: never
    read_timeout: float = READ_TIMEOUT


def parse_ntrip_url(url: str) -> NtripConfig:
    """``ntrip://host[:port]/MOUNT[?version=1|2&gga_interval=S]`` -> NtripConfig."""
    parts = urlsplit(url)
    if parts.username is not None or parts.password is not None:
        raise DriverError("NTRIP URL must not carry credentials; use a credentials file "
                          f"or {ENV_USER}/{ENV_PASSWORD}")
    mount = parts.path.lstrip("/")
    if parts.scheme != "ntrip" or not parts.hostname or not mount:
        raise DriverError(f"{url}: expected ntrip://host[:port]/MOUNT")
    query = {k: v[-1] for k, v in parse_qs(parts.query).items()}
    try:
        version = int(query.pop("version", 2))
        gga = float(query.pop("gga_interval", 0.0))
    except ValueError as exc:
        raise DriverError(f"{url}: {exc}") from None
    if query or version not in (1, 2):
        raise DriverError(f"{url}: unknown option(s) {sorted(query)} or version not 1/2")
    return NtripConfig(parts.hostname, mount, parts.port or DEFAULT_PORT, version, gga)


@dataclass(slots=True)
class CorrectionStats:
    """Counters of a corrections link for the daemon's status topic (NTRIP or any transport).
    :attr:`NtripClient.stats` returns a copy, safe to read from any thread."""

    state: NtripState = NtripState.STOPPED
    connects: int = 0  # sessions that reached STREAMING
    failures: int = 0  # sessions that failed or dropped
    frames: int = 0  # RTCM frames with a good CRC, forwarded
    bytes: int = 0  # stream bytes received (after de-chunking)
    bad_frames: int = 0
    type_counts: Counter = field(default_factory=Counter)
    gga_sent: int = 0
    forward_errors: int = 0  # frames the receiver's transport refused
    last_frame_monotonic: float | None = None  # time.monotonic() of the last good frame
    last_error: str | None = None

    def correction_age(self, now: float | None = None) -> float | None:
        """Seconds since the last good frame arrived (None before the first)."""
        if self.last_frame_monotonic is None:
            return None
        return (time.monotonic() if now is None else now) - self.last_frame_monotonic


NtripStats = CorrectionStats  # the name the NTRIP client's docs use


class _Dechunk:
    """Incremental HTTP/1.1 chunked-transfer decoder (NTRIP 2 streams)."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self._left = -1  # bytes of the current chunk still to come; -1: expecting a size line
        self.ended = False

    def feed(self, data: bytes) -> bytes:
        self._buf += data
        out = bytearray()
        while self._buf and not self.ended:
            if self._left < 0:
                end = self._buf.find(b"\r\n")
                if end < 0:
                    break
                size_text = bytes(self._buf[:end]).split(b";")[0].strip()
                del self._buf[: end + 2]
                try:
                    self._left = int(size_text, 16)
                except ValueError:
                    raise NtripError("caster sent a malformed chunk size") from None
                self.ended = self._left == 0
                continue
            if len(self._buf) < self._left + 2:
                break
            out += self._buf[: self._left]
            del self._buf[: self._left + 2]  # the chunk and its CRLF
            self._left = -1
        return bytes(out)


class NtripClient:
    """Streams corrections from one mountpoint to ``forward`` until :meth:`stop`.

    ``gga`` (optional) returns the receiver's latest GGA sentence (bytes) or None; it is sent
    right after connecting and then every ``config.gga_interval`` seconds.
    """

    def __init__(self, config: NtripConfig, credentials: NtripCredentials | None,
                 forward: Callable[[bytes], None], *, gga: Callable[[], bytes | None] | None = None,
                 backoff: Backoff | None = None) -> None:
        self.config = config
        self._credentials = credentials
        self._forward = forward
        self._gga = gga
        self._backoff = backoff or Backoff()
        self._streaming_since: float | None = None  # monotonic s the current stream began
        self._stats = CorrectionStats()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None

    def __repr__(self) -> str:
        c = self.config
        return f"NtripClient({c.host}:{c.port}/{c.mountpoint}, v{c.version})"

    @property
    def stats(self) -> CorrectionStats:
        with self._lock:
            return copy.deepcopy(self._stats)

    def start(self) -> None:
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name=repr(self), daemon=True)
            self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        sock = self._sock
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)  # wakes a blocked recv at once
            except OSError:
                pass
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        self._set(state=NtripState.STOPPED)

    def _set(self, **values: object) -> None:
        with self._lock:
            for name, value in values.items():
                setattr(self._stats, name, value)

    def _run(self) -> None:
        where = f"{self.config.host}:{self.config.port}/{self.config.mountpoint}"
        while not self._stop.is_set():
            self._set(state=NtripState.CONNECTING)
            try:
                self._session()
            except Exception as exc:  # noqa: BLE001 - a daemon thread: report and retry, never die
                if self._stop.is_set():
                    break
                if not isinstance(exc, (OSError, DriverError)):
                    log.exception("NTRIP %s: unexpected error", where)
                # str(exc) of our own errors and of socket errors never holds the credentials
                unauthorized = isinstance(exc, NtripError) and "401" in str(exc)
                with self._lock:
                    self._stats.failures += 1
                    self._stats.last_error = str(exc)
                    self._stats.state = (NtripState.UNAUTHORIZED if unauthorized
                                         else NtripState.WAITING)
                up_s = 0.0 if self._streaming_since is None else time.monotonic() - self._streaming_since
                self._streaming_since = None
                delay = self._backoff.delay_after(up_s)
                log.warning("NTRIP %s: %s; reconnecting in %.1f s", where, exc, delay)
                self._stop.wait(delay)

    def _request(self) -> bytes:
        c = self.config
        lines = [f"GET /{c.mountpoint} HTTP/1.{1 if c.version == 2 else 0}",
                 f"User-Agent: {USER_AGENT}", "Accept: */*", "Connection: close"]
        if c.version == 2:
            lines += [f"Host: {c.host}:{c.port}", "Ntrip-Version: Ntrip/2.0"]
        if self._credentials is not None:
            lines.append(f"Authorization: {self._credentials.authorization()}")
        return ("\r\n".join(lines) + "\r\n\r\n").encode()

    def _session(self) -> None:
        c = self.config
        with socket.create_connection((c.host, c.port), timeout=CONNECT_TIMEOUT) as sock:
            self._sock = sock
            try:
                sock.settimeout(POLL)
                sock.sendall(self._request())
                chunked, body = self._response(sock)
                self._stream(sock, chunked, body)
            finally:
                self._sock = None

    def _recv(self, sock: socket.socket, deadline: float) -> bytes | None:
        """Bytes, or None on a poll timeout; a closed connection or silence past ``deadline``
        raises."""
        try:
            data = sock.recv(4096)
        except socket.timeout:
            if time.monotonic() > deadline:
                raise NtripError(f"no data for {self.config.read_timeout:.0f} s") from None
            return None
        if not data:
            raise NtripError("caster closed the connection")
        return data

    def _response(self, sock: socket.socket) -> tuple[bool, bytes]:
        """Read the status line and headers; return (chunked, bytes already past the headers)."""
        buf = bytearray()
        deadline = time.monotonic() + self.config.read_timeout
        while b"\r\n\r\n" not in buf and not buf.startswith(b"ICY 200 OK\r\n"):
            if self._stop.is_set():
                raise NtripError("stopped")
            data = self._recv(sock, deadline)
            buf += data or b""
            if len(buf) > MAX_HEADER:
                raise NtripError("response header too long")
        if buf.startswith(b"ICY 200 OK\r\n"):  # NTRIP 1 (RTKLIB sends data right after it)
            rest = bytes(buf[12:])
            return False, rest[2:] if rest.startswith(b"\r\n") else rest
        head, _, rest = bytes(buf).partition(b"\r\n\r\n")
        status = head.split(b"\r\n", 1)[0].decode("latin-1").strip()
        if status.startswith("SOURCETABLE") or b"gnss/sourcetable" in head.lower():
            raise NtripError(f"mountpoint '{self.config.mountpoint}' not on the caster "
                             "(got the sourcetable)")
        words = status.split()
        if len(words) < 2 or words[1] != "200":
            raise NtripError(f"caster answered '{status[:60]}'")
        chunked = b"transfer-encoding: chunked" in head.lower()
        return chunked, rest

    def _stream(self, sock: socket.socket, chunked: bool, first: bytes) -> None:
        parser, dechunk = Rtcm3Parser(), _Dechunk() if chunked else None
        with self._lock:
            self._stats.state = NtripState.STREAMING
            self._stats.connects += 1
        self._streaming_since = time.monotonic()  # the backoff restarts only after a stable stream
        next_gga = time.monotonic()
        data: bytes | None = first
        deadline = time.monotonic() + self.config.read_timeout
        while not self._stop.is_set():
            if self._gga is not None and time.monotonic() >= next_gga:
                self._send_gga(sock)
                interval = self.config.gga_interval
                next_gga = time.monotonic() + interval if interval > 0 else float("inf")
            if data:
                deadline = time.monotonic() + self.config.read_timeout
                payload = dechunk.feed(data) if dechunk else data
                self._frames(parser, payload)
                if dechunk is not None and dechunk.ended:
                    raise NtripError("caster ended the stream")
            data = self._recv(sock, deadline)

    def _frames(self, parser: Rtcm3Parser, payload: bytes) -> None:
        bad_before = parser.stats.bad_frames
        frames = list(parser.feed(payload))
        failed = 0
        for raw, _record in frames:
            try:
                self._forward(raw)
            except (OSError, DriverError) as exc:  # the receiver's port: keep the session
                failed += 1
                if not self._stats.forward_errors:
                    log.warning("NTRIP: forwarding to the receiver failed: %s", exc)
        with self._lock:
            s = self._stats
            s.bytes += len(payload)
            s.bad_frames += parser.stats.bad_frames - bad_before
            s.forward_errors += failed
            s.frames += len(frames)
            for _raw, record in frames:
                s.type_counts[record.msg_type] += 1
            if frames:
                s.last_frame_monotonic = time.monotonic()

    def _send_gga(self, sock: socket.socket) -> None:
        sentence = self._gga()
        if not sentence:
            return
        sock.sendall(sentence if sentence.endswith(b"\r\n") else sentence + b"\r\n")
        with self._lock:
            self._stats.gga_sent += 1


class TransportCorrections:
    """RTCM 3 from any other source (``tcp://`` server, ``serial://`` port, ``file://`` capture):
    :meth:`poll` reads what is there (non-blocking), checks each frame and forwards the good ones.
    Wrap ``source`` in :class:`~surveynav.transports.backoff.Reopening` to survive it vanishing.
    Single-threaded: call ``poll`` from the loop when ``source.fileno()`` is readable."""

    def __init__(self, source, forward: Callable[[bytes], None]) -> None:
        self.source = source
        self._forward = forward
        self._parser = Rtcm3Parser()
        self.stats = CorrectionStats(state=NtripState.STREAMING)

    def poll(self, max_bytes: int = 65536) -> int:
        """Read, check and forward; returns the number of frames forwarded."""
        return self.feed(self.source.read(max_bytes))

    def feed(self, data: bytes) -> int:
        """Check and forward the frames of ``data`` (bytes a caller read, e.g. the daemon's
        source task); returns the number of frames forwarded."""
        if not data:
            return 0
        s, bad_before = self.stats, self._parser.stats.bad_frames
        frames = list(self._parser.feed(data))
        for raw, record in frames:
            try:
                self._forward(raw)
            except (OSError, DriverError):
                s.forward_errors += 1
            s.type_counts[record.msg_type] += 1
        s.bytes += len(data)
        s.frames += len(frames)
        s.bad_frames += self._parser.stats.bad_frames - bad_before
        if frames:
            s.last_frame_monotonic = time.monotonic()
        return len(frames)
