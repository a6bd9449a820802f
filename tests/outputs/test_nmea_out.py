"""NMEA out of the fused solution: parsed back by pynmeagps, over TCP and a serial pty, and
through a real gpsd (Debian's package) whose TPV must match what we sent."""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import math
import os
import pty
import shutil
import socket
import subprocess
import threading
import time
import tty

import pytest
from pynmeagps import NMEAReader

from surveynav.outputs.nmea_out import FdSink, NmeaConfig, NmeaOutput, solution_sentences
from surveynav.types import FixQuality, NavMode

from .conftest import T0, LiveOutput, make_fix, make_solution

GPS_UNIX_OFFSET = 315964800.0  # s from 1970-01-01 to 1980-01-06


def _parse(raw: bytes):
    return NMEAReader.parse(raw, validate=1)  # validate=1: checksum must be right


def _by_time(published, iso: str):
    utc = dt.datetime.strptime(iso, "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=dt.timezone.utc)
    t = utc.timestamp() - GPS_UNIX_OFFSET + 18.0
    return min(published, key=lambda s: abs(s.t - t))


def test_sentences_parse_back_with_survey_precision():
    sol = make_solution(T0 + 12.34)
    raws = solution_sentences(sol, make_fix(T0 + 12.0), geoid_sep_m=37.0)
    msgs = {m.msgID: m for m in map(_parse, raws)}
    assert set(msgs) == {"GGA", "RMC", "VTG", "GST", "HDT", "ZDA"}
    gga = msgs["GGA"]
    assert gga.quality == 2 and gga.alt == pytest.approx(sol.h - 37.0, abs=1e-3)
    assert gga.lat == pytest.approx(math.degrees(sol.lat), abs=2e-9)
    assert gga.lon == pytest.approx(math.degrees(sol.lon), abs=2e-9)
    lat_field = raws[0].split(b",")[2]
    assert len(lat_field.split(b".")[1]) >= 7  # decimals of a minute
    assert msgs["RMC"].posMode == "D"
    assert msgs["HDT"].headingT == pytest.approx(30.0)
    assert msgs["GST"].stdLat == pytest.approx(0.5) and msgs["GST"].stdAlt == pytest.approx(0.9)
    assert msgs["ZDA"].year == 2026


def _gga_fields(raws):
    gga = next(r for r in raws if r[3:6] == b"GGA")
    return gga.split(b"*")[0].decode().split(",")


def test_gga_carries_the_receivers_hdop_and_geoid_separation():
    """GGA field 8 is the receiver's HDOP, field 9 the altitude above MSL and field 11 the
    separation h - alt_msl of the latest fix that carried one; with no separation known at all,
    the ellipsoidal height with 0.000 (the documented choice, see test_real_gpsd_...)."""
    from dataclasses import replace

    out = NmeaOutput(NmeaConfig(port=None))
    sol = make_solution(T0 + 3.0)
    fields = _gga_fields(out.sentences(sol, make_fix(T0 + 3.0)))
    assert fields[8] == "0.9"
    assert float(fields[9]) == pytest.approx(sol.h - 37.0, abs=1e-3) and fields[11] == "37.000"
    later = replace(make_fix(T0 + 4.0), alt_msl=None, hdop=None)
    fields = _gga_fields(out.sentences(sol, later))
    assert fields[8] == "" and fields[11] == "37.000"  # no HDOP invented; separation kept
    fields = _gga_fields(NmeaOutput(NmeaConfig(port=None)).sentences(sol, later))
    assert float(fields[9]) == pytest.approx(sol.h, abs=1e-3) and fields[11] == "0.000"


def test_receiver_dops_and_msl_survive_the_stand_in_and_the_parser():
    """The demo's chain: receiver stand-in (fix_to_nmea) -> NmeaParser -> NMEA out and gpsd SKY.
    A fix that has HDOP, VDOP and alt_msl comes out with them (the sim's fixes lack them)."""
    from surveynav.outputs import gpsd_json
    from surveynav.protocols.nmea import NmeaParser
    from surveynav.protocols.nmea_build import fix_to_nmea

    sent = make_fix(T0 + 5.0)
    parser = NmeaParser()
    records = [*parser.feed(fix_to_nmea(sent, talker="GN")), *parser.flush()]
    parsed = [rec for _, rec in records if hasattr(rec, "hdop")]
    assert len(parsed) == 1
    fix = parsed[0]
    assert (fix.hdop, fix.vdop, fix.pdop) == (0.9, 1.5, 1.8)
    assert fix.h - fix.alt_msl == pytest.approx(37.0, abs=1e-3)
    fields = _gga_fields(NmeaOutput(NmeaConfig(port=None)).sentences(make_solution(T0 + 5.0), fix))
    assert fields[8] == "0.9" and fields[11] == "37.000"
    sky = gpsd_json.sky(fix, device="d")
    assert (sky["hdop"], sky["vdop"], sky["pdop"]) == (0.9, 1.5, 1.8)


def test_dead_reckoning_is_quality_6_and_mode_e():
    raws = solution_sentences(make_solution(T0, NavMode.INS_VMS), make_fix(T0))
    msgs = {m.msgID: m for m in map(_parse, raws)}
    assert msgs["GGA"].quality == 6
    assert msgs["RMC"].posMode == "E" and msgs["VTG"].posMode == "E"
    assert solution_sentences(make_solution(T0, NavMode.ALIGNING), None) == []


def test_mode_indicator_follows_the_receivers_quality():
    """RMC/VTG mode: D for DGPS, P (precise) for a receiver's quality 3 (PPS), A for plain GPS."""
    for quality, mode in ((FixQuality.DGPS, "D"), (FixQuality.PPS, "P"), (FixQuality.GPS, "A")):
        msgs = {m.msgID: m for m in map(_parse, solution_sentences(make_solution(T0),
                                                                   make_fix(T0, quality)))}
        assert msgs["RMC"].posMode == mode and msgs["VTG"].posMode == mode, quality


class _SlowPort:
    """A sink that takes at most ``per_write`` bytes a call, as a serial port at a low baud rate."""

    def __init__(self, per_write: int) -> None:
        self.per_write, self.data = per_write, b""

    def write(self, data: bytes) -> int:
        taken = data[:self.per_write]
        self.data += taken
        return len(taken)

    def close(self) -> None:
        pass


def test_a_slow_serial_port_never_gets_a_cut_sentence():
    """Short writes leave whole sentences only: the rest of a cut one goes first next time, the
    sentences behind it are dropped (counted), never spliced into the next epoch's."""
    for per_write in (7, 100, 250, 320):  # an epoch of these sentences is 329 bytes
        port = _SlowPort(per_write)
        out = NmeaOutput(NmeaConfig(port=None, rate_hz=20.0), sinks=[port])
        for i in range(40):
            out.publish(make_solution(T0 + i * 0.05), make_fix(T0))
        lines = port.data.split(b"\r\n")
        assert lines[-1] == b"" or b"\n" not in lines[-1]  # at most the last one still open
        complete = lines[:-1]
        assert len(complete) >= 3, per_write
        assert all(_parse(line + b"\r\n") is not None for line in complete), per_write
        assert out.stats.dropped > 0 and out.stats.bytes_sent == len(port.data)


def test_tcp_clients_get_5_hz():
    def make():
        return NmeaOutput(NmeaConfig(enabled=True, port=0, rate_hz=5.0))

    with LiveOutput(make) as live, socket.create_connection(("127.0.0.1", live.output.port)) as s:
        s.settimeout(5.0)
        buf = b""
        while buf.count(b"$GNGGA") < 4:
            buf += s.recv(65536)
    ggas = [_parse(line + b"\n") for line in buf.split(b"\n") if line.startswith(b"$GNGGA")]
    ggas = ggas[1:4]  # the first may be a partial read
    steps = [(dt.datetime.combine(dt.date.today(), b.time) -
              dt.datetime.combine(dt.date.today(), a.time)).total_seconds()
             for a, b in zip(ggas, ggas[1:])]
    assert steps == [pytest.approx(0.2, abs=1e-6)] * 2


def test_serial_port_on_a_pty():
    master, slave = pty.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)

    def make():
        return NmeaOutput(NmeaConfig(enabled=True, port=None, rate_hz=5.0, serial_device=path))

    try:
        with LiveOutput(make):
            time.sleep(0.5)
            data = os.read(master, 65536)
    finally:
        os.close(master)
        os.close(slave)
    lines = [ln + b"\n" for ln in data.split(b"\n") if ln.startswith(b"$")][1:-1]
    assert lines and all(_parse(ln) is not None for ln in lines)


