"""The facade's one command policy: typed results, resends, and the deadline."""

from __future__ import annotations

import asyncio
import re
import time

import pytest

from tests.mavlink.helpers import vehicle_and_mock
from uavfleet.mavlink import CommandTimeout, Outcome

pytestmark = pytest.mark.timeout(60)


async def test_results_say_how_each_command_ended():
    async with vehicle_and_mock() as (v, mock):
        async with asyncio.timeout(20):
            await v.wait_ready()
            first = await v.action.set_mode("GUIDED")
            assert (first.command, first.outcome, first.attempts) == (
                "set_mode GUIDED",
                Outcome.ACCEPTED,
                1,
            )
            assert first.elapsed_s >= 0
            again = await v.action.set_mode("GUIDED")  # shown already: nothing is sent
            assert (again.outcome, again.attempts) == (Outcome.ALREADY, 0)
            commands = mock.counters["commands"]
            armed = await v.action.arm()
            assert armed.outcome is Outcome.ACCEPTED and v.telemetry.latest.armed
            assert mock.counters["commands"] == commands + 1
            assert (await v.action.arm()).outcome is Outcome.ALREADY
            assert mock.counters["commands"] == commands + 1


async def test_without_an_attempt_cap_the_deadline_bounds_the_resends():
    options = {"command_timeout_s": 0.1, "command_attempts": None, "command_deadline_s": 0.6}
    async with vehicle_and_mock(vehicle_options=options) as (v, mock):
        async with asyncio.timeout(20):
            await v.wait_ready()
            await mock.stop()  # silent from now on
            t0 = time.monotonic()
            with pytest.raises(CommandTimeout) as timed_out:
                await v.action.arm()
            elapsed = time.monotonic() - t0
    assert 0.5 <= elapsed < 2.0
    attempts = int(re.search(r"after (\d+) attempt", str(timed_out.value)).group(1))
    assert attempts == timed_out.value.attempts and attempts >= 4
