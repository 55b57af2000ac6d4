"""The demo's child processes: one command line, its log file, start, stop, and waiting for a line.

Every daemon, agent, mock vehicle, relay and the ground station of a demo is one :class:`Proc`.
"""

from __future__ import annotations

import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from uavfleet.demo.errors import DemoError


@dataclass
class Proc:
    """One child process, its command line and its log file."""

    name: str
    argv: list[str]
    log_path: Path
    env: dict[str, str]
    popen: subprocess.Popen[bytes] | None = None
    _log: IO[bytes] | None = field(default=None, repr=False)
    _offset: int = 0

    def start(self) -> None:
        # Appended: a restarted child keeps its predecessor's output above its own.
        self._offset = self.log_path.stat().st_size if self.log_path.exists() else 0
        self._log = self.log_path.open("ab")
        self.popen = subprocess.Popen(
            self.argv,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=self.env,
        )

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    @property
    def returncode(self) -> int | None:
        return None if self.popen is None else self.popen.poll()

    def kill(self) -> None:
        if self.running and self.popen is not None:
            self.popen.kill()
            self.popen.wait(timeout=10)

    def stop(self, timeout_s: float = 5.0) -> None:
        """SIGTERM, wait, then SIGKILL."""
        if self.popen is not None and self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=timeout_s)
        if self._log is not None:
            self._log.close()
            self._log = None

    def log_text(self, *, own: bool = False) -> str:
        """The log file (``own``: only what this start of the process wrote)."""
        try:
            with self.log_path.open("rb") as f:
                f.seek(self._offset if own else 0)
                return f.read().decode(errors="replace")
        except OSError:
            return ""


def wait_for_line(proc: Proc, needle: str, timeout_s: float) -> None:
    """Wait until ``proc``'s own output has ``needle`` in it; :class:`DemoError` naming its last
    lines if it exits first, or after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if needle in proc.log_text(own=True):
            return
        if not proc.running:
            tail = proc.log_text(own=True).strip().splitlines()[-3:]
            raise DemoError(f"{proc.name} exited at start: {' | '.join(tail) or 'no output'}")
        time.sleep(0.05)
    raise DemoError(f"{proc.name} did not report {needle!r} within {timeout_s:g} s")
