"""The demo's serial stand-in keeps time: a pty chunk leaves when it is due, against the anchor."""

import os
import select
import statistics
import time

from surveynav.sim.standin_serial import PtyStandin

PERIOD_S = 0.01  # a 100 Hz IMU


def test_a_pty_chunk_arrives_when_it_is_due_not_a_period_later():
    schedule = [(i * PERIOD_S, bytes([i])) for i in range(40)]
    pty = PtyStandin(schedule)
    fd = os.open(pty.path, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
    anchor = time.monotonic_ns() + 200_000_000
    pty.start(at_ns=anchor)
    lags = []
    try:
        deadline = time.monotonic() + 5.0
        while len(lags) < len(schedule) and time.monotonic() < deadline:
            if select.select([fd], [], [], 0.5)[0]:
                now = time.monotonic_ns()
                lags += [(now - anchor) / 1e9 - schedule[b][0] for b in os.read(fd, 64)]
    finally:
        os.close(fd)
        pty.close()
    assert len(lags) == len(schedule)
    assert min(lags) > -1e-3  # never before its time (the anchor, not start(), is time 0)
    assert statistics.median(lags) < 0.3 * PERIOD_S, lags  # it used to be one period late