def _read_all(fd: int) -> bytes:
    os.set_blocking(fd, False)
    try:
        return os.read(fd, 65536)
    except BlockingIOError:
        return b""


def test_a_serial_port_absent_or_pulled_out_is_reopened_with_backoff(tmp_path):
    """The NMEA serial output's port missing at start-up, then pulled out while running, is
    opened again once it is back: epochs meanwhile are dropped, nothing raises."""
    from surveynav.outputs.nmea_out import SerialSink

    link = tmp_path / "ttyNMEA"  # the udev-style name; the device behind it comes and goes
    now = [100.0]
    output = NmeaOutput(NmeaConfig(enabled=True, port=None, rate_hz=20.0))
    sink = SerialSink(str(link), 115200, clock=lambda: now[0])
    output._sinks.append(sink)
    assert not sink.is_open and "ttyNMEA" in sink.error

    def epoch(k):
        output.publish(make_solution(T0 + k), make_fix(T0 + k))

    epoch(0)
    assert output.stats.dropped == 1 and output.stats.bytes_sent == 0
    master, slave = pty.openpty()
    tty.setraw(slave)
    link.symlink_to(os.ttyname(slave))
    epoch(1)  # the retry is not due yet (0.5 s after the failure)
    assert not sink.is_open and output.stats.dropped == 2
    now[0] += 0.6
    epoch(2)
    assert sink.is_open and sink.error is None
    got = _read_all(master)
    assert got.startswith(b"$GNGGA") and all(_parse(ln + b"\n") for ln in got.splitlines())
    # pulled out: the pty's other side goes away, writes fail (EIO)
    os.close(master)
    os.close(slave)
    epoch(3)
    assert not sink.is_open and sink.error
    master, slave = pty.openpty()
    tty.setraw(slave)
    link.unlink()
    link.symlink_to(os.ttyname(slave))
    try:
        now[0] += 0.3  # the open had reset the backoff: the retry is due 0.5 s after the failure
        epoch(4)
        assert not sink.is_open and output.stats.dropped == 4  # epochs 0, 1, 3, 4
        now[0] += 0.3
        epoch(5)
        assert sink.is_open
        got = _read_all(master)
        lines = got.splitlines()
        assert lines and lines[0].startswith(b"$GNGGA") and all(_parse(ln + b"\n") for ln in lines)
    finally:
        output._sinks.clear()
        sink.close()
        os.close(master)
        os.close(slave)


