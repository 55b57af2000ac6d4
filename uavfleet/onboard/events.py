"""The events the watchdog posts and the mission loop consumes, and the inbox between them."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import TypeVar

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class LinkLost:
    """The vehicle has been silent for the link timeout."""

    age_s: float


@dataclass(frozen=True, slots=True)
class LinkBack:
    """The vehicle spoke again after a :class:`LinkLost`."""


@dataclass(frozen=True, slots=True)
class AutopilotTookOver:
    """The vehicle entered a mode the agent did not set (its failsafe, a pilot)."""

    mode: str


Event = LinkLost | LinkBack | AutopilotTookOver


class Inbox:
    """Events in arrival order. The consumer handles them between operations (:meth:`drain`)
    and during them (:meth:`race`), or waits for one kind (:meth:`next`)."""

    def __init__(self) -> None:
        self._queue: asyncio.Queue[Event] = asyncio.Queue()

    def post(self, event: Event) -> None:
        self._queue.put_nowait(event)

    def drain(self, handle: Callable[[Event], None]) -> None:
        """Handle every event waiting now."""
        while not self._queue.empty():
            handle(self._queue.get_nowait())

    async def next(self, kind: type[Event]) -> Event:
        """The next event of ``kind``; the ones before it are dropped."""
        while not isinstance(event := await self._queue.get(), kind):
            pass
        return event

    async def race(
        self,
        operation: Awaitable[T],
        handle: Callable[[Event], None],
        interrupted: Callable[[], bool],
    ) -> tuple[bool, T | None]:
        """Run ``operation``, handling events as they come. (True, its result) when it ends;
        (False, None) as soon as a handled event makes ``interrupted()`` true (the operation is
        then cancelled)."""
        task = asyncio.ensure_future(operation)
        try:
            while True:
                getter = asyncio.ensure_future(self._queue.get())
                try:
                    done, _ = await asyncio.wait(
                        {task, getter}, return_when=asyncio.FIRST_COMPLETED
                    )
                finally:
                    getter.cancel()
                if getter in done and not getter.cancelled():
                    handle(getter.result())
                if task in done:
                    return True, task.result()
                if interrupted():
                    return False, None
        finally:
            if not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
