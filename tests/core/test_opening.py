"""Opening: the await-or-async-with return of Vehicle.connect and Mesh.open."""

import pytest

from uavfleet.core.opening import Opening


class Thing:
    def __init__(self) -> None:
        self.closed = 0

    async def close(self) -> None:
        self.closed += 1


async def test_awaited_it_is_open_and_the_caller_closes_it():
    made: list[Thing] = []

    async def opener() -> Thing:
        made.append(Thing())
        return made[-1]

    thing = await Opening(opener)
    assert made == [thing] and thing.closed == 0


async def test_entered_it_is_closed_once_on_the_way_out_even_after_an_error():
    thing = Thing()

    async def opener() -> Thing:
        return thing

    async with Opening(opener) as got:
        assert got is thing and thing.closed == 0
    assert thing.closed == 1
    with pytest.raises(RuntimeError, match="boom"):
        async with Opening(opener):
            raise RuntimeError("boom")
    assert thing.closed == 2


async def test_an_opener_that_fails_leaves_nothing_to_close():
    async def opener() -> Thing:
        raise OSError("no such endpoint")

    with pytest.raises(OSError, match="no such endpoint"):
        async with Opening(opener):
            pass  # never reached
