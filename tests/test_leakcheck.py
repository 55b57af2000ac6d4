"""The leak check can fail: tests that leak a task or a thread on purpose, in a subprocess."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LEAKY = """
import asyncio
import threading
import time


async def test_leaks_a_task():
    asyncio.get_running_loop().create_task(asyncio.sleep(30))


def test_leaks_a_thread():
    threading.Thread(target=time.sleep, args=(6,), daemon=True).start()


async def test_cleans_up():
    task = asyncio.create_task(asyncio.sleep(30))
    task.cancel()
    worker = threading.Thread(target=time.sleep, args=(0.2,))
    worker.start()
"""


def test_the_leak_check_fails_a_leaked_task_and_a_leaked_thread_and_passes_clean_tests(tmp_path):
    (tmp_path / "test_leaky.py").write_text(LEAKY)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "tests.leakcheck",
            "-p",
            "no:cacheprovider",
            "-o",
            "asyncio_mode=auto",
            "-o",
            "asyncio_default_fixture_loop_scope=function",
            "--rootdir",
            str(tmp_path),
            str(tmp_path / "test_leaky.py"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    report = out.stdout + out.stderr
    assert out.returncode == 1, report
    assert "tasks leaked by the test" in report and "test_leaks_a_task" in report
    assert "threads leaked by the test" in report and "test_leaks_a_thread" in report
    # the clean test passes; the two leaky ones pass as tests and error at the leak check
    assert "ERROR" in report and "test_cleans_up" not in report.split("short test summary")[1]
    assert "3 passed, 2 errors" in report, report
