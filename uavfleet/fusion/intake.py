"""Incoming mesh messages: decode, verify and de-duplicate them, count and log what is dropped.

A message passes when it decodes for this mission (and key), travels on the key expression of
its kind (and, for per-vehicle kinds, of its sender), is not under this vehicle's own id and,
for state, claims and commands, is newer than the last one of its kind from its sender. Deltas
and snapshots are idempotent, so replays of them pass and merge harmlessly. What passes goes to
the ``route`` callable; a :class:`~uavfleet.fusion.codec.DecodeError` from it is a drop too.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from uavfleet.fusion import codec
from uavfleet.fusion.codec import DecodeError, Kind, Message
from uavfleet.fusion.keys import MissionKeys

log = logging.getLogger("uavfleet.fusion.mesh")  # the mesh's log lines keep their logger name

_DROP_LOG_PERIOD_S = 5.0

#: The key expression part each kind travels on.
_KIND_KEY = {
    Kind.STATE: "state",
    Kind.DELTA: "delta",
    Kind.CLAIM: "claim",
    Kind.SNAPSHOT: "snapshot",
    Kind.COMMAND: "command",
}


class Intake:
    """One node's message intake; ``counters`` is the mesh's (shared, changed in place)."""

    def __init__(
        self,
        keys: MissionKeys,
        key: bytes | None,
        vehicle_id: int | None,
        node: str,
        counters: dict[str, int],
        route: Callable[[Message], bool],
    ) -> None:
        self.keys = keys
        self._key = key
        self._vehicle_id = vehicle_id
        self._node = node
        self.counters = counters
        self._route = route
        #: Newest sequence number accepted per (sender, kind), and when each sender was last heard.
        self.last_seq: dict[tuple[int, int], int] = {}
        self.last_seen: dict[int, float] = {}
        self._last_drop_log: dict[str, float] = {}

    def accept(self, key: str, payload: bytes) -> tuple[Message, bool] | None:
        """Decode, check and route one message: None if dropped, else the message and whether
        routing it changed the map. Never raises."""
        self.counters["received"] += 1
        try:
            msg = codec.decode(payload, self.keys.mission, self._key)
            self._check(key, msg)
            self._dedupe(msg)
            changed = self._route(msg)
        except DecodeError as exc:
            self.drop(exc.reason, key, str(exc))
            return None
        except Exception as exc:  # a bug here must not kill the subscriber: count and log
            self.drop("error", key, repr(exc))
            return None
        return msg, changed

    def forget(self, vid: int) -> None:
        """A restarted vehicle may start a fresh sequence."""
        for kind in Kind:
            self.last_seq.pop((vid, kind), None)

    def _check(self, key: str, msg: Message) -> None:
        expect = _KIND_KEY.get(msg.kind)
        if expect is None or f"/{expect}" not in key:
            raise DecodeError("key", f"a {msg.kind.name} message on {key}")
        if (
            msg.kind in (Kind.STATE, Kind.DELTA, Kind.CLAIM)
            and self.keys.vehicle_of(key) != msg.sender
        ):
            raise DecodeError("key", f"vehicle {msg.sender} publishing on {key}")
        if msg.sender == self._vehicle_id:
            raise DecodeError("self", "a message under this vehicle's own id")

    def _dedupe(self, msg: Message) -> None:
        if msg.kind is Kind.SNAPSHOT:
            return
        fresh = self._fresh(msg)
        if msg.kind is not Kind.DELTA and not fresh:  # deltas: replays merge harmlessly
            raise DecodeError("stale", f"{msg.kind.name} seq {msg.seq} from {msg.sender}")

    def _fresh(self, msg: Message) -> bool:
        self.last_seen[msg.sender] = time.monotonic()
        if msg.seq <= self.last_seq.get((msg.sender, msg.kind), -1):
            return False
        self.last_seq[(msg.sender, msg.kind)] = msg.seq
        return True

    def drop(self, reason: str, key: str, detail: str) -> None:
        """Count a dropped message; log it at most every few seconds per reason."""
        self.counters["dropped"] += 1
        name = f"dropped_{reason}"
        self.counters[name] = self.counters.get(name, 0) + 1
        now = time.monotonic()
        if now - self._last_drop_log.get(reason, -_DROP_LOG_PERIOD_S) >= _DROP_LOG_PERIOD_S:
            self._last_drop_log[reason] = now
            log.warning(
                "mesh dropped a message (%s) on %s: %s (%d so far)",
                reason,
                key,
                detail,
                self.counters[name],
                extra={"event": {"reason": reason, "key": key, "node": self._node}},
            )
