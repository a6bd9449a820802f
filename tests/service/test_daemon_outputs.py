"""The daemon's wiring of the live outputs: the gpsd server answers ?WATCH={"nmea":true} with the
NMEA sentences even when the NMEA output is off, both outputs print UTC with the configured
``[gnss] leap_seconds``, and a DEGRADED daemon is not reported as DGPS-aided."""

import asyncio
import json
import socket
import time
from pathlib import Path

from surveynav.service.daemon import Daemon
from surveynav.settings import load_settings
from surveynav.types import FixQuality, GnssFix, NavMode, Solution

from service_fakes import FakeEngine

ROOT = Path(__file__).resolve().parents[2]
T0 = 1_400_000_000.0  # GPS s (2024-05-17)


def _port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _config(tmp: Path, name: str, body: str) -> Path:
    """A daemon config: the IMU on a free UDP port, ZeroMQ on a free TCP port, then ``body``."""
    path = tmp / name
    path.write_text(f"""
[imu]
protocol = "ch10"
port = {_port(socket.SOCK_DGRAM)}
message_map = "{ROOT}/drivers/ins-1553.toml"
[publish]
endpoint = "tcp://127.0.0.1:{_port()}"
{body}""")
    return path


def _settings(tmp: Path, leap: int):
    return load_settings(_config(tmp, "outputs.toml", f"""
[gnss]
device = "{tmp}/no-such-tty"
leap_seconds = {leap}
[log]
enabled = false
[outputs.gpsd]
enabled = true
port = 0
rate_hz = 1.0
[outputs.nmea]
enabled = false
"""))


def _solution(t: float) -> Solution:
    return Solution(t=t, lat=0.61, lon=2.37, h=40.0, vel_ned=(5.0, 1.0, 0.0), roll=0.0,
                    pitch=0.0, heading=0.2, sigma_pos_ned=(0.5, 0.4, 0.9),
                    sigma_vel_ned=(0.05, 0.05, 0.05), sigma_att=(0.001, 0.001, 0.005),
                    mode=NavMode.DGPS_INS)


async def _lines(reader: asyncio.StreamReader, until: bytes) -> list[bytes]:
    out = []
    while not out or until not in out[-1]:
        out.append(await asyncio.wait_for(reader.readline(), 5.0))
    return out


async def _watching(tmp: Path, leap: int):
    """A daemon with its gpsd output started, and a client watching its JSON and NMEA."""
    daemon = Daemon(_settings(tmp, leap), engine=FakeEngine())
    await daemon._start_outputs()
    (gpsd,) = daemon.outputs
    reader, writer = await asyncio.open_connection("127.0.0.1", gpsd.port)
    await _lines(reader, b'"VERSION"')
    writer.write(b'?WATCH={"enable":true,"json":true,"nmea":true};\n')
    await _lines(reader, b'"WATCH"')
    return daemon, reader, writer


def _run(tmp: Path, leap: int) -> dict[str, list]:
    """Three solutions one second apart through the daemon's outputs: the daemon in its filter's
    mode (DGPS fix), then DEGRADED. Returns what a client watching JSON and NMEA got."""
    async def main():
        daemon, reader, writer = await _watching(tmp, leap)
        daemon.pipeline.last_fix = GnssFix(t=T0, lat=0.61, lon=2.37, h=40.0,
                                           quality=FixQuality.DGPS, num_sats=9)
        got = {}
        for name, mode in (("first", None), ("aided", NavMode.DGPS_INS),
                           ("degraded", NavMode.DEGRADED)):
            if mode is not None:
                daemon.mode.mode = mode
            daemon._on_solution(_solution(T0 + len(got)))
            got[name] = await _lines(reader, b"ZDA")
        writer.close()
        for out in daemon.outputs:
            await out.close()
        daemon.publisher.close()
        return got

    return asyncio.run(main())


def _tpv(lines: list[bytes]) -> dict:
    return next(json.loads(x) for x in lines if b'"TPV"' in x)


