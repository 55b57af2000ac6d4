"""Membership needs an authenticated message: a liveliness token alone (unsigned, so anyone on
the network can declare one) makes no vehicle a member. Real Zenoh sessions on loopback."""

from __future__ import annotations

import asyncio
import json

import pytest
import zenoh

from tests.fusion.procs import endpoint
from tests.fusion.test_mesh import KEY, cfg, until
from uavfleet.core.grid import Cell
from uavfleet.core.ports import free_port
from uavfleet.fusion import codec
from uavfleet.fusion.codec import VehicleState
from uavfleet.fusion.mesh import Mesh

pytestmark = pytest.mark.zenoh


def _rogue(port: int) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint(port)]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


async def test_a_foreign_token_without_the_key_makes_no_member():
    port = free_port()
    a = await Mesh.open(cfg(0, port, listen=True))
    joined: list[int] = []
    a.on_member_joined(joined.append)
    rogue = await asyncio.to_thread(_rogue, port)
    pushes: list[str] = []
    sub = rogue.declare_subscriber(
        "uavfleet/m1/snapshot/**", lambda s: pushes.append(str(s.key_expr))
    )
    try:
        token = rogue.liveliness().declare_token("uavfleet/m1/alive/2")
        # a saw the token: it pushed its snapshot to the newcomer (that is how a real one hears)
        await until(lambda: "uavfleet/m1/snapshot/v0" in pushes)
        unsigned = codec.encode("m1", 2, 1, VehicleState(2, Cell(1, 1)))
        await asyncio.to_thread(rogue.put, "uavfleet/m1/state/2", unsigned)
        await until(lambda: a.counters.get("dropped_auth", 0) >= 1)
        assert 2 not in a.members and joined == []
        assert a.info()["vehicles"].get("2", {}).get("alive") in (None, False)
        # the key-holder's own message is what admits a vehicle: the same token now counts
        signed = codec.encode("m1", 2, 2, VehicleState(2, Cell(1, 1)), KEY)
        await asyncio.to_thread(rogue.put, "uavfleet/m1/state/2", signed)
        await until(lambda: 2 in a.members)
        assert joined == [2]
        token.undeclare()  # and liveliness still takes a member away
        await until(lambda: 2 not in a.members)
    finally:
        sub.undeclare()
        await asyncio.to_thread(rogue.close)
        await a.close()


async def test_a_replayed_message_does_not_bring_a_lost_vehicle_back():
    port = free_port()
    a = await Mesh.open(cfg(0, port, listen=True))
    b = await Mesh.open(cfg(1, port))
    rogue = await asyncio.to_thread(_rogue, port)
    try:
        await until(lambda: 1 in a.members)
        b.publish_state(VehicleState(1, Cell(2, 2)))
        await until(lambda: 1 in a.peers and a.peers[1].state.cell == Cell(2, 2))
        await b.close()
        await until(lambda: 1 not in a.members)
        token = rogue.liveliness().declare_token("uavfleet/m1/alive/1")
        # a correctly signed message of vehicle 1 from before its loss (sequence numbers are
        # microseconds since the epoch: 5 is long past), as a recorder on the network holds
        replay = codec.encode("m1", 1, 5, VehicleState(1, Cell(3, 3)), KEY)
        await asyncio.to_thread(rogue.put, "uavfleet/m1/state/1", replay)
        await until(lambda: a.peers[1].state.cell == Cell(3, 3))  # it was received and read
        assert 1 not in a.members
        token.undeclare()
    finally:
        await asyncio.to_thread(rogue.close)
        await b.close()
        await a.close()


async def test_a_foreign_token_cannot_hide_that_a_vehicle_vanished():
    # Zenoh keeps a key expression alive while any token on it is: the rogue's alive/1 masks
    # b's own going, so b is lost by its silence instead (and not while it still talks)
    port = free_port()
    quick = {"snapshot_period_s": 0.3}
    a = await Mesh.open(cfg(0, port, listen=True, **quick))
    b = await Mesh.open(cfg(1, port, **quick))
    rogue = await asyncio.to_thread(_rogue, port)
    lost: list[int] = []
    a.on_member_lost(lost.append)
    try:
        await until(lambda: 1 in a.members)
        token = rogue.liveliness().declare_token("uavfleet/m1/alive/1")
        await asyncio.sleep(a.config.silence_s + 0.5)
        assert 1 in a.members and lost == []  # b pushes its snapshot every 0.3 s
        await b.close()
        await until(lambda: 1 not in a.members, timeout_s=a.config.silence_s + 2)
        assert lost == [1]
        token.undeclare()
    finally:
        await asyncio.to_thread(rogue.close)
        await b.close()
        await a.close()


def test_a_new_token_or_daemon_says_so_once_and_a_gone_one_is_forgotten():
    from uavfleet.fusion.membership import Membership

    table = Membership("d1", 5.0, on_admit=lambda vid: None, on_lose=lambda vid: None)
    assert table.token(3, True) and not table.token(3, True)  # a repeated PUT is not new
    assert not table.token(3, False) and 3 not in table.tokens
    assert table.token(3, True)  # back after it went: new again
    assert table.daemon("dabc", True) and not table.daemon("dabc", True)
    assert not table.daemon("dabc", False) and table.daemons == set()
