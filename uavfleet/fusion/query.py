"""Ask every node of a mission something and decode the answers: the one way the mesh
(:meth:`Mesh.query_info`) and ``mesh status`` read ``info/**`` and ``snapshot/**``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from uavfleet.fusion import codec
from uavfleet.fusion.codec import DecodeError
from uavfleet.fusion.session import AsyncSession

T = TypeVar("T")

#: Told of each reply that does not decode for the mission and key: (its key, why).
OnReject = Callable[[str, DecodeError], None]


async def query_bodies(
    session: AsyncSession,
    selector: str,
    kind: type[T],
    mission: str,
    key: bytes | None,
    timeout_s: float,
    on_reject: OnReject | None = None,
) -> tuple[list[T], int]:
    """The bodies of type ``kind`` among the replies to ``selector``, and how many replies were
    rejected (wrong mission, key or schema; each also goes to ``on_reject``)."""
    bodies: list[T] = []
    rejected = 0
    for reply_key, payload in await session.get(selector, timeout_s):
        try:
            msg = codec.decode(payload, mission, key)
        except DecodeError as exc:
            rejected += 1
            if on_reject is not None:
                on_reject(reply_key, exc)
            continue
        body: Any = msg.body
        if isinstance(body, kind):
            bodies.append(body)
    return bodies, rejected
