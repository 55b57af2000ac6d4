"""Mesh nodes and daemons as separate OS processes over real Zenoh sessions on loopback.

The periodic snapshot push (the backstop) is set to 60 s here, so everything these tests see
comes from the event-driven paths: deltas relayed as they are published, the snapshot query of
a node that starts, and the snapshot push when a member (re)appears.

Topologies follow Zenoh 1.x routing: peers only talk to peers they are linked to (each listens,
gossip links them all); a router relays for its clients. So a chain is "vehicle (client) - daemon
(router) - vehicle (client)", as when each vehicle uses the daemon beside it.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.fusion.procs import Daemon, Node, Proc, endpoint
from uavfleet.core.fusion import FusionMap
from uavfleet.core.ports import free_port
from uavfleet.fusion.store import MapStore

pytestmark = pytest.mark.zenoh

MISSION = "loop"
SHAPE = (6, 9)
AGENTS = 3


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    started: list[Proc] = []
    yield started
    for p in reversed(started):
        p.close()


def node(procs: list[Proc], vid: int, *args: str) -> Node:
    n = Node(
        f"v{vid}",
        "--mission",
        MISSION,
        "--vid",
        str(vid),
        "--agents",
        str(AGENTS),
        "--rows",
        str(SHAPE[0]),
        "--cols",
        str(SHAPE[1]),
        "--lease-s",
        "2",
        *args,
    )
    procs.append(n)
    return n


def daemon(procs: list[Proc], port: int, store: Path, *args: str) -> Daemon:
    d = Daemon(
        "daemon",
        "--mission",
        MISSION,
        "--listen",
        endpoint(port),
        "--store",
        str(store),
        "--lease-s",
        "2",
        "--persist-period-s",
        "0.2",
        *args,
    )
    procs.append(d)
    return d


def expected(visits: dict[int, list[tuple[int, int]]]) -> FusionMap:
    fmap = FusionMap.empty(SHAPE, AGENTS)
    for vid, cells in visits.items():
        for cell in cells:
            fmap.visit(vid, cell)
    return fmap


def wait_converged(
    nodes: list[Node], want: FusionMap, tmp_path: Path, timeout_s: float = 10.0
) -> float:
    """Poll every node's dump until all equal ``want``; returns the seconds it took."""
    start = time.monotonic()
    deadline = start + timeout_s
    while True:
        maps = [n.dump(tmp_path / f"{n.name}.ufm") for n in nodes]
        if all(m.same_as(want) for m in maps):
            return time.monotonic() - start
        if time.monotonic() > deadline:
            counts = [int(m.explored.sum()) for m in maps]
            raise AssertionError(
                f"not converged: explored {counts}, want {int(want.explored.sum())}"
            )
        time.sleep(0.05)


VISITS = {
    0: [(0, 0), (0, 1), (1, 1)],
    1: [(5, 8), (4, 8), (1, 1)],  # (1, 1) visited by two vehicles: both counters kept
    2: [(3, 3), (3, 4), (0, 0), (0, 0)],
}


def wait_members(nodes: dict[int, Node], timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        seen = {vid: n.members() for vid, n in nodes.items()}
        if all(seen[vid] == set(nodes) - {vid} for vid in nodes):
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"membership incomplete: {seen}")
        time.sleep(0.05)


def test_three_processes_converge(procs, tmp_path):
    """Three peers; B and C connect only to A and find each other by gossip."""
    pa, pb, pc = free_port(), free_port(), free_port()
    a = node(procs, 0, "--listen", endpoint(pa))
    b = node(procs, 1, "--listen", endpoint(pb), "--connect", endpoint(pa))
    c = node(procs, 2, "--listen", endpoint(pc), "--connect", endpoint(pa))
    wait_members({0: a, 1: b, 2: c})
    for n, vid in ((a, 0), (b, 1), (c, 2)):
        n.visit(*VISITS[vid])
    wait_converged([a, b, c], expected(VISITS), tmp_path)


def test_chain_through_a_router_daemon(procs, tmp_path):
    """A and C listen nowhere and are clients of B (the router daemon): every byte between
    them, liveliness included, hops through B."""
    port = free_port()
    b = daemon(procs, port, tmp_path / "store")
    a = node(procs, 0, "--mode", "client", "--connect", endpoint(port))
    c = node(procs, 2, "--mode", "client", "--connect", endpoint(port))
    wait_members({0: a, 2: c})
    a.visit(*VISITS[0])
    c.visit(*VISITS[2])
    wait_converged([a, c], expected({0: VISITS[0], 2: VISITS[2]}), tmp_path)
    # The daemon holds the fused map too and persists it.
    b.terminate()
    stored = MapStore(tmp_path / "store", MISSION).load()
    assert stored is not None
    assert stored.same_as(expected({0: VISITS[0], 2: VISITS[2]}))


