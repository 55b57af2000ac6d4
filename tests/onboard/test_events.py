"""The inbox between the watchdog and the mission loop."""

from __future__ import annotations

import asyncio

from uavfleet.onboard.events import AutopilotTookOver, Event, Inbox, LinkBack, LinkLost


async def test_race_returns_the_result_when_no_event_interrupts():
    inbox = Inbox()
    seen: list[Event] = []
    inbox.post(AutopilotTookOver("RTL"))
    done, value = await inbox.race(asyncio.sleep(0.01, "arrived"), seen.append, lambda: False)
    assert (done, value) == (True, "arrived") and seen == [AutopilotTookOver("RTL")]


async def test_an_event_that_changes_the_phase_cancels_the_operation():
    inbox = Inbox()
    cancelled = asyncio.Event()
    phase = ["exploring"]

    async def hop() -> str:
        try:
            await asyncio.sleep(10)
        except asyncio.CancelledError:
            cancelled.set()
            raise
        return "arrived"

    def handle(event: Event) -> None:
        if isinstance(event, LinkLost):
            phase[0] = "link-lost"

    asyncio.get_running_loop().call_later(0.02, inbox.post, LinkLost(5.0))
    async with asyncio.timeout(2):
        done, value = await inbox.race(hop(), handle, lambda: phase[0] != "exploring")
    assert (done, value) == (False, None) and cancelled.is_set()


async def test_next_skips_to_the_kind_asked_for_and_drain_handles_the_rest_in_order():
    inbox = Inbox()
    for e in (LinkLost(1.0), AutopilotTookOver("LAND"), LinkBack(), LinkLost(2.0)):
        inbox.post(e)
    async with asyncio.timeout(1):
        assert await inbox.next(LinkBack) == LinkBack()
    seen: list[Event] = []
    inbox.drain(seen.append)
    assert seen == [LinkLost(2.0)]
