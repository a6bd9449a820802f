"""Driver tasks on the asyncio loop: a CAN bus through python-can's Notifier, reopened with
backoff after a bus error; frames logged as SocketCAN can_frame bytes."""

import asyncio

import can

from surveynav.service.sources import CanSource, can_frame_parse
from surveynav.transports.backoff import Backoff, LinkState


def test_can_source_receives_and_reopens():
    got: list[bytes] = []

    async def scenario():
        loop = asyncio.get_running_loop()
        src = CanSource("wheel", "virtual", "surveynav-test-sources",
                        lambda raw, ns: got.append(raw), backoff=Backoff(initial=0.05, jitter=0.0))
        src.start(loop)
        tx = can.Bus(interface="virtual", channel="surveynav-test-sources")
        try:
            tx.send(can.Message(arbitration_id=0x621, data=b"\x01\x02\x03", is_extended_id=False))
            await asyncio.sleep(0.3)
            assert src.state is LinkState.OPEN and len(got) == 1
            src._failed(can.CanError("bus-off"))  # what the Notifier reports on a bus error
            assert src.state is LinkState.WAITING
            await asyncio.sleep(0.3)
            assert src.state is LinkState.OPEN and src.failures == 1
            tx.send(can.Message(arbitration_id=0x621, data=b"\x04", is_extended_id=False))
            await asyncio.sleep(0.3)
        finally:
            tx.shutdown()
            src.close()

    asyncio.run(scenario())
    assert len(got) == 2
    assert can_frame_parse(got[0]) == (0x621, False, b"\x01\x02\x03")
    assert can_frame_parse(got[1]) == (0x621, False, b"\x04")


def test_a_silent_udp_bridge_is_rebound_and_heard_again():
    """The loop waits on the socket, so a bridge that stops sending never wakes it: the idle
    check reads anyway, the UDP transport raises on its silence, and the socket is rebound;
    datagrams sent after that arrive."""
    import socket

    from surveynav.service.sources import StreamSource

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    got: list[bytes] = []

    async def scenario():
        src = StreamSource("imu", f"udp://127.0.0.1:{port}?silence=0.3",
                           lambda raw, ns: got.append(raw),
                           backoff=Backoff(initial=0.05, jitter=0.0))
        src.start(asyncio.get_running_loop())
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            tx.sendto(b"one", ("127.0.0.1", port))
            await asyncio.sleep(1.6)  # silence 0.3 s, an idle check every 0.5 s, a retry
            assert src.link.failures >= 1 and src.link.reopens >= 1, src.link.last_error
            assert "no datagram" in (src.link.last_error or "")
            for _ in range(40):  # the bridge speaks again (as it would: every sample)
                tx.sendto(b"two", ("127.0.0.1", port))
                await asyncio.sleep(0.05)
                if b"two" in got:
                    break
        finally:
            tx.close()
            src.close()

    asyncio.run(scenario())
    assert got[0] == b"one" and b"two" in got


def test_can_frames_are_stamped_with_their_receive_time():
    """python-can's Message.timestamp (wall s; the kernel's on SocketCAN) is carried over to the
    monotonic clock, so a frame the loop takes late keeps its arrival time; absurd stamps are
    not believed."""
    from surveynav.service.sources import arrival_ns

    now_ns, wall = 5_000_000_000, 1_700_000_000.0
    assert abs(arrival_ns(wall - 0.012, now_ns=now_ns, wall_s=wall) - (now_ns - 12_000_000)) < 1000
    assert arrival_ns(wall + 0.5, now_ns=now_ns, wall_s=wall) == now_ns  # from the future
    assert arrival_ns(0.0, now_ns=now_ns, wall_s=wall) == now_ns  # no stamp
    got = []

    async def scenario():
        loop = asyncio.get_running_loop()
        src = CanSource("wheel", "virtual", "surveynav-test-stamps",
                        lambda raw, ns: got.append(ns))
        src.start(loop)
        tx = can.Bus(interface="virtual", channel="surveynav-test-stamps")
        try:
            import time

            sent = time.monotonic_ns()
            tx.send(can.Message(arbitration_id=0x621, data=b"\x01", is_extended_id=False))
            time.sleep(0.05)  # the loop is blocked: the callback runs >= 50 ms after arrival
            await asyncio.sleep(0.1)
            return sent
        finally:
            tx.shutdown()
            src.close()

    sent = asyncio.run(scenario())
    assert len(got) == 1 and abs(got[0] - sent) < 10_000_000, (got[0] - sent) / 1e6
