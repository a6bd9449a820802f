"""GPS time stamps for samples, with or without the sensor's own clock.

* **No clock of its own** (NMEA sentence, CAN frame, a serial IMU without a time field): the
  sample was valid ``latency_ns`` before it reached the host, so
  ``t = host_model(arrival_ns - latency_ns)`` (:class:`ArrivalStamper`). The error is the
  arrival jitter plus the host model's.
* **Its own clock** (Xsens SampleTimeFine, a 1553 bridge's time tag, a KVH sequence counter):
  the sensor's ticks are mapped through that time base's own :class:`ClockModel`
  (:class:`DeviceStamper`), fitted either

  - against GPS directly, when the device latches the PPS into its own ticks (the 1553 bridge's
    PPS-synchronized time tag, an Xsens SyncIn): ``observe_pps``;
  - or against host time, from (device ticks, arrival - latency) of every sample, chained
    through the host model: ``observe_arrival``. A sample can reach the host late but never
    early, so the fit is the lower envelope of hundreds of arrivals
    (:func:`sample_clock_config`), and ``latency`` is the least delay: the frame's wire time.

Counters that wrap are unwrapped and scaled to ns by :class:`TickCounter`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .clock import ClockConfig, ClockModel, FitMethod, SyncState
from .gpstime import NS_PER_S, div_round, gps_ns_to_s

# Worst first: a chained stamp is as trustworthy as its least trustworthy link.
_TRUST = {SyncState.UNLOCKED: 0, SyncState.LOCKING: 1, SyncState.HOLDOVER: 2, SyncState.LOCKED: 3}


@dataclass(frozen=True, slots=True)
class Stamp:
    """A sample's GPS time, how well it is known and the state of the clocks behind it."""

    gps_ns: int  # GPS ns
    uncertainty_ns: int  # 1-sigma, ns
    state: SyncState

    @property
    def t(self) -> float:
        """GPS seconds, the float the records carry (``ImuSample.t``)."""
        return gps_ns_to_s(self.gps_ns)


def _worst(a: SyncState, b: SyncState) -> SyncState:
    return a if _TRUST[a] <= _TRUST[b] else b


class ArrivalStamper:
    """Stamps samples without a clock of their own: host arrival minus a configured latency.

    Parameters
    ----------
    host : ClockModel
        Host monotonic ns -> GPS ns (fed with labelled PPS edges).
    latency_ns : int
        How long after its valid instant a sample reaches the host (transmission at the baud
        rate, the sensor's output delay, USB polling), ns. From the sensor's data sheet or
        measured against PPS.
    jitter_ns : int
        1-sigma of the arrival time about ``latency_ns``, ns; added to the stated uncertainty.
    """

    def __init__(self, host: ClockModel, latency_ns: int = 0, jitter_ns: int = 0) -> None:
        self.host = host
        self.latency_ns = int(latency_ns)
        self.jitter_ns = int(jitter_ns)

    def stamp(self, arrival_ns: int) -> Stamp:
        """The stamp of a sample that arrived at host monotonic ``arrival_ns``; SyncError if UNLOCKED."""
        ticks = int(arrival_ns) - self.latency_ns
        sigma = round(math.hypot(self.host.uncertainty_ns(ticks), self.jitter_ns))
        return Stamp(self.host.to_gps_ns(ticks), sigma, self.host.state)


class DeviceStamper:
    """Stamps samples by their own clock, mapped through that time base's ClockModel.

    Parameters
    ----------
    device : ClockModel
        Device ticks (ns) -> GPS ns, or -> host ns when ``host`` is given.
    host : ClockModel or None
        None: ``device`` is fitted against GPS from PPS latched in device ticks. Otherwise the
        device clock is fitted against host arrival times and chained through ``host``.
    latency_ns : int
        With ``host``: the least delay from a sample's device time stamp to its arrival at the
        host (the frame's wire time), ns; the fit runs under the arrivals, not through them.
    """

    def __init__(self, device: ClockModel, host: ClockModel | None = None, latency_ns: int = 0) -> None:
        self.device = device
        self.host = host
        self.latency_ns = int(latency_ns)

    def observe_pps(self, device_ticks_ns: int, gps_second: int) -> bool:
        """The device latched a PPS edge (GPS second ``gps_second``) at ``device_ticks_ns``."""
        return self.device.add_edge(device_ticks_ns, gps_second * NS_PER_S)

    def observe_arrival(self, device_ticks_ns: int, arrival_ns: int) -> bool:
        """A sample stamped ``device_ticks_ns`` by the device reached the host at ``arrival_ns``."""
        return self.device.add_edge(device_ticks_ns, int(arrival_ns) - self.latency_ns)

    def stamp(self, device_ticks_ns: int) -> Stamp:
        """GPS stamp of a sample the device stamped ``device_ticks_ns``; SyncError if UNLOCKED."""
        ref = self.device.to_gps_ns(device_ticks_ns)
        u_dev = self.device.uncertainty_ns(device_ticks_ns)
        if self.host is None:
            return Stamp(ref, u_dev, self.device.state)
        u_host = self.host.uncertainty_ns(ref)
        return Stamp(self.host.to_gps_ns(ref), round(math.hypot(u_dev, u_host)),
                     _worst(self.device.state, self.host.state))


