"""One bounded async stream, for raw link messages and for the facade's telemetry alike."""

from __future__ import annotations

import asyncio
import collections
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Stream(Generic[T]):
    """Items as an async iterator over a bounded queue.

    When the reader falls behind, the OLDEST item is dropped (``dropped`` counts them): a
    telemetry reader always sees the newest data. The stream ends when its source closes it or
    the reader calls :meth:`close` (also on leaving ``async with``); ``on_close`` then detaches
    it from its source."""

    def __init__(self, maxsize: int, *, on_close: Callable[[], None] | None = None) -> None:
        self._items: collections.deque[T] = collections.deque(maxlen=max(1, maxsize))
        self._event = asyncio.Event()
        self._on_close = on_close
        self._closed = False
        self.dropped = 0

    def push(self, item: T) -> None:
        """Queue one item (the source calls this; never blocks)."""
        if self._closed:
            return
        if len(self._items) == self._items.maxlen:
            self.dropped += 1
        self._items.append(item)
        self._event.set()

    def __len__(self) -> int:
        """Items queued and not yet read."""
        return len(self._items)

    def __aiter__(self) -> Stream[T]:
        return self

    async def __anext__(self) -> T:
        while not self._items:
            if self._closed:
                raise StopAsyncIteration
            self._event.clear()
            await self._event.wait()
        return self._items.popleft()

    def close(self) -> None:
        """Stop receiving; a pending ``__anext__`` ends the iteration once the queue is empty."""
        if self._closed:
            return
        self._closed = True
        if self._on_close is not None:
            self._on_close()
        self._event.set()

    async def __aenter__(self) -> Stream[T]:
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()