class _FakePort:
    """A pyserial port that takes at most ``per_write`` bytes a call, or fails when told."""

    def __init__(self, per_write: int) -> None:
        self.per_write, self.got, self.broken = per_write, bytearray(), False

    def write(self, data: bytes) -> int:
        if self.broken:
            raise OSError(5, "Input/output error")
        self.got += data[: self.per_write]
        return min(len(data), self.per_write)

    def close(self) -> None:
        pass


def test_a_reopened_serial_port_never_gets_the_old_ports_rest_of_a_sentence(monkeypatch):
    """A sentence cut by a short write on one port is finished on that port, never on the next
    one after a reopen; and a port opened late keeps the rest of its own cut sentence."""
    import serial

    from surveynav.outputs.nmea_out import SerialSink

    ports, absent = [], [True]

    def serial_for_url(url, **kw):
        if absent[0]:
            raise serial.SerialException(f"could not open port {url}")
        ports.append(_FakePort(per_write=100))
        return ports[-1]

    monkeypatch.setattr(serial, "serial_for_url", serial_for_url)
    now = [0.0]
    output = NmeaOutput(NmeaConfig(enabled=True, port=None, rate_hz=20.0))
    sink = SerialSink("/dev/ttyNMEA", 115200, clock=lambda: now[0])
    output._sinks.append(sink)

    def epoch(k):
        output.publish(make_solution(T0 + k), make_fix(T0 + k))

    absent[0] = False
    now[0] = 1.0
    epoch(0)  # opened late, within this epoch; cut after 100 bytes (inside the 2nd sentence)
    epoch(1)  # the rest of that sentence first, then epoch 1 (cut again)
    first = ports[0]
    whole = bytes(first.got).split(b"\r\n")[:-1]  # the last one may still be cut
    assert len(whole) >= 2 and all(_parse(ln + b"\r\n") for ln in whole), bytes(first.got)
    epoch(2)  # cut again on the first port...
    first.broken = True
    epoch(3)  # ...which then fails: closed, retry in 0.5 s
    now[0] += 1.0
    epoch(4)  # reopened: the first port's rest is dropped, the new port starts at a sentence
    second = ports[1]
    assert second.got.startswith(b"$GNGGA"), bytes(second.got[:40])
    assert all(_parse(ln + b"\r\n") for ln in bytes(second.got).split(b"\r\n")[:-1])


@contextlib.contextmanager
def _real_gpsd():
    """Debian's gpsd reading a pty, listening on a free port: yields (pty master fd, port)."""
    master, slave = pty.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    os.chmod(path, 0o666)  # gpsd drops root privileges before opening the device
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    gpsd = subprocess.Popen(["gpsd", "-N", "-n", "-b", "-S", str(port), path],
                            stderr=subprocess.DEVNULL)
    try:
        for _ in range(50):  # listening before a gpspipe connects (gpspipe does not retry)
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        yield master, port
    finally:
        gpsd.terminate()
        gpsd.wait(5)
        os.close(master)
        os.close(slave)


