"""Vehicles as separate hosts: each in its own network namespace, reaching the others only through
a chain of two relay routers; one relay link cut mid-mission and restored, one vehicle crashed.

Runs only as root where ``ip netns`` works (CI runs as root); the namespaces carry a unique
prefix and are removed by the fleet's stop, on failure too (checked at the end).
"""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

from tests.e2e.conftest import write_field
from uavfleet.demo.config import DemoConfig
from uavfleet.demo.faults import parse_faults
from uavfleet.demo.mission import run_demo
from uavfleet.fusion.store import MapStore
from uavfleet.onboard.flightlog import read_flight_log


def _namespaces_work() -> bool:
    if os.geteuid() != 0 or shutil.which("ip") is None:
        return False
    probe = f"ufprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True).returncode == 0
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return made


pytestmark = [
    pytest.mark.netns,
    pytest.mark.e2e,
    pytest.mark.zenoh,
    pytest.mark.slow,
    pytest.mark.skipif(not _namespaces_work(), reason="needs root and network namespaces"),
]
SCALE = 20.0
UAVS = 6
CUT_WALL_S = 12.0  # 240 vehicle-s: long enough for the two sides to fly apart


@pytest.fixture
def field_40x40(tmp_path):
    return write_field(tmp_path / "field-40x40.json", 40, 40, 4)


def _stored_map(out, name, mission):
    fmap = MapStore(out / "mesh" / name, mission).load()
    assert fmap is not None, f"{name} stored no map"
    return fmap


@pytest.mark.timeout(600)
def test_six_hosts_across_a_two_relay_chain_survive_a_cut_and_a_crash(field_40x40, tmp_path):
    out = tmp_path / "out"
    crashed = 5
    faults = f"crash:{crashed}@60,cut:r0-r1@90+{CUT_WALL_S * SCALE:g}"
    cfg = DemoConfig(
        uavs=UAVS,
        area=field_40x40,
        policy="baseline:greedy",
        faults=parse_faults([faults], UAVS),
        time_scale=SCALE,
        out=out,
        timeout_s=420.0,
        progress=False,
        isolate="netns",
        topology="chain",
        # The test is about the network, not the battery: at the default drain a mission slowed
        # by a loaded machine (the agents think slower while the mocks' clocks run on) ran the
        # batteries down before the area was done.
        extra_vehicle_args=["--battery-drain-per-s", "0.01"],
    )
    summary = run_demo(cfg)
    net = summary["network"]
    # the fleet's namespaces are gone, whatever happened
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert net["prefix"] not in listed

    survivors = [i for i in range(UAVS) if i != crashed]
    assert summary["crashed"] == [crashed]
    assert summary["agent_failures"] == {}
    assert summary["coverage"] == 1.0, summary["coverage"]
    assert summary["returned"] == survivors
    assert all(summary["vehicles"][str(i)]["landed_at_base"] for i in survivors)
    (cut,) = net["cuts"]
    assert cut["link"] == "r0-r1" and cut["up_s"] - cut["down_s"] >= CUT_WALL_S - 1.0

    # every survivor's final map is the same map, and it is the whole area
    mission = summary["mission"]
    maps = {i: _stored_map(out, f"uav_{i}", mission) for i in survivors}
    first = maps[survivors[0]]
    assert first.explored.all()
    for i, fmap in maps.items():
        assert np.array_equal(fmap.explored, first.explored), i
        assert np.array_equal(fmap.visits, first.visits), i
        assert np.array_equal(fmap.obstacles, first.obstacles), i

    # No map message crossed a namespace except through a router, by what the relays saw:
    # no namespace forwards IP, every vehicle host has loopback and one link (to its relay),
    # that link carried the vehicle's traffic, the relay-to-relay link carried traffic both
    # ways, and relay r0's own map holds the cells that only r1's vehicles flew (and back).
    assert not any(net["forwarding"].values()), net["forwarding"]
    counters = net["counters"]
    links = {x["name"]: x for x in net["links"]}
    for i, ns in enumerate(net["vehicles"]):
        link = links[f"v{i}"]
        assert set(counters[ns]) == {"lo", link["dev_b"]}, counters[ns]
        assert link["a"] == net["relays"][net["attach"][i]]
        at_relay = counters[link["a"]][link["dev_a"]]
        assert at_relay["rx_bytes"] > 0 and at_relay["tx_bytes"] > 0
    trunk = links["r0-r1"]
    r0_side = counters[trunk["a"]][trunk["dev_a"]]
    assert r0_side["rx_bytes"] > 10_000 and r0_side["tx_bytes"] > 10_000
    relay_maps = [_stored_map(out, f"relay_{j}", mission) for j in range(2)]
    for j, relay in enumerate(relay_maps):
        other = [i for i in range(UAVS) if net["attach"][i] != j]
        flown = set()
        for i in other:
            log = read_flight_log(out / "logs" / f"uav_{i}.jsonl")
            flown |= {tuple(e["cell"]) for e in log if e.get("event") == "visit"}
        assert flown, f"no visits logged by the vehicles behind relay {1 - j}"
        assert all(relay.explored[r, c] for r, c in flown), f"relay {j} missed the far side"
        assert np.array_equal(relay.explored, first.explored)
