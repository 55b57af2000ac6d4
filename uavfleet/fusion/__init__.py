"""The map mesh: fusion maps shared peer to peer over Eclipse Zenoh (see docs/zenoh.md).

``codec`` (wire format), ``keys`` (key space, mission key files), ``claims`` (claim table),
``config`` (how a node joins: the one :class:`MeshConfig`), ``session`` (asyncio bridge),
``mesh`` (the :class:`Mesh` node), ``daemon`` (router + store).
"""

from uavfleet.fusion.claims import ClaimTable
from uavfleet.fusion.codec import (
    SCHEMA_VERSION,
    Command,
    DecodeError,
    Kind,
    MissionError,
    VehicleState,
    decode,
    encode,
)
from uavfleet.fusion.config import MeshConfig, MeshError, SessionError
from uavfleet.fusion.keys import KeyFileError, MissionKeys, load_mission_key
from uavfleet.fusion.mesh import Mesh
from uavfleet.fusion.status import PeerInfo

__all__ = [
    "SCHEMA_VERSION",
    "ClaimTable",
    "Command",
    "DecodeError",
    "KeyFileError",
    "Kind",
    "Mesh",
    "MeshConfig",
    "MeshError",
    "MissionError",
    "MissionKeys",
    "PeerInfo",
    "SessionError",
    "VehicleState",
    "decode",
    "encode",
    "load_mission_key",
]
