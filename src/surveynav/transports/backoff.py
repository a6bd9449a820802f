"""Reopen a vanished device with exponential backoff and jitter, without ever raising.

A pty closed by its writer, a USB receiver unplugged, a TCP connection reset: :class:`Reopening`
wraps any :class:`~surveynav.transports.base.Transport`, turns its errors into a state change
(logged once per failure), returns ``b""`` while the device is down and retries ``open()`` when the
backoff delay has passed. It never sleeps: the caller's loop keeps polling ``read()`` (or waits on
``fileno()``) and the retry happens on the first call after the deadline.
"""

from __future__ import annotations

import enum
import logging
import random
import time
from dataclasses import dataclass
from typing import Callable

from ..errors import DriverError
from .base import Transport

log = logging.getLogger(__name__)

# A device that vanished usually comes back within a second (udev re-creating a node, a pty
# stand-in restarted), so the first retry is quick.
INITIAL_DELAY = 0.25  # s
# Doubling reaches the cap after seven failures (about half a minute of trying in all).
FACTOR = 2.0
# A receiver that stays away is retried twice a minute: often enough to notice it returning,
# rarely enough not to flood the journal.
MAX_DELAY = 30.0  # s
# +-25 % spreads the retries of several drivers that failed together (one USB hub) apart.
JITTER = 0.25


# s, how long a link must have stayed up for its next failure to restart the backoff sequence
STABLE_S = 10.0


@dataclass(slots=True)
class Backoff:
    """Delay sequence ``initial * factor**n`` capped at ``maximum``, each scaled by 1 +- jitter."""

    initial: float = INITIAL_DELAY
    factor: float = FACTOR
    maximum: float = MAX_DELAY
    jitter: float = JITTER
    rng: random.Random | None = None
    failures: int = 0

    def next_delay(self) -> float:
        base = min(self.maximum, self.initial * self.factor**self.failures)
        self.failures += 1
        rng = self.rng or random
        return base * (1.0 + self.jitter * (2.0 * rng.random() - 1.0))

    def reset(self) -> None:
        self.failures = 0

    def delay_after(self, up_s: float) -> float:
        """The delay before retrying a link that failed after being up for ``up_s`` seconds:
        one that had stayed up for :data:`STABLE_S` starts the sequence afresh; one that fails
        as soon as it opens (a caster that accepts and hangs up, a flapping adapter) keeps
        backing off instead of being retried at the shortest delay for ever."""
        if up_s >= STABLE_S:
            self.reset()
        return self.next_delay()


class LinkState(enum.Enum):
    CLOSED = "CLOSED"  # not opened yet
    OPEN = "OPEN"
    WAITING = "WAITING"  # failed; retrying open() after the backoff deadline


# The exceptions a transport's I/O may raise when its device disappears; anything else is a bug
# and is allowed to propagate.
DEVICE_ERRORS = (DriverError, OSError)


class Reopening:
    """A Transport that survives its device disappearing (same interface as the wrapped one)."""

    def __init__(self, inner: Transport, *, backoff: Backoff | None = None,
                 clock: Callable[[], float] = time.monotonic, name: str = "") -> None:
        self.inner = inner
        self.backoff = backoff or Backoff()
        self.clock = clock
        self.name = name or type(inner).__name__
        self.state = LinkState.CLOSED
        self.failures = 0  # total device failures since start
        self.reopens = 0  # successful opens after a failure
        self.last_error: str | None = None
        self._retry_at = 0.0
        self._opened_at = 0.0

    def open(self) -> None:
        """Try to open now; a failure only schedules a retry."""
        self._try_open()

    def _try_open(self) -> bool:
        try:
            self.inner.open()
        except DEVICE_ERRORS as exc:
            self._failed(exc, opening=True)
            return False
        if self.failures:
            self.reopens += 1
            log.info("%s: reopened after %d failure(s)", self.name, self.failures)
        self.state = LinkState.OPEN
        self._opened_at = self.clock()
        return True

    def _failed(self, exc: BaseException, opening: bool = False) -> None:
        if self.state is LinkState.OPEN or not opening or self.last_error != str(exc):
            log.warning("%s: %s (%s); retrying with backoff", self.name,
                        "open failed" if opening else "device lost", exc)
        up_s = 0.0
        if self.state is LinkState.OPEN:
            self.failures += 1
            up_s = self.clock() - self._opened_at
        self.last_error = str(exc)
        try:
            self.inner.close()
        except DEVICE_ERRORS:
            pass
        self.state = LinkState.WAITING
        self._retry_at = self.clock() + self.backoff.delay_after(up_s)

    def _ready(self) -> bool:
        if self.state is LinkState.OPEN:
            return True
        if self.state is LinkState.WAITING and self.clock() >= self._retry_at:
            return self._try_open()
        return False

    def read(self, max_bytes: int = 4096) -> bytes:
        if not self._ready():
            return b""
        try:
            return self.inner.read(max_bytes)
        except DEVICE_ERRORS as exc:
            self._failed(exc)
            return b""

    def write(self, data: bytes) -> None:
        """Write, or drop ``data`` while the device is down (corrections are useless late)."""
        if not self._ready():
            return
        try:
            self.inner.write(data)
        except DEVICE_ERRORS as exc:
            self._failed(exc)

    def close(self) -> None:
        self.state = LinkState.CLOSED
        try:
            self.inner.close()
        except DEVICE_ERRORS:
            pass

    def fileno(self) -> int | None:
        return self.inner.fileno() if self.state is LinkState.OPEN else None
