"""What every parser shares: counters, and the ``(raw, record)`` contract (STYLE habit 6).

A parser is fed bytes as they arrive and yields ``(raw_frame_bytes, record)`` pairs. It never
raises on bad input: it counts the bad frame, skips to the next plausible frame start and goes on.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Iterator, Protocol


@dataclass(slots=True)
class ParserStats:
    """Counters a parser keeps; exposed on the daemon's ``status`` topic and by ``decode``."""

    frames: int = 0  # good frames decoded
    bad_frames: int = 0  # frames with a bad checksum, bad length or undecodable content
    bytes: int = 0  # bytes fed in
    skipped_bytes: int = 0  # bytes discarded while resynchronizing

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class Parser(Protocol):
    stats: ParserStats

    def feed(self, data: bytes) -> Iterator[tuple[bytes, object]]:
        """Consume ``data`` and yield every complete frame as ``(raw, record)``."""
        ...


class StreamParser:
    """A byte-stream parser: buffering and the feed loop here, the format in the subclass.

    Framing lives apart from decoding (STYLE habit 6): a subclass says where the next complete
    frame is (:meth:`_next_frame`, which also drops and counts what cannot start a frame) and
    what a frame holds (:meth:`_records`). The loop and the counters are the same for every
    format, so they live here once.
    """

    def __init__(self) -> None:
        self.stats = ParserStats()
        self._buf = bytearray()

    def feed(self, data: bytes) -> Iterator[tuple[bytes, object]]:
        """Consume ``data`` and yield every complete frame's ``(raw, record)`` pairs."""
        self.stats.bytes += len(data)
        self._buf += data
        while (frame := self._next_frame()) is not None:
            yield from self._records(frame)

    def feed_all(self, data: bytes) -> list[tuple[bytes, object]]:
        """:meth:`feed` as a list (a parser may do this faster than iterating ``feed``)."""
        return list(self.feed(data))

    def _next_frame(self):
        """Take the next complete frame off the buffer, or None until more bytes arrive."""
        raise NotImplementedError

    def _records(self, frame) -> Iterator[tuple[bytes, object]]:
        """The ``(raw, record)`` pairs one frame decodes to (none for a frame that is skipped)."""
        raise NotImplementedError

    def _skip(self, n: int) -> None:
        """Drop ``n`` leading bytes that cannot start a frame."""
        if n > 0:
            del self._buf[:n]
            self.stats.skipped_bytes += n
