"""Shared fixtures. Every test starts from a clean event loop; leaked tasks and threads fail it."""

from __future__ import annotations

import os

import pytest

from tests.leakcheck import no_leaked_tasks  # noqa: F401 - autouse for every test

# pymavlink picks its dialect at import time: MAVLink 2 for every test process.
os.environ.setdefault("MAVLINK20", "1")


@pytest.fixture(scope="session")
def ray_local():
    """One small local Ray instance for every Ray test of the session (its start costs seconds);
    code under test finds it initialized and reuses it."""
    ray = pytest.importorskip("ray")
    from uavfleet.ray_cluster import local_init_kwargs

    ray.init(**local_init_kwargs(2))
    yield ray
    ray.shutdown()
