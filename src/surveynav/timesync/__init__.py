"""Time synchronization (pure): PPS edges + receiver time messages -> GPS time of every sample.

No I/O and no clocks here (STYLE habit 1): the PPS sources with I/O live in
:mod:`surveynav.transports.pps`, the simulated one in :mod:`surveynav.sim.standin_pps`. All clock
maths is in integer nanoseconds (:mod:`surveynav.timesync.gpstime`, STYLE habit 12).

The pieces, in the order the daemon uses them::

    labeler = PpsLabeler()                       # per GNSS receiver / PPS line
    host = ClockModel(name="host")               # host CLOCK_MONOTONIC -> GPS
    labeler.add_time(TimeMessage(host_ns=arrival_ns, gps_ns=gps_s_to_ns(fix.t)))
    edge = labeler.label(pps_edge)               # PpsEdge(ticks_ns=monotonic ns of the edge)
    if edge is not None:                         # (add_time() may return a held edge too)
        host.add_pps(edge)
    host.advance(time.monotonic_ns())            # at the status tick: LOCKED -> HOLDOVER ...
    stamp = ArrivalStamper(host, latency_ns=...).stamp(arrival_ns)   # sample without a clock
    t = stamp.t                                  # GPS s (float) for ImuSample / GnssFix
"""

from .clock import ClockConfig, ClockModel, ClockStats, ClockStatus, FitMethod, SyncState
from .gpstime import NS_PER_S, gps_ns_to_s, gps_s_to_ns
from .labeler import LabelerConfig, LabelerStats, PpsLabeler, TimeMessage
from .stamper import ArrivalStamper, DeviceStamper, Stamp, TickCounter, sample_clock_config

__all__ = [
    "ClockConfig", "ClockModel", "ClockStats", "ClockStatus", "FitMethod", "SyncState",
    "NS_PER_S", "gps_ns_to_s", "gps_s_to_ns",
    "LabelerConfig", "LabelerStats", "PpsLabeler", "TimeMessage",
    "ArrivalStamper", "DeviceStamper", "Stamp", "TickCounter", "sample_clock_config",
]
