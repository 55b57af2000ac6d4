"""One agent against a real autopilot in SITL (docs/sitl.md): runs only where one is running.

No ArduPilot or PX4 SITL binary can be had on the machine this was built on, so CI deselects
the ``sitl`` marker and this test skips. On a machine with SITL up (for ArduCopter:
``sim_vehicle.py -v ArduCopter --out=udpout:127.0.0.1:14551``) set:

- ``UAVFLEET_SITL_VEHICLE``: the agent's ``--vehicle``, e.g. ``udpin:127.0.0.1:14551``;
- ``UAVFLEET_SITL_AREA``: an area file around the SITL home (docs/geo.md);

then ``pytest -m sitl``. The agent flies the whole area with the shipped policy and lands home.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.e2e.conftest import flight_policy

VEHICLE = os.environ.get("UAVFLEET_SITL_VEHICLE")
AREA = os.environ.get("UAVFLEET_SITL_AREA")

pytestmark = [
    pytest.mark.sitl,
    pytest.mark.skipif(
        not (VEHICLE and AREA), reason="set UAVFLEET_SITL_VEHICLE and UAVFLEET_SITL_AREA"
    ),
]


def test_one_agent_covers_the_area_with_a_real_autopilot_and_lands_home(tmp_path: Path):
    summary = tmp_path / "summary.json"
    cmd = [
        sys.executable, "-m", "uavfleet", "fly", "--vehicle", str(VEHICLE), "--id", "0",
        "--uavs", "1", "--mission", "sitl", "--area", str(AREA), "--policy", flight_policy(),
        "--summary", str(summary),
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr
    figures = json.loads(summary.read_text())
    assert figures["landed_at_base"] and figures["coverage"] == pytest.approx(1.0)