def test_killed_peer_restarts_and_catches_up(procs, tmp_path):
    port = free_port()
    a = node(procs, 0, "--listen", endpoint(port))
    b = node(procs, 1, "--connect", endpoint(port))
    wait_members({0: a, 1: b})
    b.visit((5, 8), (5, 7))
    a.visit((0, 0))
    wait_converged([a, b], expected({0: [(0, 0)], 1: [(5, 8), (5, 7)]}), tmp_path)
    b.kill()  # SIGKILL: no goodbye, its map copy is gone
    a.visit((0, 1), (0, 2))
    b2 = node(procs, 1, "--connect", endpoint(port))
    # B's own past visits come back to it from A's snapshot, and A's new ones with them.
    want = expected({0: [(0, 0), (0, 1), (0, 2)], 1: [(5, 8), (5, 7)]})
    wait_converged([a, b2], want, tmp_path)
    b2.visit((5, 6))
    want.visit(1, (5, 6))
    wait_converged([a, b2], want, tmp_path)
    assert int(FusionMap.decode((tmp_path / "v1.ufm").read_bytes()).visits[1, 5, 8]) == 1


@pytest.mark.slow
def test_partition_of_ten_seconds_heals(procs, tmp_path):
    """A - R - C, R a router daemon: R is killed (SIGKILL), A and C go on visiting for 10 s
    without a path between them, R restarts on the same port (from its store) and both copies
    converge as soon as the links are back."""
    port = free_port()
    store = tmp_path / "store"
    r = daemon(procs, port, store)
    a = node(procs, 0, "--mode", "client", "--connect", endpoint(port))
    c = node(procs, 2, "--mode", "client", "--connect", endpoint(port))
    wait_members({0: a, 2: c})
    a.visit((0, 0))
    c.visit((5, 8))
    before = expected({0: [(0, 0)], 2: [(5, 8)]})
    wait_converged([a, c], before, tmp_path)

    r.kill()
    cut = time.monotonic()
    a_cells, c_cells = [(0, 0)], [(5, 8)]
    k = 1
    while time.monotonic() - cut < 10.0:
        a_cells.append((k % SHAPE[0], (k // SHAPE[0]) % 4))
        c_cells.append((k % SHAPE[0], 5 + (k // SHAPE[0]) % 4))
        a.visit(a_cells[-1])
        c.visit(c_cells[-1])
        k += 1
        time.sleep(0.5)
    # Nothing crossed the partition, and each side saw the other go.
    a_map = a.dump(tmp_path / "a.ufm")
    assert a_map.visits[2].sum() == 1
    assert not np.array_equal(a_map.explored, c.dump(tmp_path / "c.ufm").explored)
    assert a.members() == set() and c.members() == set()

    r2 = daemon(procs, port, store)
    healed = wait_converged([a, c], expected({0: a_cells, 2: c_cells}), tmp_path, timeout_s=10)
    print(f"partition healed: converged {healed * 1000:.0f} ms after the router was back")
    assert healed < 3.0  # the figure is 1 s; benchmarks/mesh.py measures it precisely
    del r2


def test_each_vehicle_with_its_own_daemon(procs, tmp_path):
    """vehicle A (client) - daemon 1 (router) = daemon 2 (router) - vehicle C (client): the
    deployment where every vehicle talks only to the daemon beside it."""
    p1, p2 = free_port(), free_port()
    daemon(procs, p1, tmp_path / "s1")
    daemon(procs, p2, tmp_path / "s2", "--connect", endpoint(p1))
    a = node(procs, 0, "--mode", "client", "--connect", endpoint(p1))
    c = node(procs, 2, "--mode", "client", "--connect", endpoint(p2))
    wait_members({0: a, 2: c})
    assert a.claim((2, 2), priority=3)
    a.visit(*VISITS[0])
    c.visit(*VISITS[2])
    wait_converged([a, c], expected({0: VISITS[0], 2: VISITS[2]}), tmp_path)
    assert not c.claim((2, 2), priority=3)  # A's claim crossed both routers and wins (0 < 2)


def test_a_frozen_vehicle_is_dropped_after_its_lease(procs, tmp_path):
    """SIGSTOP keeps B's TCP link open but silent: A declares it gone only when the 1 s lease
    runs out, and B's claim lapses with it."""
    port = free_port()
    a = node(procs, 0, "--listen", endpoint(port), "--lease-s", "1")
    b = node(procs, 1, "--connect", endpoint(port), "--lease-s", "1")
    wait_members({0: a, 1: b})
    assert b.claim((3, 3))
    deadline = time.monotonic() + 5
    while a.info()["vehicles"]["1"]["claim"] != [3, 3]:
        assert time.monotonic() < deadline, "claim did not arrive"
        time.sleep(0.02)
    assert not a.claim((3, 3), priority=1)
    b.p.send_signal(signal.SIGSTOP)
    try:
        deadline = time.monotonic() + 10
        while 1 in a.members():
            assert time.monotonic() < deadline, "frozen vehicle never declared gone"
            time.sleep(0.05)
        assert a.claim((3, 3), priority=1)  # the lapsed claim no longer blocks it
    finally:
        b.p.send_signal(signal.SIGCONT)
