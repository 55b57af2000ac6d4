"""Mesh nodes over mutual TLS on loopback: certificates made for the test by a throw-away fleet
CA, passed to Zenoh through ``zenoh_config_file`` exactly as docs/zenoh.md tells a fleet to."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from tests.fusion.test_mesh import cfg, until
from tests.fusion.tls_certs import FleetCA, zenoh_tls_config
from uavfleet.core.ports import free_port
from uavfleet.fusion.config import MeshConfig
from uavfleet.fusion.mesh import Mesh

pytestmark = pytest.mark.zenoh


def tls_node(vid: int, port: int, config: Path, *, listen: bool = False) -> MeshConfig:
    return cfg(vid, port, listen=listen, scheme="tls", zenoh_config_file=str(config))


def node_config(tmp_path: Path, ca: FleetCA, vehicle: str, trusted: FleetCA | None = None) -> Path:
    cert, key = ca.issue(vehicle)
    root = (trusted or ca).pem
    return zenoh_tls_config(tmp_path / f"{vehicle}.json5", root, cert, key)


async def test_vehicles_with_fleet_certificates_share_maps_over_tls(tmp_path):
    fleet = FleetCA(tmp_path, "fleet")
    port = free_port()
    a = await Mesh.open(tls_node(0, port, node_config(tmp_path, fleet, "uav-0"), listen=True))
    b = await Mesh.open(tls_node(1, port, node_config(tmp_path, fleet, "uav-1")))
    try:
        await until(lambda: 1 in a.members and 0 in b.members)
        assert b.record_visit((2, 3))
        await until(lambda: int(a.fusion.visits[1, 2, 3]) == 1)
        assert a.record_visit((4, 7))
        await until(lambda: bool(b.fusion.explored[4, 7]))
    finally:
        await b.close()
        await a.close()


async def test_a_node_whose_certificate_the_fleet_ca_did_not_sign_stays_out(tmp_path):
    """The rogue trusts the fleet's CA (it can check the listener) and holds the mission key,
    but its own certificate comes from another CA: mutual TLS refuses the link, so neither its
    membership nor its map reaches the fleet, while a genuine vehicle joins the same listener."""
    fleet, rogue_ca = FleetCA(tmp_path, "fleet"), FleetCA(tmp_path, "rogue")
    port = free_port()
    a = await Mesh.open(tls_node(0, port, node_config(tmp_path, fleet, "uav-0"), listen=True))
    rogue = await Mesh.open(tls_node(2, port, node_config(tmp_path, rogue_ca, "uav-2", fleet)))
    try:
        assert rogue.record_visit((1, 1))
        await asyncio.sleep(2.0)  # the rogue retries its connect every 0.25 s meanwhile
        assert 2 not in a.members and 0 not in rogue.members
        assert not a.fusion.explored[1, 1]
        b = await Mesh.open(tls_node(1, port, node_config(tmp_path, fleet, "uav-1")))
        try:
            await until(lambda: 1 in a.members)
            assert 2 not in a.members
        finally:
            await b.close()
    finally:
        await rogue.close()
        await a.close()
