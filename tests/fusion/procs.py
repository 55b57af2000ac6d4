"""Run mesh nodes and daemons as separate OS processes for the loopback tests."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

from uavfleet.core.fusion import FusionMap

ROOT = Path(__file__).resolve().parents[2]


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


class Proc:
    """A child process whose stdout lines are read by a thread into a queue."""

    def __init__(self, argv: list[str], name: str) -> None:
        self.name = name
        self._stderr = tempfile.TemporaryFile(mode="w+")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen(
            argv,
            cwd=ROOT,
            env=env,
            text=True,
            bufsize=1,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
        )
        self._lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self._lines.put(line.rstrip("\n"))
        self._lines.put(None)

    def stderr_tail(self) -> str:
        self._stderr.seek(0)
        return self._stderr.read()[-3000:]

    def expect(self, prefix: str, timeout_s: float = 15.0) -> str:
        while True:
            try:
                line = self._lines.get(timeout=timeout_s)
            except queue.Empty:
                raise AssertionError(
                    f"{self.name}: no {prefix!r} within {timeout_s} s\n{self.stderr_tail()}"
                ) from None
            if line is None:
                raise AssertionError(f"{self.name} exited, wanted {prefix!r}\n{self.stderr_tail()}")
            if line.startswith(prefix):
                return line

    def send(self, line: str) -> None:
        assert self.p.stdin is not None
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait(timeout=10)

    def terminate(self, timeout_s: float = 10.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
        try:
            return self.p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.p.kill()
            raise

    def close(self) -> None:
        if self.p.poll() is None:
            try:
                self.send("quit")
                self.p.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.kill()
        for f in (self.p.stdin, self.p.stdout):
            if f is not None:
                f.close()
        self._stderr.close()


class Node(Proc):
    """A vehicle mesh node (tests/fusion/mesh_node.py)."""

    def __init__(self, name: str, *args: str) -> None:
        super().__init__([sys.executable, "-m", "tests.fusion.mesh_node", *args], name)
        self.expect("ready")

    def visit(self, *cells: tuple[int, int]) -> None:
        self.send("visit " + " ".join(f"{r} {c}" for r, c in cells))
        self.expect("visited")

    def info(self) -> dict[str, Any]:
        self.send("info")
        info: dict[str, Any] = json.loads(self.expect("info ").split(" ", 1)[1])
        return info

    def members(self) -> set[int]:
        """Vehicles whose liveliness token this node sees."""
        return {int(v) for v, view in self.info()["vehicles"].items() if view["alive"]}

    def claim(self, cell: tuple[int, int], priority: int = 0) -> bool:
        self.send(f"claim {cell[0]} {cell[1]} {priority}")
        return self.expect("claimed ").endswith("1")

    def dump(self, path: Path) -> FusionMap:
        self.send(f"dump {path}")
        self.expect("dumped")
        return FusionMap.decode(path.read_bytes())


class Daemon(Proc):
    """``uavfleet mesh`` (the router daemon) in its own process."""

    def __init__(self, name: str, *args: str) -> None:
        super().__init__([sys.executable, "-m", "uavfleet", "mesh", *args], name)
        self.expect("mesh daemon ready")

    def close(self) -> None:
        self.terminate()  # the daemon stops on SIGTERM, not on stdin
        super().close()