def sample_clock_config(rate_hz: float, window_s: float = 10.0) -> ClockConfig:
    """A :class:`ClockConfig` for fitting a device's sample clock against host arrival times.

    The fit is the lower envelope of the arrivals (:attr:`FitMethod.LOWER_ENVELOPE`): an arrival
    is the sample instant plus the wire time plus a wake-up delay that is never negative and
    now and then long (a loaded host, a stalled loop), so the line runs under the arrivals, and
    the ones that waited cannot pull it late.

    Parameters
    ----------
    rate_hz : float
        Sample rate, Hz. The window holds ``window_s`` seconds of samples: at 200 Hz and 10 s,
        the envelope rests on the least delayed of 2000 arrivals.
    window_s : float
        Window length, s.
    """
    window = max(16, round(rate_hz * window_s))
    return ClockConfig(
        window=window,
        max_span_ns=round(2 * window_s * NS_PER_S),
        lock_points=max(8, round(rate_hz)),  # one second of samples
        lock_max_rms_ns=2_000_000,  # arrival jitter of a loaded USB host can reach a few ms
        min_threshold_ns=200_000,  # uncertainty floor while locking: ordinary USB jitter
        max_residual_ns=20_000_000,  # farther from the envelope is a clock step or a stall
        max_consecutive_rejects=max(5, round(rate_hz * 1.0)),
        holdover_after_ns=500_000_000,  # the sensor stopped for half a second
        max_holdover_uncertainty_ns=2_000_000,
        fit=FitMethod.LOWER_ENVELOPE,
    )


class TickCounter:
    """Unwraps a device's wrapping tick counter into monotonically increasing ns.

    Parameters
    ----------
    bits : int
        Counter width (32 for Xsens SampleTimeFine, 48 for an IRIG 106 relative time counter).
    tick_ns_num, tick_ns_den : int
        Nominal length of one tick as the fraction ``num / den`` ns (Xsens: 100_000 / 1 at
        10 kHz; Chapter 10 RTC: 100 / 1 at 10 MHz), exact so that nothing accumulates.

    Notes
    -----
    A gap of one counter period or more cannot be told from a shorter one by the counter
    alone. Given the time that elapsed, :meth:`unwrap` adds the whole periods it implies (a
    7-bit KVH sequence at 100 Hz wraps every 1.28 s); without it the device's clock model sees
    a step and restarts.
    """

    def __init__(self, bits: int, tick_ns_num: int, tick_ns_den: int = 1) -> None:
        if bits < 2 or tick_ns_num <= 0 or tick_ns_den <= 0:
            raise ValueError("TickCounter: bits >= 2 and a positive tick length")
        self._modulus = 1 << bits
        self._num, self._den = tick_ns_num, tick_ns_den
        self._last_raw: int | None = None
        self._total = 0

    def unwrap(self, raw: int, elapsed_ns: int | None = None) -> int:
        """Device ns for the raw counter value ``raw`` (the first value maps to its own ticks).

        ``elapsed_ns``: the host time since the previous value, ns, or None. The step is the
        shortest one plus the whole counter periods that ``elapsed_ns`` holds beyond it. Host
        time measured from arrivals runs long rather than short (a value that waited in a
        buffer arrives late, never early), so it may exceed the device's elapsed time by up to
        3/4 of a counter period, or fall short of it by 1/4 (drift over a long gap, an earlier
        value's own delay); a step longer than ``elapsed_ns`` stands.
        """
        raw = int(raw) % self._modulus
        if self._last_raw is None:
            self._total = raw
        else:
            step = (raw - self._last_raw) % self._modulus
            if elapsed_ns is not None:
                # periods = floor((elapsed - step * tick) / (modulus * tick) + 1/4), tick = num / den
                period = self._modulus * self._num
                beyond = int(elapsed_ns) * self._den - step * self._num
                step += self._modulus * max(0, (beyond + period // 4) // period)
            self._total += step
        self._last_raw = raw
        return div_round(self._total * self._num, self._den)

    def reset(self) -> None:
        """Forget the counter (the device was reopened)."""
        self._last_raw = None
        self._total = 0
