"""Shared fixtures. Every test starts from a clean event loop; leaked tasks and threads fail it."""

from __future__ import annotations

import os

from tests.leakcheck import no_leaked_tasks  # noqa: F401 - autouse for every test

# pymavlink picks its dialect at import time: MAVLink 2 for every test process.
os.environ.setdefault("MAVLINK20", "1")
