"""The asyncio link over real loopback sockets: round trips, bad input, signing, streams."""

import asyncio
import os
import socket

import numpy as np
import pytest

from tests.mavlink.helpers import heartbeat, is_type, udp_pair
from uavfleet.mavlink import ConnectionTimeout, MavlinkError
from uavfleet.mavlink.link import MavlinkLink, dialect, new_codec, setup_signing


async def test_mavlink20_env_is_set_before_pymavlink():
    assert os.environ.get("MAVLINK20") == "1"
    assert float(dialect.WIRE_PROTOCOL_VERSION) == 2.0


async def test_udp_round_trip_with_explicit_ids():
    a, b = await udp_pair()
    async with a, b:
        assert not a.send(heartbeat(a))  # udpin has nobody to answer before it hears someone
        b.send(heartbeat(b, kind=6))
        got = await a.wait_for(is_type("HEARTBEAT"), timeout_s=2)
        assert (got.get_srcSystem(), got.get_srcComponent(), got.type) == (255, 190, 6)
        assert a.peer_address == b.local_address
        assert a.send(heartbeat(a))  # now it answers the peer it heard
        back = await b.wait_for(is_type("HEARTBEAT"), timeout_s=2)
        assert (back.get_srcSystem(), back.get_srcComponent()) == (1, 1)
        assert back.get_msgbuf()[0] == 0xFD  # MAVLink 2 framing


async def test_bad_source_ids():
    with pytest.raises(MavlinkError, match="source ids"):
        await MavlinkLink.open("udpin:127.0.0.1:0", source_system=0, source_component=1)


async def test_udp_garbage_and_truncated_frames_are_ignored():
    a, b = await udp_pair()
    async with a, b:
        rng = np.random.default_rng(7)
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            target = ("127.0.0.1", a.local_address[1])
            frame = heartbeat(b).pack(new_codec(9, 9))
            junk = [
                rng.integers(0, 256, size=int(n), dtype=np.uint8).tobytes() for n in (1, 7, 300)
            ]
            junk += [b"\xfd" * 40, frame[:5], frame[:-1], b"\xfe\x09" + bytes(20)]
            corrupt = bytearray(frame)
            corrupt[-1] ^= 0xFF  # bad CRC
            junk.append(bytes(corrupt))
            for chunk in junk:
                raw.sendto(chunk, target)
            # A truncated frame followed by a good one in the same datagram: the good one may be
            # lost (MAVLink resyncs on the next magic byte) but the link must survive.
            raw.sendto(frame[:10] + frame, target)
            raw.sendto(frame, target)
            got = await a.wait_for(lambda m: m.get_srcSystem() == 9, timeout_s=2)
            assert got.get_type() == "HEARTBEAT"
            assert a.counters["bad"] >= 3
            # ... and the link still works both ways afterwards.
            b.send(b.mav.ping_encode(1, 2, 0, 0))
            await a.wait_for(is_type("PING"), timeout_s=2)
        finally:
            raw.close()


async def test_tcp_stream_resyncs_after_garbage():
    server = await MavlinkLink.open("tcpin:127.0.0.1:0", source_system=1, source_component=1)
    async with server:
        _reader, writer = await asyncio.open_connection("127.0.0.1", server.local_address[1])
        codec = new_codec(42, 1)
        frame = codec.heartbeat_encode(2, 3, 0, 0, 0).pack(codec)
        writer.write(b"\x00\x01garbage\xfd\x03" + bytes(range(50)) + frame[:4])
        # The cut frame's length field swallows what follows (MAVLink resyncs on a later magic
        # byte), so send several good frames glued together; some must come through.
        # Each frame encoded anew: its sequence number (and so its CRC) changes, as on a real
        # link; a stream of identical frames can keep the parser misaligned for good.
        sender = MavlinkLink(server.endpoint, source_system=42, source_component=1)
        hb = codec.heartbeat_encode(2, 3, 0, 0, 0)
        writer.write(b"".join(sender.encode(hb) for _ in range(10)))
        await writer.drain()
        seen = []
        async with server.messages(lambda m: m.get_srcSystem() == 42) as stream:
            async with asyncio.timeout(2):
                async for msg in stream:
                    seen.append(msg)
                    if len(seen) == 2:
                        break
        assert all(m.get_type() == "HEARTBEAT" for m in seen)
        writer.close()
        await writer.wait_closed()


