"""``uavfleet demo``: a fleet of mock vehicles covering an area on this machine, end to end.

Starts, as separate processes on loopback, N map-sharing daemons (``uavfleet mesh``), N agents
(``uavfleet fly``) and N mock ArduCopters (``uavfleet mock-vehicle``), flies the mission (faster
than real time with ``--time-scale``), shows progress from the flight logs, stops everything
cleanly and writes ``OUT/summary.json``, ``OUT/tracks.png`` and ``OUT/tracks.geojson``.

The faults it can inject are :mod:`uavfleet.demo.faults`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet import policies
from uavfleet.argtypes import positive_float
from uavfleet.core.ports import free_ports
from uavfleet.demo import faults as fault_language
from uavfleet.demo.errors import DemoError
from uavfleet.demo.faults import Fault, parse_faults
from uavfleet.demo.procs import Proc, wait_for_line

#: Package data (a link to examples/areas/ in the repository), so an installed wheel finds it.
DEFAULT_AREA = Path(str(resources.files("uavfleet.demo") / "areas" / "demo-field.json"))
MAX_UAVS = 16


# ----------------------------------------------------------------------------- the fleet


@dataclass
class DemoConfig:
    uavs: int = 3
    area: Path = DEFAULT_AREA
    #: Cell size of a drawn area (GeoJSON, KML), over the file's own or the KML default.
    cell_size_m: float | None = None
    policy: str = policies.DEFAULT
    faults: list[Fault] = field(default_factory=list)
    time_scale: float = 3.0
    out: Path = Path("out/demo")
    mission: str = ""
    timeout_s: float = 600.0
    """Wall-clock bound on the whole mission."""
    base_alt_m: float = 20.0
    alt_sep_m: float = 3.0
    progress: bool = True
    patience: int = 5
    lease_s: float = 2.0
    extra_fly_args: list[str] = field(default_factory=list)
    extra_vehicle_args: list[str] = field(default_factory=list)
    """Appended to every mock vehicle's command line (e.g. a slower battery drain)."""
    isolate: str = "none"
    """``netns``: every vehicle a host of its own behind relays (:mod:`uavfleet.demo.netns`)"""
    topology: str = "chain"
    hidden_obstacles: Path | None = None
    """GeoJSON polygons the vehicles' proximity sensors see and the agents are not given."""
    gcs: str | None = None
    """Also start the ground station, serving on this HOST:PORT."""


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

    def _py(self, *args: str) -> list[str]:
        return [sys.executable, "-m", "uavfleet", *args]

    def _daemon(self, i: int) -> Proc:
        cfg = self.cfg
        connect = self.daemon_connect(i)
        argv = self._py(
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
        argv = self._py(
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
        argv = self._py(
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

    def cut(self, fault: Fault) -> None:
        raise DemoError(f"fault cut:{fault.link}: links exist only with --isolate netns")

    def report(self) -> dict[str, Any]:
        """What the summary adds about the fleet's network (nothing on loopback)."""
        return {}

    @property
    def agents_running(self) -> bool:
        return any(a.running for i, a in enumerate(self.agents) if i not in self.crashed)


# ----------------------------------------------------------------------------- progress


def _progress_line(t_s: float, coverage: float, logs: Sequence[Any], crashed: set[int]) -> str:
    parts = []
    for v in logs:
        phase = "crashed" if v.vehicle in crashed else v.phase
        parts.append(f"uav{v.vehicle} {phase:<10} {len(v.visits):3d}")
    return f"[{t_s:7.1f} s] coverage {coverage:6.1%} | " + " | ".join(parts)


def hidden_cells(area: Any, path: str | Path) -> npt.NDArray[np.bool_]:
    """``bool [rows, cols]``: the cells of ``area`` whose centre lies in one of the hidden
    obstacle polygons of ``path`` (the rule the area's own no-fly polygons follow)."""
    from sim.mock_vehicle.proximity import load_obstacles
    from uavfleet.geo import points_in_any

    polygons = [
        [np.array([area.latlon_to_xy_m(lat, lon) for lon, lat in ring]) for ring in polygon]
        for polygon in load_obstacles(path)
    ]
    rows, cols = area.shape
    cells = np.argwhere(np.ones((rows, cols), dtype=bool))
    if not polygons:
        return np.zeros((rows, cols), dtype=bool)
    return points_in_any(area.cells_to_xy_m(cells), polygons).reshape(rows, cols)


def run_demo(cfg: DemoConfig) -> dict[str, Any]:
    """Fly the demo mission; returns the summary (also written to ``OUT/summary.json``)."""
    from uavfleet.demo.report import mission_summary, read_vehicle_log, write_outputs
    from uavfleet.geo import load_area

    area = load_area(cfg.area, cell_size_m=cfg.cell_size_m)
    truth = area.obstacles  # what the area declares, and what the sensors find
    if cfg.hidden_obstacles is not None:
        from uavfleet.core.sensing import reachable

        truth = area.obstacles | hidden_cells(area, cfg.hidden_obstacles)
        truth = truth | ~reachable(truth, area.base_cell)  # walled-in cells cannot be covered
    if not 1 <= cfg.uavs <= MAX_UAVS:
        raise DemoError(f"--uavs must be in 1..{MAX_UAVS}, got {cfg.uavs}")
    if cfg.time_scale <= 0:
        raise DemoError(f"--time-scale must be positive, got {cfg.time_scale}")
    scenario = area.to_scenario(num_agents=cfg.uavs)
    # Refuse a policy that does not load or does not fit the area here, once, before any process.
    from uavfleet.onboard.policy_source import load_policy
    from uavfleet.onboard.runner import prepare_grid

    prepare_grid(str(cfg.area), load_policy(cfg.policy), cfg.uavs, cfg.cell_size_m)
    cfg.mission = cfg.mission or f"demo-{os.getpid()}"
    cfg.out.mkdir(parents=True, exist_ok=True)
    # A fresh start: no flight log, child output or stored map of an earlier run (only what a
    # demo writes is removed).
    for pattern in ("logs/uav_*.jsonl", "procs/*_*.log", "procs/agent_*.summary.json"):
        for old in cfg.out.glob(pattern):
            old.unlink()
    for old in cfg.out.glob("mesh/uav_*"):
        shutil.rmtree(old, ignore_errors=True)
    if cfg.isolate == "netns":
        from uavfleet.demo.netns_fleet import NetnsFleet

        fleet: Fleet = NetnsFleet(cfg, area, scenario.starts)
    else:
        fleet = Fleet(cfg, area, scenario.starts)
    timed = sorted(
        (f for f in cfg.faults if f.kind in ("crash", "mesh-restart", "cut")),
        key=lambda f: float(f.at_s or 0.0),
    )
    t0 = time.monotonic()
    airborne: float | None = None  # when the first vehicle started exploring (take-off done)
    last_print = 0.0
    logs: list[Any] = []
    gcs = None
    try:
        fleet.start()
        gcs = _start_gcs(cfg, fleet) if cfg.gcs else None
        while fleet.agents_running:
            now = time.monotonic()
            elapsed = now - t0
            if elapsed > cfg.timeout_s:
                print(
                    f"demo: mission not done within {cfg.timeout_s:g} s; stopping", file=sys.stderr
                )
                break
            if airborne is None and timed:
                logs = [read_vehicle_log(fleet.flight_log(i), i) for i in range(cfg.uavs)]
                if any(v.first_exploring_wall is not None for v in logs):
                    airborne = now
            flown = 0.0 if airborne is None else (now - airborne) * cfg.time_scale
            while timed and airborne is not None and float(timed[0].at_s or 0.0) <= flown:
                fault = timed.pop(0)
                print(f"demo: fault {fault.kind} on {fault.link or fault.vehicle}", file=sys.stderr)
                if fault.kind == "cut":
                    fleet.cut(fault)
                    continue
                assert fault.vehicle is not None
                if fault.kind == "crash":
                    fleet.crash(fault.vehicle)
                else:
                    fleet.restart_daemon(fault.vehicle)
            if cfg.progress and now - last_print >= 1.0:
                last_print = now
                logs = [read_vehicle_log(fleet.flight_log(i), i) for i in range(cfg.uavs)]
                from uavfleet.demo.report import coverage_of

                line = _progress_line(
                    elapsed * cfg.time_scale, coverage_of(logs, truth), logs, fleet.crashed
                )
                print(line, file=sys.stderr, flush=True)
            time.sleep(0.1)
    finally:
        fleet.stop()
        if gcs is not None:
            gcs.stop()
    wall = time.monotonic() - t0
    logs = [read_vehicle_log(fleet.flight_log(i), i) for i in range(cfg.uavs)]
    failures = {
        a.name: (a.log_text().strip().splitlines() or ["no output"])[-1]
        for i, a in enumerate(fleet.agents)
        if i not in fleet.crashed and a.returncode not in (0, None)
    }
    summary = mission_summary(
        logs,
        truth,
        time_scale=cfg.time_scale,
        extra={
            "area": str(cfg.area),
            "policy": cfg.policy,
            "uavs": cfg.uavs,
            "starts": [list(s) for s in scenario.starts],
            "base": list(area.base_cell),
            "faults": [f.__dict__ for f in cfg.faults],
            "crashed": sorted(fleet.crashed),
            "demo_wall_s": round(wall, 2),
            "agent_failures": failures,
            "mission": cfg.mission,
            **fleet.report(),
        },
    )
    write_outputs(cfg.out, area, logs, summary)
    return summary


def _start_gcs(cfg: DemoConfig, fleet: Fleet) -> Proc:
    """``uavfleet gcs`` on the fleet's mesh (every daemon), its URL printed once it serves."""
    from uavfleet.gcs.cli import READY_LINE

    argv = [
        *fleet._py("gcs", "--mission", cfg.mission, "--area", str(cfg.area)),
        *("--connect", *(f"tcp/127.0.0.1:{p}" for p in fleet.mports)),
        *("--http", str(cfg.gcs), "--lease-s", str(cfg.lease_s)),
        *("--alt-m", str(cfg.base_alt_m), "--alt-sep-m", str(cfg.alt_sep_m)),
    ]
    proc = Proc("ground station", argv, fleet.procs_dir / "gcs.log", fleet.env)
    proc.start()
    wait_for_line(proc, READY_LINE, 30.0)
    url = proc.log_text(own=True).split(f"{READY_LINE}: ", 1)[1].split()[0]
    print(f"demo: ground station at {url}", file=sys.stderr, flush=True)
    return proc


# ----------------------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--uavs", type=int, default=3, help="fleet size (default 3)")
    parser.add_argument(
        "--area",
        type=Path,
        default=DEFAULT_AREA,
        help=f"area file: origin JSON, GeoJSON, KML or KMZ (default {DEFAULT_AREA.name})",
    )
    parser.add_argument(
        "--cell-size-m", type=float, help="cell size of a drawn area (GeoJSON, KML; KML: 10 m)"
    )
    parser.add_argument(
        "--policy",
        default=None,
        help=(
            "policy folder, packaged policy name or baseline:NAME "
            f"(default the packaged {policies.DEFAULT}, else baseline:greedy)"
        ),
    )
    parser.add_argument(
        "--faults", action="append", default=[], help="faults, comma-separated (see below)"
    )
    parser.add_argument(
        "--time-scale", type=positive_float, default=3.0, help="vehicle s per wall s"
    )
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    parser.add_argument("--mission", default="", help="mission name (default demo-PID)")
    parser.add_argument("--timeout-s", type=positive_float, default=600.0, help="wall-clock bound")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument(
        "--isolate",
        choices=("none", "netns"),
        default="none",
        help="netns: each vehicle its own network namespace behind relay routers (root)",
    )
    parser.add_argument(
        "--topology",
        default="chain",
        help="with --isolate netns: chain (two relays), star (one) or a JSON file",
    )
    parser.add_argument(
        "--hidden-obstacles",
        type=Path,
        help="GeoJSON polygons only the vehicles' proximity sensors see (not in the area file)",
    )
    from uavfleet.gcs.cli import http_address

    parser.add_argument(
        "--gcs",
        nargs="?",
        type=lambda text: http_address(text) and text,
        const="127.0.0.1:8765",
        metavar="HOST:PORT",
        help="also serve the ground station page (default address 127.0.0.1:8765); its URL is "
        "printed",
    )
    doc = fault_language.__doc__
    parser.epilog = "Faults" + doc.split("Faults", 1)[1] if doc else None
    parser.formatter_class = argparse.RawDescriptionHelpFormatter


def run(args: argparse.Namespace) -> int:
    policy = args.policy
    if policy is None:
        # The packaged folder itself, so the summary says which copy flew.
        shipped = policies.find(policies.DEFAULT)
        if shipped is not None and (shipped / "policy.pt").exists():
            policy = str(shipped)
        else:
            policy = "baseline:greedy"
            print(
                f"demo: no packaged policy {policies.DEFAULT}; flying baseline:greedy",
                file=sys.stderr,
            )
    cfg = DemoConfig(
        uavs=args.uavs,
        area=args.area,
        cell_size_m=args.cell_size_m,
        policy=policy,
        faults=parse_faults(args.faults, args.uavs),
        time_scale=args.time_scale,
        out=args.out,
        mission=args.mission,
        timeout_s=args.timeout_s,
        progress=not args.quiet,
        isolate=args.isolate,
        topology=args.topology,
        hidden_obstacles=args.hidden_obstacles,
        gcs=args.gcs,
    )
    if cfg.isolate == "netns":
        from uavfleet.demo.netns import Topology, check_namespaces_available

        check_namespaces_available()
        Topology.named(cfg.topology, cfg.uavs)
    elif any(f.kind == "cut" for f in cfg.faults):
        raise DemoError("cut: faults need --isolate netns")
    summary = run_demo(cfg)
    for name, line in summary["agent_failures"].items():
        print(f"demo: {name} failed: {line}", file=sys.stderr)
    brief = {
        k: summary[k]
        for k in (
            "coverage",
            "overlap",
            "mission_time_s",
            "cells_per_vehicle",
            "returned",
            "fallback_decisions",
        )
    }
    print(json.dumps(brief))
    print(
        f"demo: wrote {cfg.out}/summary.json, tracks.png, tracks.geojson, tracks.kml",
        file=sys.stderr,
    )
    return 0 if summary["coverage"] >= 1.0 else 1
