"""Outgoing mesh messages: one node's sequence numbers, signed envelopes and puts."""

from __future__ import annotations

import time

from uavfleet.fusion import codec
from uavfleet.fusion.session import AsyncSession


class Outbox:
    """Encodes every message this node sends under one increasing sequence."""

    def __init__(
        self,
        session: AsyncSession,
        mission: str,
        sender_id: int,
        key: bytes | None,
        counters: dict[str, int],
    ) -> None:
        self._session = session
        self._mission = mission
        self._sender_id = sender_id
        self._key = key
        self._counters = counters
        # Microseconds since the epoch: a restarted node keeps its sequence increasing.
        self._seq = time.time_ns() // 1000

    def next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def encode(self, body: codec.Body, seq: int | None = None) -> bytes:
        """``body`` signed under this node's id, with ``seq`` or the next sequence number."""
        seq = self.next_seq() if seq is None else seq
        return codec.encode(self._mission, self._sender_id, seq, body, self._key)

    def put(
        self, key: str, body: codec.Body, *, seq: int | None = None, count: bool = True
    ) -> None:
        """Publish ``body`` on ``key``; ``count`` adds it to the ``published`` counter."""
        self._session.put(key, self.encode(body, seq))
        if count:
            self._counters["published"] += 1
