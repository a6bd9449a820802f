"""The daemon's status loop looks after what fails at run time: a PPS source whose thread dies
(the device unplugged: EIO) is started again with backoff, a raw log that stopped (disk full,
directory unwritable) is told to the journal and retried; the status topic says so."""

import asyncio

from surveynav.errors import DriverError
from surveynav.service.daemon import Daemon

from service_fakes import FakeEngine
from test_daemon_outputs import _settings


class _DyingPps:
    """Stands in for SerialDcdPps/KernelPps: start() runs a 'thread' the test can kill."""

    def __init__(self) -> None:
        self.starts = 0
        self.alive = False
        self.error: DriverError | None = None

    def start(self, on_edge) -> None:
        self.starts += 1
        self.alive, self.error = True, None

    def die(self) -> None:
        self.alive, self.error = False, DriverError("serial PPS (DCD) /dev/ttyS0: Input/output error")

    def stop(self, timeout_s: float = 2.0) -> None:
        self.alive = False


def test_a_pps_thread_that_dies_is_restarted_with_backoff(tmp_path):
    pps = _DyingPps()

    async def main():
        daemon = Daemon(_settings(tmp_path, 18), pps_source=pps, engine=FakeEngine())
        daemon._loop = asyncio.get_running_loop()
        daemon._start_pps(daemon._backoff())
        assert pps.starts == 1
        daemon._supervise_pps()  # alive: nothing to do
        assert pps.starts == 1 and daemon.pps_restarts == 0
        pps.die()
        daemon._supervise_pps()
        daemon._supervise_pps()  # already scheduled: not twice
        assert daemon.pps_restarts == 1 and "Input/output" in daemon.pps_error
        await asyncio.sleep(1.0)  # reopen_min_s 0.5 s (+- jitter)
        assert pps.starts == 2 and pps.alive
        status = {}
        daemon.observers = (None, status.update)
        daemon._publish_status()
        daemon.publisher.close()
        return status

    status = asyncio.run(main())
    assert status["time_sync"]["pps_restarts"] == 1
    assert "Input/output" in status["time_sync"]["pps_error"]


def test_message_late_s_reaches_the_pps_labeler(tmp_path):
    """[pps] message_late_s (a receiver that sends an edge's time after the next edge)."""
    from dataclasses import replace

    settings = _settings(tmp_path, 18)
    settings = replace(settings, pps=replace(settings.pps, message_late_s=0.5))
    daemon = Daemon(settings, engine=FakeEngine())
    try:
        assert daemon.timekeeper.labeler.config.message_late_ns == 500_000_000
    finally:
        daemon.publisher.close()


def test_a_stopped_raw_log_is_told_to_the_journal_and_retried(tmp_path, caplog, monkeypatch):
    """The status topic shows the log's state; the journal gets one ERROR line when it stops,
    a retry comes every LOG_RETRY_S, and a WARNING when it records again."""
    import logging

    import surveynav.service.daemon as daemon_mod
    from surveynav.service.rawlog import LogSettings, LogState, RawLog

    daemon = Daemon(_settings(tmp_path, 18), engine=FakeEngine())
    try:
        daemon.rawlog = RawLog(LogSettings(tmp_path / "logs"))
        daemon.rawlog.state, daemon.rawlog.error = LogState.DISK_FULL, "No space left on device"
        monkeypatch.setattr(daemon_mod, "LOG_RETRY_S", 0.0)
        with caplog.at_level(logging.INFO, logger="surveynav.service.daemon"):
            daemon._supervise_log()  # told, and (retry interval 0) started again
            daemon._supervise_log()
        assert daemon.rawlog.state is LogState.RECORDING
        said = [r for r in caplog.records if "raw log" in r.getMessage()]
        assert [r.levelname for r in said] == ["ERROR", "WARNING"], [r.getMessage() for r in said]
        assert "No space" in said[0].getMessage()
    finally:
        if daemon.rawlog is not None:
            daemon.rawlog.close()
        daemon.publisher.close()


def test_status_says_why_a_sensor_link_is_not_open(tmp_path):
    """A missing serial device and a UDP port another program holds both show as WAITING; the
    status topic's link_error says which it is (the OS's words), and is null once open."""
    import socket

    from surveynav.service.status import status_message

    settings = _settings(tmp_path, 18)
    port = int(settings.imu.source.url.rsplit(":", 1)[1])
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", port))

    async def main():
        daemon = Daemon(settings, engine=FakeEngine())
        daemon._loop = asyncio.get_running_loop()
        try:
            daemon._start_sources()
            held = status_message(daemon)["sensors"]
            holder.close()
            daemon.sources["imu"].link._retry_at = 0.0  # the backoff's retry due now
            daemon.sources["imu"].link.read(1)
            freed = status_message(daemon)["sensors"]
        finally:
            for src in daemon.sources.values():
                src.close()
            daemon.publisher.close()
        return held, freed

    held, freed = asyncio.run(main())
    assert held["gnss"]["link"] == "WAITING" and "no-such-tty" in held["gnss"]["link_error"]
    assert held["imu"]["link"] == "WAITING" and "Address already in use" in held["imu"]["link_error"]
    assert freed["imu"]["link"] == "OPEN" and freed["imu"]["link_error"] is None


def test_leap_seconds_that_disagree_with_the_fixs_date_are_warned_once(tmp_path, caplog):
    """[gnss] leap_seconds decides the UTC read from the receiver and written to gpsd/NMEA
    clients; `export` takes it from the table for the date. A config that disagrees with the
    table at the first dated fix is told to the journal once, naming the value to set."""
    from surveynav.types import FixQuality, GnssFix

    t_2002 = 707961776.0  # GPS s: 2002-06-13, GPS - UTC 13 s then
    for leap, t, warned in ((18, t_2002, True), (13, t_2002, False), (18, 345600.0, False)):
        caplog.clear()
        daemon = Daemon(_settings(tmp_path, leap), engine=FakeEngine())
        try:
            daemon.pipeline.last_fix = GnssFix(t=t, lat=0.61, lon=2.37, h=40.0,
                                               quality=FixQuality.DGPS)
            daemon._check_leap_seconds()
            daemon._check_leap_seconds()
        finally:
            daemon.publisher.close()
        said = [r.getMessage() for r in caplog.records if "leap_seconds" in r.getMessage()]
        assert len(said) == int(warned), (leap, t, said)
        if warned:
            assert "GPS - UTC was 13 s" in said[0] and "set leap_seconds = 13" in said[0]
