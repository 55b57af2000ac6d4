"""An asyncio bridge around ``zenoh.Session`` (Zenoh 1.x has no asyncio API).

Zenoh runs every callback on one of its own threads. Each callback here only copies the payload
out and hands it to the event loop with ``loop.call_soon_threadsafe``, so neither side blocks the
other, and all mesh state is touched on the loop thread only. An exception inside a Zenoh
callback would be printed and swallowed by Zenoh, so the bridge catches and counts it instead.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from uavfleet.fusion.config import MeshConfig, SessionError

log = logging.getLogger(__name__)

CLIENT_CONNECT_TIMEOUT_S = 10.0


def zenoh_reason(exc: BaseException) -> str:
    """Zenoh's message without the Rust source location it ends with (``at /root/.cargo/...``),
    which tells a user nothing."""
    return str(exc).split(" at /", 1)[0]


def build_config(settings: MeshConfig) -> zenoh.Config:
    """A ``zenoh.Config`` from a node's mesh config (JSON5 values, as ``insert_json5`` wants)."""
    if settings.zenoh_config_file is not None:
        path = Path(settings.zenoh_config_file)
        if not path.is_file():
            raise SessionError(f"zenoh config file {path} does not exist")
        try:
            config = zenoh.Config.from_file(str(path))
        except Exception as exc:  # zenoh raises its own ZError with the parser's message
            raise SessionError(f"zenoh config file {path}: {zenoh_reason(exc)}") from None
    else:
        config = zenoh.Config()
    lease_ms = max(1, round(settings.lease_s * 1000))
    timeout_s = settings.connect_timeout_s
    if timeout_s is None and settings.mode == "client":
        timeout_s = CLIENT_CONNECT_TIMEOUT_S
    retry_ms = max(10, round(settings.connect_retry_s * 1000))
    entries: dict[str, Any] = {
        "mode": settings.mode,
        "scouting/multicast/enabled": settings.multicast_scouting,
        "transport/link/tx/lease": lease_ms,
        # Retry lost or absent connect endpoints quickly and forever: a partition heals as soon
        # as the link is back, not after an exponential back-off.
        "connect/timeout_ms": -1 if timeout_s is None else round(timeout_s * 1000),
        "connect/exit_on_failure": timeout_s is not None,
        "connect/retry": {
            "period_init_ms": min(100, retry_ms),
            "period_max_ms": retry_ms,
            "period_increase_factor": 2.0,
        },
    }
    if settings.listen or settings.zenoh_config_file is None:
        entries["listen/endpoints"] = list(settings.listen)
    if settings.connect or settings.zenoh_config_file is None:
        entries["connect/endpoints"] = list(settings.connect)
    for key, value in entries.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except Exception as exc:
            raise SessionError(f"zenoh config {key}={value!r}: {zenoh_reason(exc)}") from None
    return config


SampleHandler = Callable[[str, bytes], object]
LivelinessHandler = Callable[[str, bool], None]
QueryHandler = Callable[["zenoh.Query"], None]


@dataclass
class BridgeStats:
    callback_errors: int = 0
    loop_closed: int = 0