def _nmea(lines: list[bytes], kind: bytes) -> list[str]:
    line = next(x for x in lines if x.startswith(b"$") and x[3:6] == kind)
    return line.decode().split("*")[0].split(",")


def test_gpsd_nmea_watch_leap_seconds_and_degraded(tmp_path):
    got = _run(tmp_path, leap=17)
    aided, degraded = got["aided"], got["degraded"]
    # NMEA through the gpsd server although [outputs.nmea] is off
    assert _nmea(aided, b"GGA")[6] == "2" and _nmea(degraded, b"GGA")[6] == "6"
    assert _tpv(aided)["status"] == 2 and _tpv(degraded)["status"] == 5
    assert _nmea(degraded, b"RMC")[12] == "E"
    assert any(b'"GST"' in x for x in aided)
    # GPS 1_400_000_001 s with 17 leap seconds is UTC 2024-05-17 16:53:04 (date -u -d @$((315964800 + 1400000001 - 17)))
    assert _tpv(aided)["time"] == "2024-05-17T16:53:04.000Z"
    assert _nmea(aided, b"ZDA")[1] == "165304.00"


def test_the_default_leap_seconds_shift_utc_by_one(tmp_path):
    got = _run(tmp_path, leap=18)
    assert _tpv(got["aided"])["time"] == "2024-05-17T16:53:03.000Z"
    assert _nmea(got["aided"], b"ZDA")[1] == "165303.00"


