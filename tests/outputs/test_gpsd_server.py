"""The gpsd-compatible server, against real gpsd clients (gpsdclient, gpspipe, cgps)."""

from __future__ import annotations

import json
import math
import os
import re
import select
import shutil
import socket
import subprocess
import time

import pytest

from surveynav.outputs import gpsd_json
from surveynav.outputs.gpsd_server import GpsdConfig, GpsdServer, split_requests
from surveynav.types import FixQuality, NavMode

from .conftest import T0, LiveOutput, make_fix, make_solution

def _server() -> GpsdServer:
    return GpsdServer(GpsdConfig(enabled=True, port=0, rate_hz=5.0))


def _lines(sock: socket.socket, count: int, timeout: float = 5.0) -> list[dict]:
    sock.settimeout(timeout)
    out, buf = [], b""
    while len(out) < count:
        chunk = sock.recv(65536)
        assert chunk, "server closed the connection"
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            out.append(json.loads(line))
    return out


def test_status_follows_navigation_mode():
    dgps = make_fix(T0, FixQuality.DGPS)
    plain = make_fix(T0, FixQuality.GPS)
    assert gpsd_json.tpv_status(make_solution(T0), dgps) == 2
    assert gpsd_json.tpv_status(make_solution(T0), plain) == 6
    assert gpsd_json.tpv_status(make_solution(T0, NavMode.INS_VMS), dgps) == 5
    assert gpsd_json.tpv_status(make_solution(T0, NavMode.INS_ONLY), None) == 5
    aligning = gpsd_json.tpv(make_solution(T0, NavMode.ALIGNING), None, device="d", geoid_sep_m=0)
    assert aligning["mode"] == 1 and "lat" not in aligning


def test_tpv_fields_and_units():
    sol = make_solution(T0 + 10.0)
    msg = gpsd_json.tpv(sol, make_fix(T0 + 10.0), device="surveynav", geoid_sep_m=37.0)
    assert msg["mode"] == 3 and msg["status"] == 2
    assert msg["time"] == "2026-01-04T00:59:52.000Z"  # GPS - UTC = 18 s
    assert msg["lat"] == pytest.approx(math.degrees(sol.lat), abs=1e-9)
    assert msg["altMSL"] == pytest.approx(sol.h - 37.0, abs=1e-4)
    assert msg["speed"] == pytest.approx(10.0) and msg["track"] == pytest.approx(30.0)
    assert msg["climb"] == pytest.approx(0.1)
    # 95 % circular radius from sigma_n = 0.5, sigma_e = 0.4
    assert msg["eph"] == pytest.approx(2.4477 * math.sqrt((0.25 + 0.16) / 2), abs=2e-3)
    assert msg["epv"] == pytest.approx(1.96 * 0.9, abs=2e-3)
    for key in ("velN", "velE", "velD", "altHAE", "eps", "epx", "epy"):
        assert key in msg
    # speed and track errors from sigma_vn = sigma_ve = 0.02 m/s at 10 m/s: along and across the
    # track 0.02 m/s, 95 % = 1.96 x; the track error is the cross-track part over the speed
    assert msg["eps"] == pytest.approx(1.96 * 0.02, abs=1e-3)
    assert msg["epd"] == pytest.approx(math.degrees(1.96 * 0.02 / 10.0), abs=1e-4)
    assert msg["epc"] == pytest.approx(1.96 * 0.03, abs=1e-3)
    fix = make_fix(T0 + 10.0)
    assert msg["dgpsAge"] == fix.correction_age and msg["dgpsSta"] == fix.station_id
    # dead reckoning (INS/VMS): no corrections' age or station, as in the GGA of the same epoch
    dr = gpsd_json.tpv(make_solution(T0 + 10.0, NavMode.INS_VMS), fix, device="surveynav",
                       geoid_sep_m=37.0)
    assert dr["status"] == 5 and "dgpsAge" not in dr and "dgpsSta" not in dr


def test_split_requests():
    assert split_requests('?WATCH={"enable":true};?POLL;\n') == ['?WATCH={"enable":true}', "?POLL"]


