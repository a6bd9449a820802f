"""Run an event stream through the synchronizer and score it against a truth (tests, benchmark).

Pure: the events (PPS edges, time messages, IMU arrivals) and the truth come from the caller,
normally :mod:`surveynav.sim.standin_pps`. Everything is processed causally in host-time order,
as the daemon would: a model is only ever asked about times it has already reached.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

from ..errors import SyncError
from ..types import PpsEdge
from .clock import ClockConfig, ClockModel, SyncState
from .gpstime import NS_PER_S
from .labeler import LabelerConfig, PpsLabeler, TimeMessage
from .stamper import ArrivalStamper, DeviceStamper, sample_clock_config


@dataclass(frozen=True, slots=True)
class ErrorStats:
    """Errors (ns) of time stamps against truth, and of error / stated 1-sigma."""

    count: int
    rms_ns: float
    max_abs_ns: int
    p99_abs_ns: int
    rms_normalized: float  # rms(error / uncertainty_ns): about 1 if the uncertainty is honest

    @staticmethod
    def of(errors: Sequence[int], sigmas: Sequence[int]) -> "ErrorStats":
        if not errors:
            return ErrorStats(0, math.nan, 0, 0, math.nan)
        absolute = sorted(abs(e) for e in errors)
        rms = math.sqrt(sum(e * e for e in errors) / len(errors))
        norm = math.sqrt(sum((e / max(s, 1)) ** 2 for e, s in zip(errors, sigmas)) / len(errors))
        return ErrorStats(len(errors), rms, absolute[-1], absolute[int(0.99 * (len(absolute) - 1))], norm)


@dataclass(frozen=True, slots=True)
class HostSyncScore:
    """How well the host clock model tracked GPS time."""

    model_error: ErrorStats  # to_gps_ns(t) - truth on a regular grid of host times
    residual_rms_ns: float  # the fit's own residual rms at the end (about the edge jitter)
    states: dict[SyncState, int]  # grid points spent in each state
    edges_labelled: int
    edges_rejected: int


def score_host_sync(events: Iterable[PpsEdge | TimeMessage], truth_gps_ns: Callable[[int], int],
                    *, clock: ClockConfig | None = None, labeler: LabelerConfig | None = None,
                    warmup_ns: int = 120 * NS_PER_S, grid_ns: int = 250_000_000,
                    ) -> tuple[HostSyncScore, ClockModel]:
    """Feed PPS edges and time messages through PpsLabeler + ClockModel; score on a time grid.

    Parameters
    ----------
    events : iterable of PpsEdge or TimeMessage
        In host-time order, edges unlabelled.
    truth_gps_ns : callable
        True GPS ns at a host monotonic ns.
    warmup_ns : int
        Host ns after the first event before scoring starts (the fit's window filling up).
    grid_ns : int
        Spacing of the host times at which the model is scored, ns.
    """
    lab, model = PpsLabeler(labeler), ClockModel(clock, name="host")
    errors: list[int] = []
    sigmas: list[int] = []
    states = {s: 0 for s in SyncState}
    next_grid: int | None = None
    for event in events:
        t = event.ticks_ns if isinstance(event, PpsEdge) else event.host_ns
        if next_grid is None:
            next_grid = t + warmup_ns
        while next_grid < t:
            state = model.advance(next_grid)
            states[state] += 1
            if state is not SyncState.UNLOCKED:
                errors.append(model.to_gps_ns(next_grid) - truth_gps_ns(next_grid))
                sigmas.append(model.uncertainty_ns(next_grid))
            next_grid += grid_ns
        labelled = lab.label(event) if isinstance(event, PpsEdge) else lab.add_time(event)
        if labelled is not None:
            model.add_pps(labelled)
    score = HostSyncScore(ErrorStats.of(errors, sigmas), model.residual_rms_ns, states,
                          lab.stats.labelled, model.stats.rejected)
    return score, model


class StampMode(enum.Enum):
    """How an IMU's samples get their GPS time in :func:`score_imu_stamps`."""

    ARRIVAL = "arrival minus latency"  # no clock of its own
    DEVICE_VS_HOST = "own clock fitted to host arrivals"
    DEVICE_VS_PPS = "own clock fitted to PPS latched in device ticks"


class ImuTiming(Protocol):
    """Per-sample device ticks, arrival and truth (see ``sim.standin_pps.ImuClockSim``)."""

    gps_ns: list[int]
    device_ns: list[int]
    arrival_ns: list[int]
    pps_device_ns: list[int]
    pps_gps_second: list[int]


def score_imu_stamps(imu: ImuTiming, events: Sequence[PpsEdge | TimeMessage], mode: StampMode, *,
                     rate_hz: float, latency_ns: int, jitter_ns: int = 0,
                     warmup_ns: int = 120 * NS_PER_S,
                     pps_host_ns: Callable[[int], int] | None = None) -> ErrorStats:
    """Time-tag error of IMU samples stamped by ``mode``, processed causally in host order.

    Parameters
    ----------
    imu : ImuTiming
        The IMU's samples and PPS latches.
    events : sequence of PpsEdge or TimeMessage
        The host's PPS edges and receiver time messages (host time order).
    rate_hz, latency_ns : float, int
        Sample rate (for the device-clock window) and the mean arrival latency, ns.
    jitter_ns : int
        1-sigma of the arrival delay's exponential tail (:func:`~surveynav.sim.standin_pps.
        simulate_imu_clock`), ns. ARRIVAL mode: widens the stated uncertainty. DEVICE_VS_HOST:
        its fit is the envelope under the arrivals, so its configured latency is the least
        delay, ``latency_ns - jitter_ns`` (the tail's mean is its sigma).
    pps_host_ns : callable, optional
        Host ns at which a PPS latch (by GPS second) reaches the host; needed for DEVICE_VS_PPS.
    """
    lab, host = PpsLabeler(), ClockModel(name="host")
    stamper = _stamper(mode, host, rate_hz, latency_ns, jitter_ns)
    timeline = _merge(imu, events, mode, pps_host_ns)
    start = timeline[0][0] + warmup_ns
    errors: list[int] = []
    sigmas: list[int] = []
    for t, kind, payload in timeline:
        if kind == 0:
            labelled = lab.label(payload) if isinstance(payload, PpsEdge) else lab.add_time(payload)
            if labelled is not None:
                host.add_pps(labelled)
            continue
        if kind == 1:
            stamper.observe_pps(*payload)
            continue
        i = payload
        if mode is StampMode.DEVICE_VS_HOST:
            stamper.observe_arrival(imu.device_ns[i], imu.arrival_ns[i])
        try:
            stamp = (stamper.stamp(imu.arrival_ns[i]) if mode is StampMode.ARRIVAL
                     else stamper.stamp(imu.device_ns[i]))
        except SyncError:
            continue
        if t >= start:
            errors.append(stamp.gps_ns - imu.gps_ns[i])
            sigmas.append(stamp.uncertainty_ns)
    return ErrorStats.of(errors, sigmas)


def _stamper(mode: StampMode, host: ClockModel, rate_hz: float, latency_ns: int,
             jitter_ns: int) -> ArrivalStamper | DeviceStamper:
    if mode is StampMode.ARRIVAL:
        return ArrivalStamper(host, latency_ns, jitter_ns)
    if mode is StampMode.DEVICE_VS_HOST:
        return DeviceStamper(ClockModel(sample_clock_config(rate_hz), "imu"), host,
                             latency_ns - jitter_ns)
    return DeviceStamper(ClockModel(name="imu"))


def _merge(imu: ImuTiming, events: Sequence[PpsEdge | TimeMessage], mode: StampMode,
           pps_host_ns: Callable[[int], int] | None) -> list[tuple[int, int, object]]:
    """(host ns, kind, payload): kind 0 = PPS/time event, 1 = device PPS latch, 2 = sample index."""
    timeline: list[tuple[int, int, object]] = [
        (e.ticks_ns if isinstance(e, PpsEdge) else e.host_ns, 0, e) for e in events]
    if mode is StampMode.DEVICE_VS_PPS:
        if pps_host_ns is None:
            raise ValueError("DEVICE_VS_PPS needs pps_host_ns")
        timeline += [(pps_host_ns(s), 1, (d, s)) for d, s in zip(imu.pps_device_ns, imu.pps_gps_second)]
    timeline += [(a, 2, i) for i, a in enumerate(imu.arrival_ns)]
    timeline.sort(key=lambda item: (item[0], item[1]))
    return timeline
