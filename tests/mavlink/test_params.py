"""The parameter plugin, facade and mock together over real MAVLink/UDP: set until echoed,
read back, a live parameter changes the vehicle, and one the vehicle will not take times out."""

from __future__ import annotations

import asyncio

import pytest

from tests.mavlink.helpers import vehicle_and_mock
from uavfleet.mavlink.errors import ConnectionTimeout


async def test_a_parameter_is_set_read_back_and_takes_effect():
    async with vehicle_and_mock() as (vehicle, mock):
        async with asyncio.timeout(20):
            await vehicle.wait_ready()
            assert await vehicle.params.get("RTL_ALT") == pytest.approx(mock.params["RTL_ALT"])
            await vehicle.params.set("RTL_ALT", 2500.0)
            assert await vehicle.params.get("RTL_ALT") == pytest.approx(2500.0)
        assert mock.copter.rtl_alt_m == pytest.approx(25.0)  # the mock flies RTL at 25 m now


async def test_a_parameter_the_vehicle_keeps_is_no_answer_after_the_attempts():
    async with vehicle_and_mock(vehicle_options={"command_attempts": 2}) as (vehicle, mock):
        async with asyncio.timeout(20):
            await vehicle.wait_ready()
            # Read-only on the mock: it echoes the old value, never the one asked for.
            with pytest.raises(ConnectionTimeout, match=r"set SYSID_THISMAV: no answer after 2"):
                await vehicle.params.set("SYSID_THISMAV", 42.0)
        assert mock.params["SYSID_THISMAV"] == 1.0
