"""Running the real ``uavfleet`` command in a subprocess, as a user would."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cli_env() -> dict[str, str]:
    """The environment of a child ``uavfleet``: this checkout's code first."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.setdefault("MAVLINK20", "1")
    return env


def uavfleet(
    args: Sequence[str], *, cwd: str | Path | None = None, timeout: float = 120.0
) -> subprocess.CompletedProcess[str]:
    """``uavfleet ARGS`` in a fresh interpreter; the result keeps stdout, stderr and the code."""
    return subprocess.run(
        [sys.executable, "-m", "uavfleet", *args],
        cwd=cwd or ROOT,
        env=cli_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def one_line_error(result: subprocess.CompletedProcess[str]) -> str:
    """The error line of a refused command; fails unless stderr is one ``error: ...`` line."""
    lines = result.stderr.strip().splitlines()
    assert "Traceback" not in result.stderr, result.stderr
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: "), result.stderr
    return lines[0]
