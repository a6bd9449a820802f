"""The daemon's clocks: host monotonic ns -> GPS time, from labelled PPS edges or, without PPS,
from the arrival of the receiver's fixes.

With PPS (the normal case) every edge is labelled with its GPS second by
:class:`~surveynav.timesync.PpsLabeler` from the fixes' arrival and fed to the host
:class:`~surveynav.timesync.ClockModel`. Without PPS the host model is fitted directly on
(arrival - latency, fix time) pairs, with tolerant thresholds since NMEA arrival jitters by
milliseconds: LOCKED then means a fit within 20 ms rms (not the microseconds of PPS), and the
status topic's ``time_sync.source`` says ``nmea``.
"""

from __future__ import annotations

from ..timesync.clock import ClockConfig, ClockModel, SyncState
from ..timesync.gpstime import NS_PER_S, gps_s_to_ns
from ..timesync.labeler import LabelerConfig, PpsLabeler, TimeMessage
from ..types import GnssFix, PpsEdge

# Fitting the host clock on NMEA arrival: a receiver's output jitters by a few ms and a loaded
# host adds some; residuals of 50 ms are still one-epoch-consistent, beyond that it is a
# mislabelled second. 30 fixes (30 s at 1 Hz) average the jitter well below a millisecond.
_NMEA_CLOCK = ClockConfig(window=30, max_span_ns=120 * NS_PER_S, lock_points=3,
                          lock_max_rms_ns=20_000_000, min_threshold_ns=5_000_000,
                          max_residual_ns=50_000_000, holdover_after_ns=5 * NS_PER_S,
                          max_holdover_uncertainty_ns=20_000_000)


class TimeKeeper:
    """Host clock model and PPS labelling.

    Parameters
    ----------
    use_pps : True when a PPS source feeds :meth:`on_pps`.
    gnss_latency_ns : without PPS, how long after its epoch a fix reaches the host, ns.
    message_late_ns : with PPS, how much later than usual the receiver's time messages come
        (``[pps] message_late_s``; a receiver that sends its NMEA half a second after the edge).
    """

    def __init__(self, use_pps: bool, gnss_latency_ns: int = 0, message_late_ns: int = 0) -> None:
        self.use_pps = use_pps
        self.gnss_latency_ns = gnss_latency_ns
        self.host = ClockModel(None if use_pps else _NMEA_CLOCK, name="host")
        self.labeler = PpsLabeler(LabelerConfig(message_late_ns=message_late_ns))
        self.edges = 0
        self.edges_rejected = 0

    def on_fix(self, fix: GnssFix, arrival_ns: int) -> PpsEdge | None:
        """A fix arrived; returns a PPS edge it labelled (held edges), for the log."""
        gps_ns = gps_s_to_ns(fix.t)
        if not self.use_pps:
            self.host.add_edge(arrival_ns - self.gnss_latency_ns, gps_ns)
            return None
        edge = self.labeler.add_time(TimeMessage(host_ns=arrival_ns, gps_ns=gps_ns))
        if edge is not None:
            self._add(edge)
        return edge

    def on_pps(self, edge: PpsEdge) -> PpsEdge | None:
        """A PPS edge in host ticks; returns it labelled (and used) or None."""
        self.edges += 1
        labelled = self.labeler.label(edge)
        if labelled is not None:
            self._add(labelled)
        return labelled

    def _add(self, edge: PpsEdge) -> None:
        if not self.host.add_pps(edge):
            self.edges_rejected += 1

    def advance(self, now_ns: int) -> SyncState:
        return self.host.advance(now_ns)

    @property
    def state(self) -> SyncState:
        return self.host.state

    @property
    def usable(self) -> bool:
        return self.host.state is not SyncState.UNLOCKED