async def test_wait_for_times_out_with_connection_timeout():
    a, b = await udp_pair()
    async with a, b:
        with pytest.raises(ConnectionTimeout, match=r"within 0\.05 s"):
            await a.wait_for(is_type("HEARTBEAT"), timeout_s=0.05)


async def test_one_dispatcher_all_handlers_and_a_failing_one():
    a, b = await udp_pair()
    async with a, b:
        seen: list[str] = []

        def boom(msg):
            raise RuntimeError("handler bug")

        a.add_handler(boom)
        remove = a.add_handler(lambda m: seen.append(m.get_type()))
        b.send(heartbeat(b))
        b.send(b.mav.ping_encode(1, 1, 0, 0))
        await a.wait_for(is_type("PING"), timeout_s=2)
        assert seen == ["HEARTBEAT", "PING"]
        assert a.counters["handler_errors"] == 2  # counted, logged, and the link goes on
        remove()
        b.send(heartbeat(b))
        await a.wait_for(is_type("HEARTBEAT"), timeout_s=2)
        assert seen == ["HEARTBEAT", "PING"]


async def test_message_stream_is_bounded_and_keeps_the_newest():
    a, b = await udp_pair()
    async with a, b:
        stream = a.messages(is_type("PING"), maxsize=4)
        for seq in range(10):
            b.send(b.mav.ping_encode(seq, seq, 0, 0))
        await a.wait_for(lambda m: m.get_type() == "PING" and m.seq == 9, timeout_s=2)
        got = []
        async with asyncio.timeout(2):
            async for msg in stream:
                got.append(msg.seq)
                if msg.seq == 9:
                    break
        stream.close()
        assert got == [6, 7, 8, 9]
        assert stream.dropped == 6


async def test_close_is_idempotent_and_stops_sending():
    a, b = await udp_pair()
    await a.close()
    await a.close()
    assert a.closed
    assert not a.send(heartbeat(a))
    await b.close()


async def test_signed_link_accepts_signed_and_drops_unsigned():
    key = bytes(range(32))
    signed = await MavlinkLink.open(
        "udpin:127.0.0.1:0", source_system=1, source_component=1, signing_key=key
    )
    port = signed.local_address[1]
    good = await MavlinkLink.open(
        f"udpout:127.0.0.1:{port}", source_system=200, source_component=1, signing_key=key
    )
    plain = await MavlinkLink.open(
        f"udpout:127.0.0.1:{port}", source_system=201, source_component=1
    )
    wrong = await MavlinkLink.open(
        f"udpout:127.0.0.1:{port}", source_system=202, source_component=1, signing_key=bytes(32)
    )
    async with signed, good, plain, wrong:
        for link in (plain, wrong, good):
            link.send(heartbeat(link))
        got = await signed.wait_for(is_type("HEARTBEAT"), timeout_s=2)
        assert got.get_srcSystem() == 200  # the unsigned and wrongly signed ones were dropped
        assert signed.counters["bad"] == 2
        assert signed.mav.signing.goodsig_count == 1


def test_signing_key_checks():
    from uavfleet.mavlink import signing_key_from_text

    with pytest.raises(MavlinkError, match="32 bytes"):
        setup_signing(new_codec(1, 1), b"short")
    assert signing_key_from_text("00" * 32) == bytes(32)
    assert len(signing_key_from_text("correct horse")) == 32
    with pytest.raises(MavlinkError):
        signing_key_from_text("  ")


async def test_sequence_numbers_count_up():
    a, b = await udp_pair()
    async with a, b:
        stream = a.messages(is_type("PING"))
        for i in range(3):
            b.send(b.mav.ping_encode(i, i, 0, 0))
        seqs = []
        async with asyncio.timeout(2):
            async for msg in stream:
                seqs.append(msg.get_seq())
                if len(seqs) == 3:
                    break
        stream.close()
        assert seqs == [0, 1, 2]
