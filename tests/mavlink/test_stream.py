"""The one bounded stream under link messages and telemetry alike."""

from __future__ import annotations

import asyncio

import pytest

from uavfleet.mavlink.stream import Stream


async def test_a_full_stream_drops_the_oldest_and_counts_it():
    s: Stream[int] = Stream(3)
    for i in range(5):
        s.push(i)
    assert len(s) == 3 and s.dropped == 2
    assert [await anext(s), await anext(s), await anext(s)] == [2, 3, 4]
    assert len(s) == 0


async def test_close_ends_a_waiting_reader_detaches_once_and_ignores_later_items():
    detached: list[int] = []
    s: Stream[str] = Stream(4, on_close=lambda: detached.append(1))
    reader = asyncio.ensure_future(anext(s))
    await asyncio.sleep(0)
    s.close()
    with pytest.raises(StopAsyncIteration):
        async with asyncio.timeout(1):
            await reader
    s.close()
    s.push("late")
    assert detached == [1] and len(s) == 0


async def test_items_queued_before_close_are_still_read():
    async with Stream[int](4) as s:
        s.push(7)
        s.close()
        assert [i async for i in s] == [7]
