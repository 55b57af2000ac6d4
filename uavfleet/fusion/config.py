"""How one node joins the mesh of one mission: the one config that the mesh, its Zenoh session,
the map-sharing daemon and the onboard agent all take (each field listed once, here)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from uavfleet.core.errors import UavfleetError
from uavfleet.fusion import codec

#: Zenoh modes a node can take.
MODES = ("peer", "router", "client")


class SessionError(UavfleetError):
    """The Zenoh session could not be configured or opened."""


class MeshError(UavfleetError):
    """A mesh used or configured the wrong way."""


@dataclass(frozen=True, slots=True)
class MeshConfig:
    """How one node joins the mesh of one mission (a vehicle, the daemon, or a tool)."""

    mission: str
    """Mission name; the key space is ``uavfleet/<mission>/``."""
    vehicle_id: int | None
    """This vehicle's id (its row of the visit counters); None for a daemon or tool."""
    num_agents: int | None = None
    """Vehicles in the mission (rows of the visit counters); None: learn it from the mesh."""
    shape: tuple[int, int] | None = None
    """Grid (rows, cols); None: learn it from the mesh (observers only)."""
    listen: Sequence[str] = ()
    """Zenoh endpoints to listen on, e.g. ``tcp/127.0.0.1:7447``; none: a client-like peer."""
    connect: Sequence[str] = ()
    """Zenoh endpoints to connect to (a local daemon, or other vehicles); retried in the
    background until they answer."""
    key: bytes | None = field(default=None, repr=False)
    """Mission key: messages are signed, and unsigned or wrongly signed ones rejected."""
    lease_s: float = 3.0
    """Zenoh link lease: a silent (frozen, out-of-range) node is declared gone after this long
    (set it fleet-wide)."""
    mode: str = "peer"
    """Zenoh mode: peer, router (the daemon) or client."""
    zenoh_config_file: str | None = None
    """A Zenoh JSON5 config file, loaded first and passed through untouched (TLS endpoints, ACLs);
    the explicit settings here are applied on top only where given."""
    multicast_scouting: bool = False
    """Find other nodes by UDP multicast instead of explicit endpoints only."""
    snapshot_period_s: float = 2.0
    """Push the full map this often as a backstop (it is also pushed whenever a member joins)."""
    query_timeout_s: float = 1.0
    """How long the snapshot query on start waits for replies."""
    connect_timeout_s: float | None = None
    """Fail the open if nothing answers on ``connect`` this fast; None: peers and routers open at
    once and keep trying in the background, a client (which needs its router up) gives up after
    10 s."""
    connect_retry_s: float = 0.25
    """Longest pause between retries of a lost connect endpoint (bounds partition healing)."""

    def __post_init__(self) -> None:
        codec.check_mission(self.mission)
        object.__setattr__(self, "listen", tuple(self.listen))
        object.__setattr__(self, "connect", tuple(self.connect))
        self._check_session()
        if self.vehicle_id is not None:
            if self.num_agents is None or self.shape is None:
                raise MeshError("a vehicle node needs num_agents and shape")
            if not 0 <= self.vehicle_id < self.num_agents:
                raise MeshError(f"vehicle id {self.vehicle_id} not in 0..{self.num_agents - 1}")
        if self.num_agents is not None and not 1 <= self.num_agents <= 255:
            raise MeshError(f"num_agents {self.num_agents} not in 1..255")
        if self.shape is not None and not all(0 < n < codec.NO_CELL for n in self.shape):
            raise MeshError(f"grid shape {self.shape} out of range")
        if self.key is not None and len(self.key) < 16:
            raise MeshError("a mission key needs at least 16 bytes")
        if not self.snapshot_period_s > 0:
            raise MeshError("snapshot_period_s must be positive")

    @property
    def silence_s(self) -> float:
        """A member that sends nothing this long is lost: three missed snapshot pushes plus
        the link lease (like the lease, set ``snapshot_period_s`` fleet-wide)."""
        return 3 * self.snapshot_period_s + self.lease_s

    def _check_session(self) -> None:
        """What the Zenoh session needs (a SessionError, as the session raises when opening)."""
        if self.mode not in MODES:
            raise SessionError(f"zenoh mode {self.mode!r} is not one of {', '.join(MODES)}")
        if not self.lease_s > 0:
            raise SessionError(f"lease must be positive, got {self.lease_s} s")
        for endpoint in (*self.listen, *self.connect):
            if "/" not in endpoint:
                raise SessionError(
                    f"zenoh endpoint {endpoint!r} needs a protocol, e.g. tcp/127.0.0.1:7447"
                )