def _gpsd_tpvs(mode: NavMode, count: int = 6, fix=make_fix):
    """Run our NMEA into Debian's gpsd on a pty and return gpsd's TPVs and what we published."""
    with _real_gpsd() as (master, port):
        def make():
            return NmeaOutput(NmeaConfig(enabled=True, port=None, rate_hz=5.0),
                              sinks=[FdSink(master)])

        with LiveOutput(make, mode=mode, fix=fix) as live:
            time.sleep(0.5)
            out = subprocess.run(["gpspipe", "-w", "-n", str(count + 6), f"127.0.0.1:{port}"],
                                 capture_output=True, text=True, timeout=15).stdout
    tpvs = []
    for line in out.splitlines():
        if '"class":"TPV"' in line and '"lat"' in line and '"time"' in line:
            tpvs.append(json.loads(line))
    return tpvs, live.published


needs_gpsd = pytest.mark.skipif(shutil.which("gpsd") is None or shutil.which("gpspipe") is None,
                                reason="Debian's gpsd / gpsd-clients not installed")


@needs_gpsd
def test_real_gpsd_reads_our_no_fix_as_no_fix():
    """What the daemon sends while it has no solution (GGA quality 0, RMC V): Debian's gpsd
    reports the device as seen but without a fix (TPV mode 1, no position), as for a receiver
    before its first fix."""
    stop = threading.Event()

    with _real_gpsd() as (master, port):
        output = NmeaOutput(NmeaConfig(enabled=True, port=None), sinks=[FdSink(master)])

        def feed():
            k = 0
            while not stop.is_set():
                output.publish_no_fix(T0 + 0.2 * k)
                k += 1
                time.sleep(0.2)

        th = threading.Thread(target=feed, daemon=True)
        th.start()
        try:
            out = subprocess.run(["gpspipe", "-w", "-n", "10", f"127.0.0.1:{port}"],
                                 capture_output=True, text=True, timeout=15).stdout
        finally:
            stop.set()
            th.join()
    tpvs = [json.loads(line) for line in out.splitlines() if '"class":"TPV"' in line]
    assert tpvs, out
    assert all(t["mode"] <= 1 and "lat" not in t for t in tpvs), tpvs


@needs_gpsd
def test_real_gpsd_reads_our_nmea():
    tpvs, published = _gpsd_tpvs(NavMode.DGPS_INS)
    assert len(tpvs) >= 3
    for tpv in tpvs:
        sol = _by_time(published, tpv["time"])
        assert abs(sol.t - (T0 + round((sol.t - T0) / 0.2) * 0.2)) < 1e-6
        assert tpv["mode"] == 3 and tpv["status"] == 2  # DGPS
        assert tpv["lat"] == pytest.approx(math.degrees(sol.lat), abs=1e-8)
        assert tpv["lon"] == pytest.approx(math.degrees(sol.lon), abs=1e-8)
        assert tpv["altHAE"] == pytest.approx(sol.h, abs=2e-3)
        assert tpv["speed"] == pytest.approx(10.0, abs=1e-2)
        assert tpv["track"] == pytest.approx(30.0, abs=1e-3)


@needs_gpsd
def test_real_gpsd_altitude_with_an_unknown_geoid_separation():
    """No separation known: GGA carries h with 0.000, and gpsd's altHAE is our h (an empty field
    would have gpsd add its own geoid model's separation, about 37 m here, to it)."""
    from dataclasses import replace

    tpvs, published = _gpsd_tpvs(NavMode.DGPS_INS, count=3,
                                 fix=lambda t: replace(make_fix(t), alt_msl=None))
    assert tpvs
    for tpv in tpvs:
        assert tpv["altHAE"] == pytest.approx(_by_time(published, tpv["time"]).h, abs=2e-3)


@needs_gpsd
def test_real_gpsd_sees_dead_reckoning():
    tpvs, _ = _gpsd_tpvs(NavMode.INS_VMS, count=3)
    assert tpvs and all(t["status"] == 5 for t in tpvs)  # gpsd's STATUS_DR


def test_diverged_solution_is_not_sent():
    from dataclasses import replace

    class Sink:
        data = b""

        def write(self, data):
            Sink.data += data
            return len(data)

        def close(self):
            pass

    out = NmeaOutput(NmeaConfig(port=None, rate_hz=1.0), sinks=[Sink()])
    out.publish(replace(make_solution(T0), lat=float("nan")), None)
    out.publish(make_solution(T0 + 1.0), None)
    assert out.stats.dropped == 1 and Sink.data.count(b"GGA") == 1
