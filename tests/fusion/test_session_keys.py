"""Session configuration, the key space and mission key files (no network)."""

from __future__ import annotations

import json

import pytest

from uavfleet.fusion.config import MeshConfig, SessionError
from uavfleet.fusion.keys import KeyFileError, MissionKeys, load_mission_key
from uavfleet.fusion.session import build_config


def get(config, key):
    return json.loads(config.get_json(key))


def test_config_has_explicit_endpoints_no_multicast_and_the_lease():
    s = MeshConfig(
        "m",
        None,
        mode="router",
        listen=("tcp/127.0.0.1:7000",),
        connect=("tcp/127.0.0.1:7001",),
        lease_s=1.5,
    )
    c = build_config(s)
    assert get(c, "mode") == "router"
    assert get(c, "listen/endpoints") == ["tcp/127.0.0.1:7000"]
    assert get(c, "connect/endpoints") == ["tcp/127.0.0.1:7001"]
    assert get(c, "scouting/multicast/enabled") is False
    assert get(c, "transport/link/tx/lease") == 1500
    assert get(
        build_config(MeshConfig("m", None, multicast_scouting=True)), "scouting/multicast/enabled"
    )
    assert get(build_config(MeshConfig("m", None)), "listen/endpoints") == []


def test_config_file_is_passed_through(tmp_path):
    path = tmp_path / "zenoh.json5"
    path.write_text(
        "{ // a user's file, e.g. with TLS endpoints\n"
        '  listen: { endpoints: ["tcp/127.0.0.1:7100"] },\n'
        "  transport: { link: { tx: { batch_size: 4096 } } },\n}"
    )
    c = build_config(MeshConfig("m", None, zenoh_config_file=str(path), lease_s=2))
    assert get(c, "listen/endpoints") == ["tcp/127.0.0.1:7100"]  # not overridden: none given
    assert get(c, "transport/link/tx/batch_size") == 4096
    assert get(c, "transport/link/tx/lease") == 2000
    c2 = build_config(
        MeshConfig("m", None, zenoh_config_file=str(path), listen=("tcp/127.0.0.1:7200",))
    )
    assert get(c2, "listen/endpoints") == ["tcp/127.0.0.1:7200"]


def test_bad_settings_and_files_are_clear_errors(tmp_path):
    with pytest.raises(SessionError, match="mode"):
        MeshConfig("m", None, mode="satellite")
    with pytest.raises(SessionError, match="protocol"):
        MeshConfig("m", None, connect=("127.0.0.1:7447",))
    with pytest.raises(SessionError, match="does not exist"):
        build_config(MeshConfig("m", None, zenoh_config_file=str(tmp_path / "missing.json5")))
    bad = tmp_path / "bad.json5"
    bad.write_text("{ not json5")
    with pytest.raises(SessionError, match=r"bad\.json5"):
        build_config(MeshConfig("m", None, zenoh_config_file=str(bad)))


def test_key_space():
    k = MissionKeys("field-3")
    assert k.delta(2) == "uavfleet/field-3/delta/2"
    assert k.snapshot() == "uavfleet/field-3/snapshot/**"
    assert k.alive() == "uavfleet/field-3/alive/*"
    assert k.vehicle_of("uavfleet/field-3/state/12") == 12
    assert k.vehicle_of("uavfleet/field-3/state/x") is None


def test_mission_key_files(tmp_path):
    hexfile = tmp_path / "k.hex"
    hexfile.write_text("00" * 31 + "ff\n")
    assert load_mission_key(hexfile) == bytes(31) + b"\xff"
    raw = tmp_path / "k.bin"
    raw.write_bytes(b"a raw passphrase of some length")
    assert load_mission_key(raw) == b"a raw passphrase of some length"
    short = tmp_path / "short"
    short.write_text("abc")
    with pytest.raises(KeyFileError, match="at least 16"):
        load_mission_key(short)
    with pytest.raises(KeyFileError, match="cannot read"):
        load_mission_key(tmp_path / "nope")
