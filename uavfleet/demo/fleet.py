"""The demo's fleet on this machine: per vehicle a map-sharing daemon, an agent and a mock vehicle.

Each is a process of its own on loopback (``uavfleet mesh``, ``uavfleet fly``,
``uavfleet mock-vehicle``); :class:`Fleet` builds their command lines, starts them in order
(daemons, then agents, then the vehicles once every agent has loaded its policy), applies the
timed faults and stops them. :class:`~uavfleet.demo.netns_fleet.NetnsFleet` puts each vehicle on
a host of its own. The mission around it is :mod:`uavfleet.demo.mission`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uavfleet.core.ports import free_ports
from uavfleet.demo.config import DemoConfig
from uavfleet.demo.errors import DemoError
from uavfleet.demo.faults import Fault
from uavfleet.demo.procs import Proc, wait_for_line


class Fleet:
    """The demo's processes: daemons, agents, mock vehicles (one of each per UAV)."""

    def __init__(self, cfg: DemoConfig, area: Any, starts: Sequence[tuple[int, int]]) -> None:
        self.cfg = cfg
        self.area = area
        self.starts = list(starts)
        n = cfg.uavs
        self.vports = free_ports(n, socket.SOCK_DGRAM)
        self.mports = free_ports(n, socket.SOCK_STREAM)
        self.out = cfg.out
        self.logs_dir = self.out / "logs"
        self.procs_dir = self.out / "procs"
        for d in (self.logs_dir, self.procs_dir):
            d.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ)
        env.setdefault("MAVLINK20", "1")
        env["OMP_NUM_THREADS"] = "1"  # one inference thread per agent (see STACK.md)
        env["PYTHONUNBUFFERED"] = "1"
        self.env = env
        self.daemons = [self._daemon(i) for i in range(n)]
        self.agents = [self._agent(i) for i in range(n)]
        self.mocks = [self._mock(i) for i in range(n)]
        self.crashed: set[int] = set()

    def flight_log(self, i: int) -> Path:
        return self.logs_dir / f"uav_{i}.jsonl"

    def command(self, *args: str) -> list[str]:
        """A ``uavfleet`` command line run by this Python."""
        return [sys.executable, "-m", "uavfleet", *args]

    def _daemon(self, i: int) -> Proc:
        cfg = self.cfg
        connect = self.daemon_connect(i)
        argv = self.command(
            "mesh",
            "--mission",
            cfg.mission,
            "--listen",
            f"tcp/127.0.0.1:{self.mports[i]}",
            "--store",
            str(self.out / "mesh" / f"uav_{i}"),
            "--lease-s",
            str(cfg.lease_s),
            *(["--connect", *connect] if connect else []),
        )
        return Proc(
            f"mesh daemon {i}", self.host(i, argv), self.procs_dir / f"mesh_{i}.log", self.env
        )

    def _agent(self, i: int) -> Proc:
        cfg, x = self.cfg, self.cfg.time_scale
        argv = self.command(
            "fly",
            "--vehicle",
            f"udpin:127.0.0.1:{self.vports[i]}",
            "--id",
            str(i),
            "--uavs",
            str(cfg.uavs),
            "--mission",
            cfg.mission,
            "--area",
            str(cfg.area),
            *(["--cell-size-m", repr(cfg.cell_size_m)] if cfg.cell_size_m is not None else []),
            "--policy",
            cfg.policy,
            "--mesh-daemon",
            f"tcp/127.0.0.1:{self.mports[i]}",
            "--lease-s",
            str(cfg.lease_s),
            "--log",
            str(self.flight_log(i)),
            "--summary",
            str(self.procs_dir / f"agent_{i}.summary.json"),
            "--alt-m",
            str(cfg.base_alt_m),
            "--alt-sep-m",
            str(cfg.alt_sep_m),
            "--patience",
            str(cfg.patience),
            # The agent's pauses and time budgets are in its own (wall) seconds: scale them.
            "--wait-s",
            f"{0.5 / x:.4f}",
            "--landing-s",
            f"{25.0 / x:.3f}",
            "--goto-timeout-s",
            f"{max(10.0, 120.0 / x):.1f}",
            "--link-timeout-s",
            f"{max(2.0, 5.0 / x):.2f}",
            "--target-resend-s",
            f"{min(1.0, 1.0 / x):.3f}",
            *cfg.extra_fly_args,
        )
        return Proc(f"agent {i}", self.host(i, argv), self.procs_dir / f"agent_{i}.log", self.env)

    def _mock(self, i: int) -> Proc:
        cfg = self.cfg
        lat, lon = self.area.cell_to_latlon(self.starts[i])
        argv = self.command(
            "mock-vehicle",
            "--out",
            f"udpout:127.0.0.1:{self.vports[i]}",
            f"--home={lat:.8f},{lon:.8f},584",  # '=': a southern latitude starts with '-'
            "--sysid",
            str(i + 1),
            "--time-scale",
            str(cfg.time_scale),
            "--seed",
            str(i),
        )
        if cfg.hidden_obstacles is not None:
            argv += ["--obstacles", str(cfg.hidden_obstacles)]
        argv += cfg.extra_vehicle_args
        for f in cfg.faults:
            if f.vehicle not in (None, i):
                continue
            if f.kind == "loss":
                argv += ["--loss-in", str(f.value), "--loss-out", str(f.value)]
            elif f.kind == "battery":
                argv += ["--battery-start", str(f.value)]
            elif f.kind == "battery-failsafe":
                argv += ["--battery-failsafe-at", str(f.at_s)]
            elif f.kind == "outage":
                argv += ["--outage", f"{f.at_s}:{f.duration_s}"]
        return Proc(
            f"mock vehicle {i}", self.host(i, argv), self.procs_dir / f"mock_{i}.log", self.env
        )

    def daemon_connect(self, i: int) -> list[str]:
        """Every daemon connects to the ones started before it: a full mesh of routers."""
        return [f"tcp/127.0.0.1:{p}" for p in self.mports[:i]]

    def host(self, i: int, argv: list[str]) -> list[str]:
        """Vehicle ``i``'s command line as it runs on its host (here: this one)."""
        return argv

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        for d in self.daemons:
            d.start()
        for d in self.daemons:
            wait_for_line(d, "mesh daemon ready", 30.0)
        for a in self.agents:
            a.start()
        # Power the vehicles up once every agent has loaded its policy and is listening, so the
        # mock vehicles' own clocks (their fault times) start with the mission.
        deadline = time.monotonic() + 60.0
        for i, a in enumerate(self.agents):
            while not self._agent_started(i):
                if not a.running:
                    tail = (a.log_text().strip().splitlines() or ["no output"])[-1]
                    raise DemoError(f"{a.name} exited at start: {tail}")
                if time.monotonic() > deadline:
                    raise DemoError(f"{a.name} did not start within 60 s")
                time.sleep(0.05)
        for m in self.mocks:
            m.start()

    def _agent_started(self, i: int) -> bool:
        path = self.flight_log(i)
        return path.exists() and '"event": "start"' in path.read_text(errors="replace")

    def stop(self) -> None:
        for group in (self.agents, self.mocks, self.daemons):
            for p in group:
                if p.running:
                    with contextlib.suppress(ProcessLookupError):
                        p.popen.send_signal(signal.SIGTERM)  # type: ignore[union-attr]
            for p in group:
                p.stop()

    def crash(self, i: int) -> None:
        """The whole vehicle is lost: autopilot, companion computer (agent) and its daemon."""
        self.crashed.add(i)
        for p in (self.mocks[i], self.agents[i], self.daemons[i]):
            p.kill()

    def restart_daemon(self, i: int) -> None:
        old = self.daemons[i]
        old.kill()
        old.stop()
        time.sleep(1.0)
        fresh = self._daemon(i)
        fresh.start()
        self.daemons[i] = fresh
        wait_for_line(fresh, "mesh daemon ready", 30.0)

    def inject(self, fault: Fault) -> None:
        """Apply one timed fault (crash, mesh-restart, cut) now."""
        print(f"demo: fault {fault.kind} on {fault.link or fault.vehicle}", file=sys.stderr)
        if fault.kind == "cut":
            self.cut(fault)
            return
        assert fault.vehicle is not None
        if fault.kind == "crash":
            self.crash(fault.vehicle)
        else:
            self.restart_daemon(fault.vehicle)

    def cut(self, fault: Fault) -> None:
        raise DemoError(f"fault cut:{fault.link}: links exist only with --isolate netns")

    def report(self) -> dict[str, Any]:
        """What the summary adds about the fleet's network (nothing on loopback)."""
        return {}

    @property
    def agents_running(self) -> bool:
        return any(a.running for i, a in enumerate(self.agents) if i not in self.crashed)
