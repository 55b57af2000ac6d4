"""The namespace fleet's plan (topologies, links, addresses) and its refusals; no namespaces."""

from __future__ import annotations

import json

import pytest

from uavfleet.cli import main
from uavfleet.demo import netns
from uavfleet.demo.netns import NetnsError, Network, Topology


def test_a_chain_puts_vehicles_behind_two_linked_relays():
    net = Network(Topology.named("chain", 4), 4, prefix="ufT")
    assert net.relays == ["ufTr0", "ufTr1"] and net.vehicles == [f"ufTv{i}" for i in range(4)]
    assert net.link_names() == ["r0-r1", "v0", "v1", "v2", "v3"]
    assert net.relay_uplinks(0) == [] and net.relay_uplinks(1) == ["tcp/10.213.0.1:7447"]
    # vehicle 1 sits behind relay 1 on link 2; its daemon connects to the relay end
    assert net.link("v1").a == "ufTr1" and net.vehicle_uplink(1) == "tcp/10.213.2.1:7447"
    assert net.link("v1").addr("ufTv1") == "10.213.2.2"
    assert all(len(x.dev(x.b)) <= 15 for x in net.links)
    with pytest.raises(NetnsError, match="no link 'r1-r2'"):
        net.link("r1-r2")


def test_a_topology_file_is_checked(tmp_path):
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"relays": 3, "vehicles": [0, 2, 2], "links": [[0, 1], [1, 2]]}))
    topo = Topology.named(str(path), 3)
    assert topo.attach == (0, 2, 2) and topo.relay_links == ((0, 1), (1, 2))
    with pytest.raises(NetnsError, match="places 3 vehicles, not 4"):
        Topology.named(str(path), 4)
    path.write_text(json.dumps({"relays": 1, "vehicles": [0, 1]}))
    with pytest.raises(NetnsError, match=r"outside 0\.\.0"):
        Topology.named(str(path), 2)
    with pytest.raises(NetnsError, match="chain, star or a JSON file"):
        Topology.named("ring", 2)


def test_without_root_the_demo_refuses_in_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(netns.os, "geteuid", lambda: 1000)
    out = tmp_path / "out"
    argv = ["demo", "--uavs", "2", "--isolate", "netns", "--policy", "baseline:greedy"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: --isolate netns needs root (it creates network namespaces)"
    assert not out.exists()


def test_a_cut_needs_namespaces(tmp_path, capsys):
    argv = ["demo", "--uavs", "2", "--faults", "cut:r0-r1@5+5", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "cut: faults need --isolate netns" in capsys.readouterr().err