class AsyncSession:
    """One open Zenoh session whose callbacks run on ``loop``. Keeps every declared entity alive."""

    def __init__(self, session: zenoh.Session, loop: asyncio.AbstractEventLoop) -> None:
        self._session = session
        self._loop = loop
        self._entities: list[Any] = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self.stats = BridgeStats()
        self.closed = False

    @classmethod
    async def open(cls, settings: MeshConfig) -> AsyncSession:
        config = build_config(settings)
        loop = asyncio.get_running_loop()
        try:
            # Opening can take ~0.5 s (scouting delay): keep it off the loop.
            session = await asyncio.to_thread(zenoh.open, config)
        except Exception as exc:
            raise SessionError(
                f"cannot open a zenoh session ({settings.mode}): {zenoh_reason(exc)}"
            ) from None
        return cls(session, loop)

    @property
    def zid(self) -> str:
        return str(self._session.zid())

    # ---------------------------------------------------------------- thread -> loop

    def _to_loop(self, fn: Callable[..., object], *args: Any) -> None:
        try:
            self._loop.call_soon_threadsafe(self._guarded, fn, *args)
        except RuntimeError:  # loop closed during shutdown: nothing left to deliver to
            self.stats.loop_closed += 1

    def _guarded(self, fn: Callable[..., object], *args: Any) -> None:
        try:
            fn(*args)
        except Exception:
            self.stats.callback_errors += 1
            log.exception("mesh handler failed", extra={"event": {"handler": repr(fn)}})

    def subscribe(self, key: str, handler: SampleHandler) -> None:
        def on_sample(sample: zenoh.Sample) -> None:  # zenoh thread: copy out, never block
            try:
                self._to_loop(handler, str(sample.key_expr), sample.payload.to_bytes())
            except Exception:
                self.stats.callback_errors += 1

        # REMOTE: a node does not hear its own publications.
        self._entities.append(
            self._session.declare_subscriber(key, on_sample, allowed_origin=zenoh.Locality.REMOTE)
        )

    def subscribe_liveliness(self, key: str, handler: LivelinessHandler) -> None:
        def on_token(sample: zenoh.Sample) -> None:
            try:
                alive = sample.kind == zenoh.SampleKind.PUT
                self._to_loop(handler, str(sample.key_expr), alive)
            except Exception:
                self.stats.callback_errors += 1

        self._entities.append(
            self._session.liveliness().declare_subscriber(key, on_token, history=True)
        )

    def declare_token(self, key: str) -> None:
        self._entities.append(self._session.liveliness().declare_token(key))

    def declare_queryable(self, key: str, handler: QueryHandler) -> None:
        """``handler(query)`` runs on the loop and replies; the bridge then drops the query."""

        def answer(query: zenoh.Query) -> None:
            try:
                handler(query)
            finally:
                query.drop()  # type: ignore[no-untyped-call]  # finalize: querier stops waiting

        def on_query(query: zenoh.Query) -> None:
            try:
                self._to_loop(answer, query)
            except Exception:
                self.stats.callback_errors += 1

        self._entities.append(
            self._session.declare_queryable(key, on_query, allowed_origin=zenoh.Locality.REMOTE)
        )

    # ---------------------------------------------------------------- loop -> zenoh

    def put(self, key: str, payload: bytes) -> None:
        """Publish without blocking (a declared publisher per key, reused)."""
        if self.closed:
            return
        publisher = self._publishers.get(key)
        if publisher is None:
            publisher = self._session.declare_publisher(key)
            self._publishers[key] = publisher
        publisher.put(payload)

    async def get(self, selector: str, timeout_s: float) -> list[tuple[str, bytes]]:
        """Query ``selector``; the replies that came back within ``timeout_s`` (errors skipped)."""

        def run() -> list[tuple[str, bytes]]:
            out = []
            for reply in self._session.get(
                selector, timeout=timeout_s, allowed_destination=zenoh.Locality.REMOTE
            ):
                if reply.ok is not None:
                    out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
            return out

        if self.closed:
            return []
        return await asyncio.to_thread(run)

    async def liveliness_get(self, key: str, timeout_s: float) -> list[str]:
        def run() -> list[str]:
            return [
                str(r.ok.key_expr)
                for r in self._session.liveliness().get(key, timeout=timeout_s)
                if r.ok is not None
            ]

        return await asyncio.to_thread(run)

    async def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        entities, self._entities = self._entities, []
        publishers, self._publishers = self._publishers, {}
        for entity in [*entities, *publishers.values()]:
            try:
                entity.undeclare()
            except Exception:  # already gone with the session: nothing to undo
                log.debug("undeclare failed", exc_info=True)
        await asyncio.to_thread(self._session.close)
