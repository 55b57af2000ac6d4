"""The mock ArduCopter: an asyncio MAVLink 2 endpoint that flies a simulated quadrotor.

A product component (``uavfleet mock-vehicle``), not a test double. This half of ``sim`` does not
import the grid-world half (and vice versa); it uses only ``uavfleet.mavlink`` and numpy.
"""

from sim.mock_vehicle.config import DEFAULT_HOME, DEFAULT_RATES_HZ, MockState, MockVehicleConfig
from sim.mock_vehicle.errors import MockVehicleError
from sim.mock_vehicle.faults import Faults
from sim.mock_vehicle.fleet import run_fleet
from sim.mock_vehicle.vehicle import MockVehicle

__all__ = [
    "DEFAULT_HOME",
    "DEFAULT_RATES_HZ",
    "Faults",
    "MockState",
    "MockVehicle",
    "MockVehicleConfig",
    "MockVehicleError",
    "run_fleet",
]
