"""The leak check every test runs under: no task and no thread may outlive its test.

An async test's loop belongs to pytest-asyncio's runner, which is still open when this fixture
tears down (the fixture requests it, so it is torn down after), so the loop's tasks can be read
here before the runner would cancel them silently.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Iterator

import pytest
from pytest_asyncio import is_async_test

#: How long a thread a test started may take to finish after the test returns.
THREAD_GRACE_S = 2.0


def _foreign(thread: threading.Thread) -> bool:
    """Threads the test does not own: native threads that called into Python (Zenoh's callback
    threads appear as dummies), the loop's default executor, which the runner shuts down, and
    tqdm's process-wide monitor, started once by the first progress bar."""
    return (
        isinstance(thread, threading._DummyThread)
        or thread.name.startswith("asyncio_")
        or thread.name == "tqdm_monitor"
    )


def leaked_threads(before: set[threading.Thread], grace_s: float) -> list[threading.Thread]:
    deadline = time.monotonic() + grace_s
    while True:
        alive = [
            t for t in threading.enumerate() if t not in before and t.is_alive() and not _foreign(t)
        ]
        if not alive or time.monotonic() >= deadline:
            return alive
        alive[0].join(timeout=max(0.0, deadline - time.monotonic()))


@pytest.fixture(autouse=True)
def no_leaked_tasks(request: pytest.FixtureRequest) -> Iterator[None]:
    runner = (
        request.getfixturevalue("_function_scoped_runner") if is_async_test(request.node) else None
    )
    threads_before = set(threading.enumerate())
    yield
    if runner is not None:
        loop = runner.get_loop()
        leaked = [t for t in asyncio.all_tasks(loop) if not t.done()]
        assert not leaked, f"tasks leaked by the test: {leaked}"
    threads = leaked_threads(threads_before, THREAD_GRACE_S)
    assert not threads, f"threads leaked by the test: {threads}"