def test_protocol_requests_over_tcp():
    with LiveOutput(_server) as live, socket.create_connection(("127.0.0.1", live.output.port)) as s:
        assert _lines(s, 1)[0]["class"] == "VERSION"
        s.sendall(b"?VERSION;?DEVICES;\n")
        version, devs = _lines(s, 2)
        assert version["proto_major"] == 3 and devs["devices"][0]["path"] == "surveynav"
        time.sleep(0.5)
        s.sendall(b"?POLL;\n")
        poll = _lines(s, 1)[0]
        assert poll["class"] == "POLL" and poll["tpv"][0]["mode"] == 3 and poll["sky"][0]["hdop"] == 0.9
        gst = poll["gst"][0]  # the filter's 1-sigma north, east, down (make_solution: 0.5, 0.4, 0.9)
        assert (gst["lat"], gst["lon"], gst["alt"]) == (0.5, 0.4, 0.9)
        assert gst["rms"] == pytest.approx((0.5**2 + 0.4**2 + 0.9**2) ** 0.5, abs=1e-3)
        s.sendall(b"?FOO;\n")
        assert _lines(s, 1)[0]["class"] == "ERROR"
        s.sendall(b'?WATCH={"enable":true,"json":true};\n')
        msgs = _lines(s, 8)
        assert [m["class"] for m in msgs[:2]] == ["DEVICES", "WATCH"]
        classes = {m["class"] for m in msgs[2:]}
        assert {"TPV", "ATT", "GST"} <= classes


def test_gpsdclient_reads_tpv():
    gpsdclient = pytest.importorskip("gpsdclient")
    with LiveOutput(_server) as live:
        with gpsdclient.GPSDClient(port=live.output.port, timeout=5) as client:
            tpvs = []
            for msg in client.dict_stream(filter=["TPV"]):
                tpvs.append(msg)
                if len(tpvs) == 4:
                    break
    published = {round(s.t, 2): s for s in live.published}
    for msg in tpvs:
        assert msg["mode"] == 3 and msg["status"] == 2
        t = msg["time"].timestamp() - 315964800 + 18  # Unix -> GPS s
        sol = published[round(t, 2)]
        assert msg["lat"] == pytest.approx(math.degrees(sol.lat), abs=1e-8)
        assert msg["lon"] == pytest.approx(math.degrees(sol.lon), abs=1e-8)
    gaps = [b["time"] - a["time"] for a, b in zip(tpvs, tpvs[1:])]
    assert all(abs(g.total_seconds() - 0.2) < 1e-3 for g in gaps)  # 5 Hz


@pytest.mark.skipif(shutil.which("gpspipe") is None, reason="gpspipe (Debian gpsd-clients) not installed")
def test_gpspipe_watch():
    with LiveOutput(_server) as live:
        out = subprocess.run(["gpspipe", "-w", "-n", "10", f"127.0.0.1:{live.output.port}"],
                             capture_output=True, timeout=10, check=True, text=True).stdout
    msgs = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert msgs[0]["class"] == "VERSION"
    assert any(m["class"] == "TPV" and m["mode"] == 3 for m in msgs)
    assert any(m["class"] == "ATT" for m in msgs)


@pytest.mark.skipif(shutil.which("gpspipe") is None, reason="gpspipe (Debian gpsd-clients) not installed")
@pytest.mark.parametrize("mode, quality, status", [
    (NavMode.DGPS_INS, FixQuality.DGPS, 2),  # DGPS-aided
    (NavMode.DGPS_INS, FixQuality.GPS, 6),  # other GNSS aiding: GNSS + dead reckoning
    (NavMode.INS_VMS, FixQuality.DGPS, 5),  # dead reckoning only
])
def test_gpspipe_sees_each_status(mode, quality, status):
    with LiveOutput(_server, mode=mode, fix=lambda t: make_fix(t, quality)) as live:
        out = subprocess.run(["gpspipe", "-w", "-n", "8", f"127.0.0.1:{live.output.port}"],
                             capture_output=True, timeout=10, check=True, text=True).stdout
    tpvs = [json.loads(x) for x in out.splitlines() if '"TPV"' in x]
    assert tpvs and {m["status"] for m in tpvs} == {status}


@pytest.mark.skipif(shutil.which("gpspipe") is None, reason="gpspipe (Debian gpsd-clients) not installed")
def test_gpspipe_raw_nmea():
    """`gpspipe -r` asks for NMEA: it gets the NMEA output's sentences, checksummed."""
    from pynmeagps import NMEAReader

    from surveynav.outputs.nmea_out import NmeaConfig, NmeaOutput

    nmea = NmeaOutput(NmeaConfig(port=None))

    def make():
        return GpsdServer(GpsdConfig(port=0), nmea_sentences=nmea.sentences)

    with LiveOutput(make) as live:
        out = subprocess.run(["gpspipe", "-r", "-n", "16", f"127.0.0.1:{live.output.port}"],
                             capture_output=True, timeout=10, check=True).stdout
    sentences = [line + b"\r\n" for line in out.replace(b"\r", b"").split(b"\n")
                 if line.startswith(b"$")]
    kinds = {NMEAReader.parse(s, validate=1).msgID for s in sentences}
    assert {"GGA", "RMC", "ZDA"} <= kinds, out


