"""The map mesh: one node's fused map, kept in step with every other node over Zenoh.

A vehicle node (``vehicle_id`` set) records its own visits, publishes deltas, state and claims,
and holds a liveliness token. An observer node (``vehicle_id=None``: the map-sharing daemon,
``mesh status``) only listens, merges and serves snapshots. Every node:

* merges deltas and snapshots into its :class:`~uavfleet.core.fusion.FusionMap` (OR / max: a
  CRDT, so duplicates, reordering and replays are harmless);
* answers ``snapshot/**`` queries, queries them itself on start (late joiners), and pushes its
  snapshot whenever a member (re)appears and every ``snapshot_period_s`` (anti-entropy: what was
  published during a partition reaches the other side as soon as the link is back);
* drops anything that does not decode for its mission and key, with a counter and a
  rate-limited log line.

All state is changed on the event-loop thread only (see :mod:`uavfleet.fusion.session`).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from uavfleet.core.fusion import FusionMap
from uavfleet.core.grid import Cell
from uavfleet.core.opening import Opening
from uavfleet.fusion import codec
from uavfleet.fusion.claims import ClaimTable
from uavfleet.fusion.codec import (
    Claim,
    Command,
    CommandMsg,
    Delta,
    Message,
    VehicleState,
)
from uavfleet.fusion.config import MeshConfig, MeshError
from uavfleet.fusion.intake import Intake
from uavfleet.fusion.keys import MissionKeys
from uavfleet.fusion.membership import Membership
from uavfleet.fusion.outbox import Outbox
from uavfleet.fusion.query import query_bodies
from uavfleet.fusion.replica import MapReplica
from uavfleet.fusion.session import AsyncSession
from uavfleet.fusion.status import PeerInfo, node_report, vehicle_rows

log = logging.getLogger(__name__)


class Mesh:
    """One node of the map mesh. Open with :meth:`open`; all methods run on the event loop."""

    def __init__(self, config: MeshConfig, session: AsyncSession, initial: FusionMap | None):
        self.config = config
        self.keys = MissionKeys(config.mission)
        self._session = session
        self.node = f"v{config.vehicle_id}" if config.vehicle_id is not None else f"d{session.zid}"
        self._map = MapReplica(initial, config.shape, config.num_agents)
        self._states: dict[int, VehicleState] = {}
        self._membership = Membership(
            self.node, config.silence_s, on_admit=self._admitted, on_lose=self._lost
        )
        self._claims = ClaimTable()
        self._changed_callbacks: list[Callable[[], None]] = []
        self._return_requested = False
        self.counters: dict[str, int] = {
            "received": 0,
            "dropped": 0,
            "published": 0,
            "deltas_merged": 0,
            "snapshots_merged": 0,
            "snapshots_sent": 0,
            "queries_answered": 0,
        }
        sender = codec.SENDER_INFRA if config.vehicle_id is None else config.vehicle_id
        self._outbox = Outbox(session, config.mission, sender, config.key, self.counters)
        self._intake = Intake(
            self.keys, config.key, config.vehicle_id, self.node, self.counters, self._route
        )
        self._push = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._closed = False

    # ------------------------------------------------------------------ lifecycle

    @staticmethod
    def open(config: MeshConfig, *, initial: FusionMap | None = None) -> Opening[Mesh]:
        """Join the mesh: ``await Mesh.open(cfg)`` or ``async with Mesh.open(cfg) as mesh``;
        ``initial`` seeds the fused map (the daemon's stored copy)."""
        return Opening(lambda: Mesh._start(config, initial))

    @classmethod
    async def _start(cls, config: MeshConfig, initial: FusionMap | None) -> Mesh:
        session = await AsyncSession.open(config)
        try:
            mesh = cls(config, session, initial)
            mesh._declare()
            await mesh.sync()
        except BaseException:
            await session.close()
            raise
        mesh._task = asyncio.create_task(mesh._pusher(), name=f"mesh-push-{mesh.node}")
        return mesh

    def _declare(self) -> None:
        keys, s = self.keys, self._session
        s.subscribe(keys.state(), self._on_sample)
        s.subscribe(keys.delta(), self._on_sample)
        s.subscribe(keys.claim(), self._on_sample)
        s.subscribe(keys.snapshot(), self._on_sample)
        s.subscribe(keys.command, self._on_sample)
        s.subscribe_liveliness(keys.alive(), self._on_alive)
        s.subscribe_liveliness(keys.daemon(), self._on_daemon)
        s.declare_queryable(keys.snapshot(self.node), self._on_snapshot_query)
        s.declare_queryable(keys.info(self.node), self._on_info_query)
        # The token last: when others see it, our subscribers are already in place.
        if self.config.vehicle_id is not None:
            s.declare_token(keys.alive(self.config.vehicle_id))
        else:
            s.declare_token(keys.daemon(self.node))

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        await self._session.close()

    async def __aenter__(self) -> Mesh:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # ------------------------------------------------------------------ the map

    @property
    def has_map(self) -> bool:
        return self._map.has_map

    @property
    def fusion(self) -> FusionMap:
        """This node's fused map (changed in place on the loop thread only)."""
        return self._map.fusion

    @property
    def version(self) -> int:
        """Bumped on every change to the fused map (the daemon persists when it moves)."""
        return self._map.version

    def _vehicle(self) -> int:
        if self.config.vehicle_id is None:
            raise MeshError("only a vehicle node records visits, state and claims")
        return self.config.vehicle_id

    def record_visit(self, cell: tuple[int, int]) -> bool:
        """Mark ``cell`` visited by this vehicle and publish the delta; True if it was new."""
        return self.record_visits([cell]) > 0

    def record_visits(self, cells: Sequence[tuple[int, int]]) -> int:
        """Several visits in one delta message; returns how many cells were new to this map."""
        vid = self._vehicle()
        new, body = self._map.record_visits(vid, cells)
        self._publish_delta(vid, body)
        return new

    def record_obstacles(self, cells: Sequence[tuple[int, int]]) -> int:
        """Obstacles this vehicle sensed (e.g. from :meth:`FusionMap.sense`'s result): OR them
        into its map and publish the new ones in one signed delta; returns how many were new."""
        vid = self._vehicle()
        new, body = self._map.record_obstacles(cells)
        self._publish_delta(vid, body)
        return new

    def _publish_delta(self, vid: int, body: Delta | None) -> None:
        if body is not None:
            self._outbox.put(self.keys.delta(vid), body)

    def merge(self, other: FusionMap) -> bool:
        """Fold a map in (e.g. from the daemon's store); True if anything changed."""
        return self._map.merge(other)

    async def sync(self) -> int:
        """Query every node's snapshot and merge the replies; returns how many were merged."""
        replies = await self._session.get(self.keys.snapshot(), self.config.query_timeout_s)
        merged = 0
        for key, payload in replies:
            merged += self._on_sample(key, payload)
        return merged

    def push_snapshot(self) -> None:
        """Ask for this node's snapshot to be pushed to everyone soon."""
        self._push.set()

    async def _pusher(self) -> None:
        while True:
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(self.config.snapshot_period_s):
                    await self._push.wait()
            self._push.clear()
            if self._map.has_map:
                self._outbox.put(self.keys.snapshot(self.node), self._map.fusion)
                self.counters["snapshots_sent"] += 1
            self._membership.lapse_silent()

    # ------------------------------------------------------------------ vehicle API

    def publish_state(self, state: VehicleState) -> None:
        if state.vehicle_id != self._vehicle():
            raise MeshError(f"state of vehicle {state.vehicle_id} published by {self._vehicle()}")
        self._outbox.put(self.keys.state(state.vehicle_id), state)

    def claim(self, cell: tuple[int, int], *, priority: int = 0) -> bool:
        """Claim ``cell`` as this vehicle's next one; False if a live peer holds a winning claim.

        The rank is ``(priority, vehicle_id)``, lowest wins (the agent may pass its path length
        as ``priority``). A losing claim is not published; a won one replaces this vehicle's
        previous claim everywhere.
        """
        vid = self._vehicle()
        target = Cell(int(cell[0]), int(cell[1]))
        if not 0 <= priority <= 0xFFFFFFFF:
            raise MeshError(f"claim priority {priority} out of range")
        if not self._claims.holds(vid, target, priority):
            return False
        seq = self._outbox.next_seq()
        self._claims.update(vid, seq, target, priority)
        self._outbox.put(self.keys.claim(vid), Claim(target, priority), seq=seq)
        return True

    def release_claim(self) -> None:
        vid = self._vehicle()
        seq = self._outbox.next_seq()
        self._claims.update(vid, seq, None, 0)
        self._outbox.put(self.keys.claim(vid), Claim(None), seq=seq, count=False)

    def claimed_by_others(self) -> set[Cell]:
        """Cells that live peers claim and win (exclude them when choosing where to go)."""
        return self._claims.claimed_by_others(self._vehicle())

    def claim_of(self, vehicle_id: int) -> Cell | None:
        entry = self._claims.claims.get(vehicle_id)
        return entry[0] if entry else None

    def request_return(self, target: int | None = None) -> None:
        """Send a return-to-base command to the whole fleet (and set it here), or to vehicle
        ``target`` only. Commands are idempotent: sending one again is harmless."""
        if target is None or target == self.config.vehicle_id:
            self._return_requested = True
        to = codec.SENDER_INFRA if target is None else target
        self._outbox.put(self.keys.command, CommandMsg(Command.RETURN, to))

    @property
    def return_requested(self) -> bool:
        return self._return_requested

    # ------------------------------------------------------------------ membership

    @property
    def members(self) -> set[int]:
        """Vehicles whose liveliness token is present and that have been heard from in an
        authenticated message since they were last lost (not counting this one)."""
        return set(self._membership.members)

    @property
    def peers(self) -> dict[int, PeerInfo]:
        """Other vehicles this node has heard a state from."""
        return {
            vid: PeerInfo(
                state, self._intake.last_seen.get(vid, 0.0), vid in self._membership.members
            )
            for vid, state in self._states.items()
        }

    def on_member_lost(self, callback: Callable[[int], None]) -> None:
        """``callback(vehicle_id)`` on the loop when a member's liveliness token goes or it has
        been silent for the config's ``silence_s``."""
        self._membership.lost_callbacks.append(callback)

    def on_member_joined(self, callback: Callable[[int], None]) -> None:
        self._membership.joined_callbacks.append(callback)

    def on_map_changed(self, callback: Callable[[], None]) -> None:
        """``callback()`` on the loop whenever a received delta or snapshot changed the map."""
        self._changed_callbacks.append(callback)

    @property
    def daemons(self) -> set[str]:
        """The map-sharing daemons this node sees (their node names)."""
        return set(self._membership.daemons)

    def _on_alive(self, key: str, alive: bool) -> None:
        vid = self.keys.vehicle_of(key)
        if vid is not None and vid != self.config.vehicle_id and self._membership.token(vid, alive):
            self.push_snapshot()

    def _admitted(self, vid: int) -> None:
        self._claims.set_alive(vid, True)
        self.push_snapshot()

    def _lost(self, vid: int) -> None:
        self._claims.set_alive(vid, False)
        self._intake.forget(vid)

    def _on_daemon(self, key: str, alive: bool) -> None:
        node = key.rsplit("/", 1)[-1]
        if node != self.node and self._membership.daemon(node, alive):
            self.push_snapshot()

    # ------------------------------------------------------------------ receiving

    def _on_sample(self, key: str, payload: bytes) -> bool:
        """Take in one message (see :mod:`~uavfleet.fusion.intake`); True if it changed the map."""
        if self._closed:
            return False
        passed = self._intake.accept(key, payload)
        if passed is None:
            return False
        msg, changed = passed
        if msg.sender != codec.SENDER_INFRA:
            self._membership.heard(msg.sender, msg.seq)
        if changed:
            for cb in self._changed_callbacks:
                cb()
        return changed

    def _route(self, msg: Message) -> bool:
        """Apply a message that passed the intake's checks; True if it changed the map."""
        body = msg.body
        if isinstance(body, Delta):
            changed = self._map.merge_delta(msg.sender, body)
            self.counters["deltas_merged"] += 1
            return changed
        if isinstance(body, FusionMap):
            changed = self._map.merge_snapshot(body)
            self.counters["snapshots_merged"] += 1
            return changed
        if isinstance(body, VehicleState):
            self._states[msg.sender] = body
        elif isinstance(body, Claim):
            self._claims.update(msg.sender, msg.seq, body.cell, body.priority)
        elif isinstance(body, CommandMsg):
            if body.target in (codec.SENDER_INFRA, self.config.vehicle_id):
                if not self._return_requested:
                    log.warning("return to base requested by %d", msg.sender)
                self._return_requested = True
        return False

    # ------------------------------------------------------------------ serving

    def _on_snapshot_query(self, query: zenoh.Query) -> None:
        if not self._map.has_map:
            return
        query.reply(self.keys.snapshot(self.node), self._outbox.encode(self._map.fusion))
        self.counters["queries_answered"] += 1

    def info(self) -> dict[str, Any]:
        """This node's view: members, last seen, map size, counters (for ``mesh status``)."""
        members, seen = self._membership.members, self._intake.last_seen
        vehicles = vehicle_rows(
            (set(seen) | members) - {codec.SENDER_INFRA}, self._states, seen, members, self.claim_of
        )
        counters = dict(self.counters, callback_errors=self._session.stats.callback_errors)
        fusion = self._map.fusion if self._map.has_map else None
        return node_report(
            self.node,
            self.config.vehicle_id,
            self.config.mode,
            fusion,
            vehicles,
            self.daemons,
            self._return_requested,
            counters,
        )

    def _on_info_query(self, query: zenoh.Query) -> None:
        query.reply(self.keys.info(self.node), self._outbox.encode(self.info()))

    async def query_info(self, timeout_s: float) -> list[dict[str, Any]]:
        """Every node's :meth:`info`, from its ``info/<node>`` queryable."""
        infos, _rejected = await query_bodies(
            self._session,
            self.keys.info(),
            dict,
            self.config.mission,
            self.config.key,
            timeout_s,
            on_reject=lambda key, exc: self._intake.drop(exc.reason, key, str(exc)),
        )
        return infos
