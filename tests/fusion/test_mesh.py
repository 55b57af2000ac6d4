"""Mesh nodes on real Zenoh sessions over loopback, in one process (the event loop is shared;
the sessions and their threads are not)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable

import numpy as np
import pytest
import zenoh

from tests.fusion.procs import endpoint
from uavfleet.core.fusion import FusionMap
from uavfleet.core.grid import Cell
from uavfleet.core.ports import free_port
from uavfleet.fusion import codec
from uavfleet.fusion.codec import Claim, Delta, VehicleState, delta_cells
from uavfleet.fusion.config import MeshConfig, MeshError
from uavfleet.fusion.mesh import Mesh

pytestmark = pytest.mark.zenoh

KEY = bytes(range(100, 132))
SHAPE = (5, 8)


def cfg(vid, port, *, listen=False, key=KEY, mission="m1", scheme="tcp", **kw) -> MeshConfig:
    ep = [endpoint(port).replace("tcp/", f"{scheme}/", 1)]
    return MeshConfig(
        mission,
        vid,
        3,
        SHAPE,
        listen=ep if listen else [],
        connect=[] if listen else ep,
        key=key,
        lease_s=2.0,
        **kw,
    )


async def until(pred: Callable[[], bool], timeout_s: float = 5.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not pred():  # noqa: ASYNC110 (polls state that Zenoh deliveries change)
            await asyncio.sleep(0.01)


async def pair(port: int, **kw) -> tuple[Mesh, Mesh]:
    a = await Mesh.open(cfg(0, port, listen=True, **kw))
    b = await Mesh.open(cfg(1, port, **kw))
    await until(lambda: 1 in a.members and 0 in b.members)
    return a, b


async def test_visits_state_claims_and_commands_cross(tmp_path):
    a, b = await pair(free_port())
    try:
        assert a.record_visit((1, 2)) is True
        assert a.record_visit((1, 2)) is False
        await until(lambda: int(b.fusion.visits[0, 1, 2]) == 2)
        assert b.fusion.explored.sum() == 1

        a.publish_state(VehicleState(0, Cell(1, 2), Cell(1, 3), 1, "GUIDED", 80.0, 0))
        await until(lambda: 0 in b.peers)
        assert b.peers[0].state.target == Cell(1, 3) and b.peers[0].alive

        assert a.claim((1, 3), priority=1)
        await until(lambda: b.claim_of(0) == Cell(1, 3))
        assert b.claimed_by_others() == {Cell(1, 3)}
        assert not b.claim((1, 3), priority=1)  # (1, 0) beats (1, 1)
        assert b.claim((1, 3), priority=0)  # a shorter path wins it
        await until(lambda: a.claim_of(1) == Cell(1, 3))
        assert a.claimed_by_others() == {Cell(1, 3)}

        assert not b.return_requested
        a.request_return()
        await until(lambda: b.return_requested)

        # sensed obstacles travel signed in a delta and are ORed into the other's map
        assert a.record_obstacles([(0, 5), (4, 7)]) == 2
        assert a.record_obstacles([(0, 5)]) == 0
        await until(lambda: bool(b.fusion.obstacles[4, 7]))
        assert b.fusion.obstacles.sum() == 2 and a.fusion.same_as(b.fusion)
    finally:
        await b.close()
        await a.close()


async def test_member_loss_lapses_its_claim_and_calls_back():
    a, b = await pair(free_port())
    lost: list[int] = []
    a.on_member_lost(lost.append)
    try:
        assert b.claim((4, 4))
        await until(lambda: a.claimed_by_others() == {Cell(4, 4)})
        await b.close()
        await until(lambda: lost == [1])
        assert a.claimed_by_others() == set()
        assert a.claim((4, 4))
        assert 1 not in a.members
    finally:
        await b.close()
        await a.close()


async def test_late_joiner_gets_the_map_from_a_snapshot_query():
    port = free_port()
    a = await Mesh.open(cfg(0, port, listen=True))
    try:
        a.record_visits([(0, 0), (4, 7)])
        b = await Mesh.open(cfg(1, port))
        try:
            # Merged during open (the query), before any push could have arrived.
            assert b.fusion.same_as(a.fusion)
        finally:
            await b.close()
    finally:
        await a.close()


async def test_an_observer_learns_the_grid_from_the_mesh():
    port = free_port()
    obs = await Mesh.open(MeshConfig("m1", None, listen=[endpoint(port)], key=KEY))
    assert not obs.has_map
    with pytest.raises(MeshError):
        obs.fusion  # noqa: B018
    with pytest.raises(MeshError):
        obs.record_visit((0, 0))
    a = await Mesh.open(cfg(0, port))
    try:
        await until(lambda: 0 in obs.members)
        a.record_visit((3, 3))
        await until(lambda: obs.has_map and bool(obs.fusion.explored[3, 3]))
        assert obs.fusion.shape == SHAPE and obs.fusion.num_agents == 3
    finally:
        await obs.close()
        await a.close()


async def test_foreign_malformed_and_wrongly_signed_messages_change_nothing():
    """A rogue session on the same network, publishing on the real key space."""
    port = free_port()
    a = await Mesh.open(cfg(0, port, listen=True))
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint(port)]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    rogue = await asyncio.to_thread(zenoh.open, conf)
    try:
        a.record_visit((0, 0))
        before = a.fusion.copy()
        counters_before = dict(a.counters)
        poison = FusionMap.empty(SHAPE, 3)
        poison.explored[:] = True
        poison.visits[:] = 999
        delta = Delta(SHAPE, 3, delta_cells([(2, 2, 50)]))
        bad = [
            ("delta/1", codec.encode("other", 1, 1, delta, KEY)),  # foreign mission
            ("delta/1", codec.encode("m1", 1, 1, delta, b"w" * 32)),  # wrong key
            ("delta/1", codec.encode("m1", 1, 1, delta)),  # unsigned
            ("snapshot/x", codec.encode("m1", 1, 1, poison, b"w" * 32)),
            ("snapshot/x", codec.encode("m1", 1, 1, poison)),
            ("claim/1", codec.encode("m1", 1, 1, Claim(Cell(1, 1)), b"w" * 32)),
            ("delta/1", b"\xff" * 40),  # garbage
            ("delta/1", codec.encode("m1", 1, 1, delta, KEY)[:-3]),  # truncated
            ("state/1", b""),
            ("delta/2", codec.encode("m1", 1, 1, delta, KEY)),  # vehicle 1 on vehicle 2's key
            ("delta/0", codec.encode("m1", 0, 1, delta, KEY)),  # forging this vehicle's own id
        ]
        rng = np.random.default_rng(7)
        bad += [("state/1", rng.bytes(int(rng.integers(1, 80)))) for _ in range(30)]
        for suffix, payload in bad:
            await asyncio.to_thread(rogue.put, f"uavfleet/m1/{suffix}", payload)
        await until(lambda: a.counters["dropped"] - counters_before["dropped"] == len(bad))
        assert a.fusion.same_as(before)
        assert a.claimed_by_others() == set()
        assert a.counters["dropped_mission"] >= 1 and a.counters["dropped_auth"] >= 5
        assert a.counters["dropped_key"] == 1 and a.counters["dropped_self"] == 1
        assert a.counters.get("dropped_error", 0) == 0
        # A correctly signed message still gets in: the node is alive and listening.
        await asyncio.to_thread(
            rogue.put, "uavfleet/m1/delta/1", codec.encode("m1", 1, 1, delta, KEY)
        )
        await until(lambda: bool(a.fusion.explored[2, 2]))
    finally:
        await asyncio.to_thread(rogue.close)
        await a.close()


async def test_nodes_with_different_keys_do_not_merge():
    port = free_port()
    a = await Mesh.open(cfg(0, port, listen=True))
    b = await Mesh.open(cfg(1, port, key=b"another key of 32 bytes........."))
    try:
        await until(lambda: a.counters.get("dropped_auth", 0) >= 1)  # b's snapshot push
        b.record_visit((2, 2))
        await until(lambda: a.counters.get("dropped_auth", 0) >= 2)
        assert not a.fusion.explored.any()
        # its liveliness token is there, but nothing it sent passed the MAC: not a member
        assert 1 not in a.members and 0 not in b.members
    finally:
        await b.close()
        await a.close()


def test_config_is_checked():
    with pytest.raises(MeshError):
        MeshConfig("m", 3, 3, SHAPE)
    with pytest.raises(MeshError):
        MeshConfig("m", 0, None, SHAPE)
    with pytest.raises(MeshError):
        MeshConfig("m", 0, 3, SHAPE, key=b"short")
    with pytest.raises(codec.MissionError):
        MeshConfig("bad/mission", 0, 3, SHAPE)


def test_the_daemon_takes_the_same_config_as_a_router_observer(tmp_path):
    from uavfleet.fusion.daemon import DaemonConfig

    router = MeshConfig("m", None, mode="router", listen=["tcp/127.0.0.1:7447"])
    assert DaemonConfig(router, tmp_path).mesh is router
    with pytest.raises(MeshError, match="router"):
        DaemonConfig(MeshConfig("m", None), tmp_path)  # a peer
    with pytest.raises(MeshError, match="vehicle id"):
        DaemonConfig(MeshConfig("m", 0, 3, SHAPE, mode="router"), tmp_path)


async def test_query_info_returns_each_nodes_view_and_drops_a_wrong_key():
    port = free_port()
    a, b = await pair(port)
    stranger = await Mesh.open(cfg(2, port, key=bytes(range(32))))
    try:
        b.publish_state(VehicleState(1, Cell(2, 2), None, 1, "GUIDED", 70.0, 0))
        await until(lambda: 1 in a.peers and a.counters["dropped"] > 0)  # the stranger is heard
        before = a.counters["dropped_auth"]
        infos = await a.query_info(1.0)
        assert [i["node"] for i in infos] == ["v1"]  # not a's own, not the stranger's
        assert infos[0]["vehicle_id"] == 1 and "0" in infos[0]["vehicles"]  # b sees a
        assert a.counters["dropped_auth"] > before  # the stranger's reply, counted
    finally:
        await stranger.close()
        await b.close()
        await a.close()