@pytest.mark.skipif(shutil.which("cgps") is None, reason="cgps (Debian gpsd-clients) not installed")
def test_cgps_shows_our_fix():
    import fcntl
    import pty
    import struct
    import termios

    with LiveOutput(_server) as live:
        master, slave = pty.openpty()
        # cgps lays out its windows for the terminal size; give it room for the full screen.
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
        proc = subprocess.Popen(["cgps", "-s", f"127.0.0.1:{live.output.port}"], stdin=slave,
                                stdout=slave, stderr=slave, env={**os.environ, "TERM": "xterm"})
        screen, end = b"", time.monotonic() + 2.0
        while time.monotonic() < end:
            if select.select([master], [], [], 0.1)[0]:
                screen += os.read(master, 65536)
        proc.terminate()
        proc.wait(5)
        os.close(master)
        os.close(slave)
    text = re.sub(rb"\x1b\[[0-9;?]*[A-Za-z]", b" ", screen).decode("latin1")
    if "Error opening terminal" in text:
        pytest.skip("no terminfo entry for xterm: cgps cannot draw its screen here")
    assert "WARNING" not in text
    assert re.search(r"34\.980\d+ N", text) and re.search(r"135\.960\d+ E", text)
    assert "3D DGPS FIX" in text


def test_nmea_watch_streams_sentences():
    from surveynav.outputs.nmea_out import NmeaConfig, NmeaOutput

    nmea = NmeaOutput(NmeaConfig(port=None))

    def make():
        return GpsdServer(GpsdConfig(port=0), nmea_sentences=nmea.sentences)

    with LiveOutput(make) as live, socket.create_connection(("127.0.0.1", live.output.port)) as s:
        _lines(s, 1)
        s.sendall(b'?WATCH={"enable":true,"nmea":true};\n')
        assert [m["class"] for m in _lines(s, 2)] == ["DEVICES", "WATCH"]
        buf = b""
        while buf.count(b"\n") < 6:
            buf += s.recv(4096)
    assert buf.startswith(b"$GN")


def test_no_altmsl_while_the_geoid_separation_is_unknown():
    """Without a geoid separation from the receiver or the config, TPV leaves altMSL and geoidSep
    out instead of sending altMSL = altHAE with a geoidSep of 0; once a fix carries alt_msl the
    separation is h - alt_msl, and it is kept for later fixes that do not carry one."""
    from dataclasses import replace

    from surveynav.outputs.live_common import GeoidSeparation

    sol = make_solution(T0 + 1.0)
    no_msl = replace(make_fix(T0 + 1.0), alt_msl=None)
    geoid = GeoidSeparation(GpsdConfig().geoid_separation_m)
    msg = gpsd_json.tpv(sol, no_msl, device="d", geoid_sep_m=geoid.update(no_msl))
    assert msg["altHAE"] == pytest.approx(sol.h, abs=1e-4)
    assert "altMSL" not in msg and "geoidSep" not in msg
    assert geoid.update(make_fix(T0 + 2.0)) == pytest.approx(37.0)
    msg = gpsd_json.tpv(sol, no_msl, device="d", geoid_sep_m=geoid.update(no_msl))
    assert msg["geoidSep"] == pytest.approx(37.0) and msg["altMSL"] == pytest.approx(sol.h - 37.0)


def test_sky_carries_the_receivers_dops():
    sky = gpsd_json.sky(make_fix(T0), device="d")
    assert (sky["hdop"], sky["vdop"], sky["pdop"]) == (0.9, 1.5, 1.8)


def test_poll_before_gps_time_is_known_and_an_endless_line(caplog):
    """While the daemon says "no fix" without a GPS time yet (a cold start), ?POLL is answered
    with that TPV and the client kept; a request line over the stream limit (64 KiB, no newline)
    closes that client quietly, counted as a bad request, nothing logged as an error."""
    import asyncio

    async def main():
        server = _server()
        await server.start()
        try:
            server.publish_no_fix(None)
            reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
            await reader.readline()  # VERSION
            writer.write(b"?POLL;?VERSION;\n")
            poll = json.loads(await asyncio.wait_for(reader.readline(), 5.0))
            version = json.loads(await asyncio.wait_for(reader.readline(), 5.0))
            writer.close()
            reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
            await reader.readline()
            writer.write(b"?" + b"B" * 100_000)
            await writer.drain()
            closed = await asyncio.wait_for(reader.read(), 5.0)
            writer.close()
            return poll, version, closed, server.stats.bad_requests
        finally:
            await server.close()

    poll, version, closed, bad = asyncio.run(main())
    assert poll["class"] == "POLL" and "time" not in poll
    assert poll["tpv"][0]["mode"] == 1 and "lat" not in poll["tpv"][0]
    assert version["class"] == "VERSION"  # the client was kept after the POLL
    assert closed == b"" and bad == 1
    assert not [r for r in caplog.records if r.levelname == "ERROR"]


