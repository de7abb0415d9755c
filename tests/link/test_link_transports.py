"""The asyncio layer over real sockets and a real pty: every connection string kind,
reconnects, the hot-path callback, and the raw-frame tap."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

import pytest
from net_peer import PeerVehicle, PtyPeer, StreamPeer, UdpPeer

from solo_ilc.link.codec import Frame
from solo_ilc.link.config import LinkConfig
from solo_ilc.link.endpoints import parse_endpoint
from solo_ilc.link.errors import ConnectionStringError, LinkTimeoutError
from solo_ilc.link.events import Event, LinkWarning
from solo_ilc.link.targets import TargetLimits
from solo_ilc.link.telemetry import AttitudeSample
from solo_ilc.link.vehicle import Vehicle

CFG = LinkConfig(clock_rate_hz=0.0)


def run(main: Callable[[], Awaitable[None]], timeout: float = 20.0) -> None:
    async def bounded() -> None:
        await asyncio.wait_for(main(), timeout)

    asyncio.run(bounded())


def test_connection_strings() -> None:
    assert str(parse_endpoint("udpin:0.0.0.0:14550")) == "udpin:0.0.0.0:14550"
    assert parse_endpoint("udp:14550").host == "127.0.0.1"
    assert parse_endpoint("udpout:10.0.0.2:14550").kind == "udpout"
    assert parse_endpoint("tcp:127.0.0.1:5760").port == 5760
    assert parse_endpoint("tcpin:[::1]:5760").host == "::1"
    assert parse_endpoint("/dev/ttyUSB0:57600").baud == 57600
    assert parse_endpoint("/dev/ttyUSB0,921600").device == "/dev/ttyUSB0"
    assert parse_endpoint("serial:///dev/ttyACM0").baud == 115200
    assert parse_endpoint("tcpin:127.0.0.1:0").port == 0
    for bad, fragment in [
        ("http://x", "not a connection string"),
        ("tcp:host:0", "not 1..65535"),
        ("udpout:host:99999", "not 1..65535"),
        ("udpin:host:port", "not 0..65535"),
    ]:
        with pytest.raises(ConnectionStringError, match=fragment):
            parse_endpoint(bad)


async def _exercise(v: Vehicle, peer: PeerVehicle) -> None:
    """What every transport must carry: heartbeats both ways, commands, params, targets."""
    assert v.identity is not None and v.identity.sysid == 1
    await peer.wait_for("HEARTBEAT")
    assert await v.set_mode("GUIDED_NOGPS") == "GUIDED_NOGPS"
    await v.arm()
    assert v.status is not None and v.status.armed
    values = await v.read_params(["ANGLE_MAX", "GUID_TIMEOUT"])
    assert values == {"ANGLE_MAX": 2000.0, "GUID_TIMEOUT": 3.0}
    v.set_target_limits(TargetLimits.from_params(values))
    peer.send(peer.side.attitude(4321, 0.01))
    sample = await v.next_attitude(2.0)
    assert sample.time_boot_ms == 4321
    v.send_attitude_target(sample.time_boot_ms, 0.05, 0.0, 0.0, 0.5)
    await peer.wait_for("SET_ATTITUDE_TARGET")
    (_, target) = peer.of("SET_ATTITUDE_TARGET")[0]
    assert target.time_boot_ms == 4321


@contextlib.asynccontextmanager
async def udp_vehicle(**connect: Any) -> AsyncIterator[tuple[Vehicle, PeerVehicle]]:
    """A peer vehicle on a UDP port, and our Vehicle sending to it (udpout)."""
    peer = PeerVehicle()
    t, _ = await asyncio.get_running_loop().create_datagram_endpoint(
        lambda: UdpPeer(peer), local_addr=("127.0.0.1", 0)
    )
    port = t.get_extra_info("sockname")[1]
    v = await Vehicle.connect(f"udpout:127.0.0.1:{port}", CFG, **connect)
    try:
        yield v, peer
    finally:
        peer.close()
        t.close()
        await v.close()


@contextlib.asynccontextmanager
async def tcp_vehicle() -> AsyncIterator[tuple[Vehicle, PeerVehicle, list[StreamPeer]]]:
    """A peer vehicle serving TCP, our Vehicle its client; every connection it accepted."""
    peer = PeerVehicle()
    conns: list[StreamPeer] = []

    def factory() -> StreamPeer:
        conns.append(StreamPeer(peer))
        return conns[-1]

    server = await asyncio.get_running_loop().create_server(factory, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    v = await Vehicle.connect(f"tcp:127.0.0.1:{port}", CFG, heartbeat_timeout_s=5.0)
    try:
        yield v, peer, conns
    finally:
        peer.close()
        server.close()
        await v.close()


def test_udpin_answers_the_vehicle_that_spoke() -> None:
    async def main() -> None:
        v = await Vehicle.connect("udpin:127.0.0.1:0", CFG, heartbeat_timeout_s=None)
        assert v.transport is not None
        port = v.transport.local_address()[1]
        peer = PeerVehicle()
        loop = asyncio.get_running_loop()
        t, _ = await loop.create_datagram_endpoint(
            lambda: UdpPeer(peer, ("127.0.0.1", port)), local_addr=("127.0.0.1", 0)
        )
        try:
            await v.wait_heartbeat(5.0)
            await _exercise(v, peer)
        finally:
            peer.close()
            t.close()
            await v.close()

    run(main)


def test_udpout_sends_first_and_hears_replies() -> None:
    async def main() -> None:
        async with udp_vehicle(heartbeat_timeout_s=5.0) as (v, peer):
            await _exercise(v, peer)

    run(main)


def test_tcp_client_reconnects_after_the_vehicle_drops_it() -> None:
    async def main() -> None:
        async with tcp_vehicle() as (v, peer, conns):
            warnings: list[str] = []
            v.add_listener(
                lambda e: warnings.append(e.kind) if isinstance(e, LinkWarning) else None
            )
            await _exercise(v, peer)
            assert conns[0].transport is not None
            conns[0].transport.close()  # the vehicle end hangs up
            await v.wait_for(lambda: len(conns) == 2 and v.connected, 10.0, "reconnect")
            assert warnings[:2] == ["link_down", "link_up"]
            before = len(peer.of("HEARTBEAT"))
            await peer.wait_for("HEARTBEAT", before + 1)
            assert await v.set_mode("LOITER") == "LOITER"

    run(main)


def test_tcpin_takes_the_vehicle_as_a_client() -> None:
    async def main() -> None:
        v = await Vehicle.connect("tcpin:127.0.0.1:0", CFG, heartbeat_timeout_s=None)
        assert v.transport is not None
        port = v.transport.local_address()[1]
        peer = PeerVehicle()
        transport, _ = await asyncio.get_running_loop().create_connection(
            lambda: StreamPeer(peer), "127.0.0.1", port
        )
        try:
            await v.wait_heartbeat(5.0)
            await _exercise(v, peer)
        finally:
            peer.close()
            transport.close()
            await v.close()

    run(main)


def test_serial_over_a_pty() -> None:
    async def main() -> None:
        peer = PeerVehicle()
        pty = PtyPeer(peer)
        v = await Vehicle.connect(f"{pty.device}:57600", CFG, heartbeat_timeout_s=5.0)
        try:
            await _exercise(v, peer)
        finally:
            peer.close()
            await v.close()
            pty.close()

    run(main)


def test_hot_path_callback_answers_inside_the_read_callback_and_the_tap_sees_every_frame() -> None:
    async def main() -> None:
        async with udp_vehicle() as (v, peer):
            v.set_target_limits(TargetLimits(math.radians(20)))
            frames: list[Frame] = []
            v.add_frame_tap(frames.append)
            answered: list[int] = []

            def control(sample: AttitudeSample) -> None:
                v.send_attitude_target(sample.time_boot_ms, 0.0, 0.0, sample.yaw, 0.5)
                answered.append(sample.time_boot_ms)

            v.set_attitude_callback(control)
            for k in range(20):
                peer.send(peer.side.attitude(1000 + 10 * k, yaw=0.1))
            await peer.wait_for("SET_ATTITUDE_TARGET", 20)
            stamps = [m.time_boot_ms for _, m in peer.of("SET_ATTITUDE_TARGET")]
            assert stamps == [1000 + 10 * k for k in range(20)] == answered
            # The tap saw each ATTITUDE before the target that answered it, bytes intact.
            kinds = [(f.direction, f.message.get_type()) for f in frames if f.message is not None]
            att = [i for i, k in enumerate(kinds) if k == ("rx", "ATTITUDE")]
            tgt = [i for i, k in enumerate(kinds) if k == ("tx", "SET_ATTITUDE_TARGET")]
            assert len(att) == len(tgt) == 20 and all(a < b for a, b in zip(att, tgt, strict=True))
            for f in frames:
                if f.message is not None:
                    assert bytes(f.message.get_msgbuf()) == f.raw

    run(main)


def test_callback_errors_are_counted_not_fatal() -> None:
    async def main() -> None:
        async with udp_vehicle() as (v, peer):
            events: list[Event] = []
            v.add_listener(events.append)

            def broken(sample: AttitudeSample) -> None:
                raise RuntimeError("controller bug")

            v.set_attitude_callback(broken)
            peer.send(peer.side.attitude(5))
            await v.wait_for(lambda: v.callback_errors == 1, 2.0, "the callback")
            assert any(isinstance(e, LinkWarning) and e.kind == "callback_error" for e in events)
            # The link carries on; without a callback samples queue for next_attitude.
            v.set_attitude_callback(None)
            peer.send(peer.side.attitude(6))
            assert (await v.next_attitude(2.0)).time_boot_ms == 6

    run(main)


def test_no_vehicle_times_out_in_vehicle_time_with_a_clear_message() -> None:
    async def main() -> None:
        with pytest.raises(LinkTimeoutError, match="HEARTBEAT from an ArduCopter"):
            await Vehicle.connect("udpin:127.0.0.1:0", CFG, heartbeat_timeout_s=0.3)

    run(main)


def test_a_raising_listener_or_tap_is_counted_and_reported_and_tcp_stays_up() -> None:
    async def main() -> None:
        async with tcp_vehicle() as (v, peer, conns):
            events: list[Event] = []
            frames: list[Frame] = []

            def broken(ev: Event) -> None:
                raise RuntimeError("listener bug")

            def broken_tap(frame: Frame) -> None:
                raise ValueError("tap bug")

            # The broken ones first: the others after them must still see everything.
            v.add_listener(broken)
            v.add_frame_tap(broken_tap)
            v.add_listener(events.append)
            v.add_frame_tap(frames.append)
            before = len(peer.of("HEARTBEAT"))
            await _exercise(v, peer)  # modes, arming, params, a target: over the same TCP
            await peer.wait_for("HEARTBEAT", before + 1)
            assert len(conns) == 1 and v.connected, "the transport was never dropped"
            assert v.listener_errors > 0 and v.tap_errors > 0
            kinds = [e.kind for e in events if isinstance(e, LinkWarning)]
            assert "listener_error" in kinds and "tap_error" in kinds
            assert "link_down" not in kinds
            text = next(
                e.text for e in events if isinstance(e, LinkWarning) and "listener" in e.kind
            )
            assert "listener bug" in text

            def sent(kind: str) -> bool:
                return any(f.direction == "tx" and f.message and f.message.get_type() == kind
                           for f in frames)  # fmt: skip

            # the good tap sees the target at the next batch, as it always did
            await v.wait_for(lambda: sent("SET_ATTITUDE_TARGET"), 5.0, "the target in the tap")
            assert sent("COMMAND_LONG") and sent("PARAM_REQUEST_READ")

    run(main)