def test_corrections_from_a_raw_rtcm_stream_reach_the_receiver(tmp_path):
    """[corrections] source = a raw RTCM 3 stream (a base radio's serial port, a TCP server):
    frames are CRC-checked, forwarded to the receiver's port and counted in status, as from a
    caster; a corrupted frame is counted, not forwarded."""
    import contextlib
    import os
    import threading
    import tty

    from surveynav.sim.standin_caster import sample_corrections

    master, slave = os.openpty()
    tty.setraw(slave)
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    frames = sample_corrections()
    corrupt = bytearray(frames)
    corrupt[8] ^= 0x40  # inside the first frame's payload: its CRC-24Q fails

    done = threading.Event()

    def serve():
        conn, _ = server.accept()
        with conn, contextlib.suppress(OSError):  # the daemon may have had enough and closed
            conn.sendall(b"\x00garbage" + bytes(corrupt[:len(frames) // 2]))
            for _ in range(15):  # (a false length in the cut frame may hold the first ones)
                conn.sendall(frames)
                threading.Event().wait(0.05)
            done.wait(20.0)  # open until the test has looked: a close would change the state

    threading.Thread(target=serve, daemon=True).start()
    path = tmp_path / "rtcm.toml"
    text = _settings(tmp_path, 18).text  # the same sections, with a pty and the stream
    text = text.replace(f'device = "{tmp_path}/no-such-tty"', f'device = "{os.ttyname(slave)}"')
    text += f'\n[corrections]\nenabled = true\nsource = "tcp://127.0.0.1:{server.getsockname()[1]}"\n'
    path.write_text(text)
    settings = load_settings(path)
    assert settings.corrections.source.startswith("tcp://")

    async def main():
        daemon = Daemon(settings, engine=FakeEngine())
        daemon._loop = asyncio.get_running_loop()
        daemon._start_sources()
        status: dict = {}
        daemon.observers = (None, status.update)
        deadline = time.monotonic() + 15.0  # on a loaded machine the connect can come late
        while True:
            await asyncio.sleep(0.1)
            daemon._publish_status()
            c = status["corrections"]
            if (c["frames"] >= 5 and c["bad_frames"] >= 1) or time.monotonic() > deadline:
                break
        for src in daemon.sources.values():
            src.close()
        daemon.publisher.close()
        return status

    try:
        status = asyncio.run(main())
        os.set_blocking(master, False)
        got = os.read(master, 1 << 16)
    finally:
        done.set()
        os.close(master)
        os.close(slave)
        server.close()
    c = status["corrections"]
    assert c["enabled"] and c["state"] == "STREAMING" and c["connects"] == 1
    assert c["frames"] >= 5 and c["bad_frames"] >= 1 and c["age_s"] is not None
    assert got.count(frames) >= 5 and b"garbage" not in got and bytes(corrupt[:20]) not in got


def test_an_output_port_already_taken_stops_start_up_naming_the_key(tmp_path, capsys):
    """Another gpsd (or a second daemon) on the gpsd or NMEA port: exit 2 naming the key, as a
    ZeroMQ endpoint already bound does, and no log begun."""
    from surveynav import cli

    for section in ("gpsd", "nmea"):
        with socket.socket() as held:
            held.bind(("127.0.0.1", 0))
            held.listen()
            port = held.getsockname()[1]
            other = "nmea" if section == "gpsd" else "gpsd"
            path = _config(tmp_path, f"{section}.toml", f"""
[log]
directory = "{tmp_path}/logs-{section}"
[outputs.{section}]
enabled = true
port = {port}
[outputs.{other}]
enabled = false
""")
            assert cli.main(["run", "--config", str(path), "--duration", "2"]) == 2
        err = capsys.readouterr().err
        assert f"key 'outputs.{section}.port' = {port}: cannot listen on 127.0.0.1:{port}" in err, err
        assert str(path) in err
        assert not list((tmp_path / f"logs-{section}").glob("*.mcap"))
    # an address this host does not have: the bind key is named
    path = tmp_path / "gpsd.toml"
    path.write_text(path.read_text().replace("[outputs.gpsd]\nenabled = true\n",
                                             '[outputs.gpsd]\nenabled = true\nbind = "192.0.2.1"\n'))
    assert cli.main(["run", "--config", str(path), "--duration", "2"]) == 2
    assert "key 'outputs.gpsd.bind' = '192.0.2.1': cannot listen on 192.0.2.1:" in capsys.readouterr().err


def test_without_a_solution_the_outputs_say_no_fix(tmp_path):
    """Aligning (or the IMU silent): gpsd clients get TPV mode 1 and NMEA clients GGA quality 0
    and RMC V at the status rate, as from a receiver without a fix, not silence; a solution
    given to the outputs stops it."""
    from pynmeagps import NMEAReader

    async def main():
        daemon, reader, writer = await _watching(tmp_path, 18)
        daemon._outputs_without_solution()  # no GPS time yet: no time fields
        first = await _lines(reader, b"RMC")
        daemon.timekeeper.host.add_edge(time.monotonic_ns(), int((T0 + 5.0) * 1e9))
        daemon._outputs_without_solution()
        timed = await _lines(reader, b"RMC")
        daemon._on_solution(_solution(T0 + 6.0))
        aided = await _lines(reader, b"ZDA")
        daemon._outputs_without_solution()  # a solution just now: nothing more is sent
        try:
            extra = await asyncio.wait_for(reader.readline(), 0.3)
        except asyncio.TimeoutError:
            extra = b""
        writer.close()
        for out in daemon.outputs:
            await out.close()
        daemon.publisher.close()
        return first, timed, aided, extra

    first, timed, aided, extra = asyncio.run(main())
    tpv = _tpv(first)
    assert tpv["mode"] == 1 and "time" not in tpv and "lat" not in tpv
    gga = NMEAReader.parse(next(x for x in first if x[3:6] == b"GGA"), validate=1)
    rmc = NMEAReader.parse(next(x for x in first if x[3:6] == b"RMC"), validate=1)
    assert gga.quality == 0 and gga.lat == "" and rmc.status == "V"
    tpv = _tpv(timed)
    assert tpv["mode"] == 1 and tpv["time"].startswith("2024-05-17T16:53:")
    assert _nmea(timed, b"GGA")[1].startswith("1653") and _nmea(timed, b"GGA")[6] == "0"
    assert _tpv(aided)["mode"] == 3 and extra == b""