class _Buffered:
    """A stand-in for a client's StreamWriter that keeps what is written to it."""

    class _Transport:
        @staticmethod
        def get_write_buffer_size() -> int:
            return 0

    transport = _Transport()

    def __init__(self) -> None:
        self.data = bytearray()

    def is_closing(self) -> bool:
        return False

    def write(self, data: bytes) -> None:
        self.data += data


def test_each_message_is_encoded_once_for_all_watchers(monkeypatch):
    """With many clients watching, a message is JSON-encoded once, not once per client (that was
    3 ms a publish with 100 watchers, enough to delay the daemon's loop), and every client gets
    the same lines."""
    from surveynav.outputs import gpsd_server
    from surveynav.outputs.gpsd_server import _Client

    encoded = []
    real = gpsd_server.json_line
    monkeypatch.setattr(gpsd_server, "json_line", lambda obj: encoded.append(obj) or real(obj))
    server = _server()
    writers = [_Buffered() for _ in range(20)]
    for writer in writers:
        client = _Client(writer)  # type: ignore[arg-type]
        client.watch = client.json = True
        server._clients.add(client)
    server.publish(make_solution(T0), make_fix(T0))
    assert [m["class"] for m in encoded] == ["TPV", "ATT", "GST", "SKY"]
    server.publish_no_fix(T0 + 1.0)
    assert len(encoded) == 5 and encoded[-1]["mode"] == 1
    first = bytes(writers[0].data)
    assert first.count(b"\r\n") == 5 and all(bytes(w.data) == first for w in writers)
    assert [json.loads(line)["class"] for line in first.split(b"\r\n")[:-1]] == [
        "TPV", "ATT", "GST", "SKY", "TPV"]


def test_watch_flags_not_named_keep_their_values_as_in_gpsd():
    """gpsd's ?WATCH has json and nmea "nodefault": a second watch naming only nmea adds NMEA to
    the JSON (it used to switch JSON off); a bare enable on a fresh client means JSON, and a
    watch turned off and on again keeps what was chosen."""
    from surveynav.outputs.gpsd_server import _Client
    from surveynav.outputs.nmea_out import NmeaConfig, NmeaOutput

    nmea = NmeaOutput(NmeaConfig(port=None))
    server = GpsdServer(GpsdConfig(port=0), nmea_sentences=nmea.sentences)

    def watch(client, arg: str) -> dict:
        writer = client.writer
        start = len(writer.data)
        server._answer(client, f"?WATCH={arg}")
        return json.loads(bytes(writer.data[start:]).split(b"\r\n")[1])  # after DEVICES

    def streams(client) -> tuple[bool, bool]:
        """(JSON, NMEA) in what one publish sends this client."""
        writer = client.writer
        start = len(writer.data)
        server.publish(make_solution(T0 + len(writer.data)), make_fix(T0))
        got = bytes(writer.data[start:])
        return b'"TPV"' in got, b"$GN" in got

    fresh = _Client(_Buffered())  # type: ignore[arg-type]
    server._clients.add(fresh)
    reply = watch(fresh, '{"enable":true}')
    assert (reply["enable"], reply["json"], reply["nmea"]) == (True, True, False)
    both = _Client(_Buffered())  # type: ignore[arg-type]
    server._clients.add(both)
    watch(both, '{"enable":true,"json":true}')
    reply = watch(both, '{"enable":true,"nmea":true}')
    assert (reply["json"], reply["nmea"]) == (True, True)
    assert streams(both) == (True, True)
    watch(both, '{"enable":false}')
    assert streams(both) == (False, False)
    watch(both, '{"enable":true}')
    assert streams(both) == (True, True)
    raw = _Client(_Buffered())  # type: ignore[arg-type]
    server._clients.add(raw)
    reply = watch(raw, '{"enable":true,"nmea":true}')  # gpspipe -r
    assert (reply["json"], reply["nmea"]) == (False, True) and streams(raw) == (False, True)
    # JSON switched off stays off: a bare enable means JSON only before either was chosen
    quiet = _Client(_Buffered())  # type: ignore[arg-type]
    server._clients.add(quiet)
    watch(quiet, '{"enable":true,"json":false}')
    reply = watch(quiet, '{"enable":true}')
    assert (reply["enable"], reply["json"], reply["nmea"]) == (True, False, False)
