"""Something opened asynchronously that its caller may ``await`` or use as ``async with``.

``Vehicle.connect(...)`` and ``Mesh.open(...)`` return one: ``v = await Vehicle.connect(ep)``
leaves closing to the caller; ``async with Vehicle.connect(ep) as v:`` closes it on the way out,
however the block ends. Standard library only, like the rest of core.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Generator
from typing import Any, Generic, Protocol, TypeVar


class Closable(Protocol):
    async def close(self) -> None: ...


T = TypeVar("T", bound=Closable)


class Opening(Generic[T]):
    """Runs ``opener`` when awaited or entered; ``async with`` closes what it opened."""

    def __init__(self, opener: Callable[[], Awaitable[T]]) -> None:
        self._opener = opener
        self._opened: T | None = None

    def __await__(self) -> Generator[Any, None, T]:
        return self._open().__await__()

    async def _open(self) -> T:
        self._opened = await self._opener()
        return self._opened

    async def __aenter__(self) -> T:
        return await self._open()

    async def __aexit__(self, *exc: object) -> None:
        if self._opened is not None:
            await self._opened.close()
