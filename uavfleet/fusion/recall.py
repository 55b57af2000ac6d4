"""Recall: send the signed RETURN command until every targeted vehicle says it is returning.

One loop for every caller that calls vehicles home (``uavfleet mesh return``, the ground
station), over a mesh node that is already open.
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass

from uavfleet.core.errors import UavfleetError
from uavfleet.core.observation import Phase
from uavfleet.fusion.mesh import Mesh


class RecallError(UavfleetError):
    """Nobody to recall: no vehicle on the mesh, or not the one asked for."""


@dataclass(frozen=True, slots=True)
class RecallResult:
    targets: frozenset[int]
    """The vehicles the command was for."""
    acknowledged: frozenset[int]
    """Those that reported a returning (or landed) phase before the timeout."""

    @property
    def missing(self) -> list[int]:
        return sorted(self.targets - self.acknowledged)


async def recall(mesh: Mesh, vehicle: int | None, timeout_s: float, where: str) -> RecallResult:
    """Send RETURN to ``vehicle`` (None: the fleet) every half second until every target
    reports a phase of RETURNING or later, or ``timeout_s`` passes; ``where`` names the mesh
    in errors. A vehicle that joins late, or a put lost on a flaky link, still gets it (a
    command is idempotent)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    if not mesh.members:  # liveliness tokens arriving
        joined = asyncio.Event()
        mesh.on_member_joined(lambda _vid: joined.set())
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(joined.wait(), timeout_s)
    flying = set(mesh.members)
    if vehicle is not None and vehicle not in flying:
        known = ", ".join(map(str, sorted(flying))) or "none"
        raise RecallError(f"vehicle {vehicle} is not on {where} (alive: {known})")
    if not flying:
        raise RecallError(f"no vehicle of {where} answered within {timeout_s} s")
    targets = flying if vehicle is None else {vehicle}

    def acknowledged() -> set[int]:
        peers = mesh.peers
        return {v for v in targets if v in peers and peers[v].state.phase >= Phase.RETURNING}

    while True:
        mesh.request_return(vehicle)
        if vehicle is None:
            targets |= mesh.members
        done = acknowledged()
        left = deadline - loop.time()
        if done == targets or left <= 0:
            return RecallResult(frozenset(targets), frozenset(done))
        await asyncio.sleep(min(0.5, left))
