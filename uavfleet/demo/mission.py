"""One demo mission from start to summary: check, start the fleet, supervise it, report.

:func:`run_demo` refuses what cannot work before any process starts (fleet size, time scale, a
policy that does not fit the area), starts the :class:`~uavfleet.demo.fleet.Fleet` (or its
network-namespace variant), injects the timed faults when their vehicle time comes, prints
progress from the flight logs, stops everything and writes the summary and the track files.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from uavfleet.demo.config import MAX_UAVS, DemoConfig
from uavfleet.demo.errors import DemoError
from uavfleet.demo.fleet import Fleet
from uavfleet.demo.procs import Proc, wait_for_line
from uavfleet.demo.report import (
    VehicleLog,
    coverage_of,
    mission_summary,
    read_vehicle_log,
    write_outputs,
)

#: Faults on the mission's clock (since the first vehicle started exploring); the others are the
#: mock vehicles' own, passed on their command lines.
TIMED_FAULTS = ("crash", "mesh-restart", "cut")


def run_demo(cfg: DemoConfig) -> dict[str, Any]:
    """Fly the demo mission; returns the summary (also written to ``OUT/summary.json``)."""
    from uavfleet.geo import load_area

    area = load_area(cfg.area, cell_size_m=cfg.cell_size_m)
    truth = _truth(area, cfg.hidden_obstacles)
    _check_options(cfg)
    starts = area.to_scenario(num_agents=cfg.uavs).starts
    _check_policy(cfg)
    cfg.mission = cfg.mission or f"demo-{os.getpid()}"
    _fresh_out(cfg.out)
    fleet = _make_fleet(cfg, area, starts)
    t0 = time.monotonic()
    gcs = None
    try:
        fleet.start()
        gcs = start_gcs(cfg, fleet) if cfg.gcs else None
        _supervise(cfg, fleet, truth, t0)
    finally:
        fleet.stop()
        if gcs is not None:
            gcs.stop()
    wall = time.monotonic() - t0
    logs = _read_logs(fleet, cfg.uavs)
    summary = mission_summary(
        logs, truth, time_scale=cfg.time_scale, extra=_run_facts(cfg, area, starts, fleet, wall)
    )
    write_outputs(cfg.out, area, logs, summary)
    return summary


def _truth(area: Any, hidden_obstacles: Path | None) -> npt.NDArray[np.bool_]:
    """The obstacles that decide coverage: what the area declares, and what the sensors find."""
    if hidden_obstacles is None:
        return np.asarray(area.obstacles)
    from uavfleet.core.sensing import reachable

    truth = area.obstacles | hidden_cells(area, hidden_obstacles)
    return np.asarray(truth | ~reachable(truth, area.base_cell))  # walled-in cells: uncoverable


def _check_options(cfg: DemoConfig) -> None:
    if not 1 <= cfg.uavs <= MAX_UAVS:
        raise DemoError(f"--uavs must be in 1..{MAX_UAVS}, got {cfg.uavs}")
    if cfg.time_scale <= 0:
        raise DemoError(f"--time-scale must be positive, got {cfg.time_scale}")


def _check_policy(cfg: DemoConfig) -> None:
    """Refuse a policy that does not load or does not fit the area here, once, before any
    process."""
    from uavfleet.onboard.policy_source import load_policy
    from uavfleet.onboard.runner import prepare_grid

    prepare_grid(str(cfg.area), load_policy(cfg.policy), cfg.uavs, cfg.cell_size_m)


def _fresh_out(out: Path) -> None:
    """A fresh start: no flight log, child output or stored map of an earlier run (only what a
    demo writes is removed)."""
    out.mkdir(parents=True, exist_ok=True)
    for pattern in ("logs/uav_*.jsonl", "procs/*_*.log", "procs/agent_*.summary.json"):
        for old in out.glob(pattern):
            old.unlink()
    for old in out.glob("mesh/uav_*"):
        shutil.rmtree(old, ignore_errors=True)


def _make_fleet(cfg: DemoConfig, area: Any, starts: Sequence[tuple[int, int]]) -> Fleet:
    if cfg.isolate == "netns":
        from uavfleet.demo.netns_fleet import NetnsFleet

        return NetnsFleet(cfg, area, starts)
    return Fleet(cfg, area, starts)


def _supervise(cfg: DemoConfig, fleet: Fleet, truth: npt.NDArray[np.bool_], t0: float) -> None:
    """Until every agent has stopped (or the wall-clock bound): inject each timed fault when its
    vehicle time comes, and print progress once a second."""
    timed = sorted(
        (f for f in cfg.faults if f.kind in TIMED_FAULTS), key=lambda f: float(f.at_s or 0.0)
    )
    airborne: float | None = None  # when the first vehicle started exploring (take-off done)
    last_print = 0.0
    while fleet.agents_running:
        now = time.monotonic()
        elapsed = now - t0
        if elapsed > cfg.timeout_s:
            print(f"demo: mission not done within {cfg.timeout_s:g} s; stopping", file=sys.stderr)
            break
        if airborne is None and timed:
            if any(v.first_exploring_wall is not None for v in _read_logs(fleet, cfg.uavs)):
                airborne = now
        flown = 0.0 if airborne is None else (now - airborne) * cfg.time_scale
        while timed and airborne is not None and float(timed[0].at_s or 0.0) <= flown:
            fleet.inject(timed.pop(0))
        if cfg.progress and now - last_print >= 1.0:
            last_print = now
            logs = _read_logs(fleet, cfg.uavs)
            line = _progress_line(
                elapsed * cfg.time_scale, coverage_of(logs, truth), logs, fleet.crashed
            )
            print(line, file=sys.stderr, flush=True)
        time.sleep(0.1)


def _read_logs(fleet: Fleet, uavs: int) -> list[VehicleLog]:
    return [read_vehicle_log(fleet.flight_log(i), i) for i in range(uavs)]


def _progress_line(
    t_s: float, coverage: float, logs: Sequence[VehicleLog], crashed: set[int]
) -> str:
    parts = []
    for v in logs:
        phase = "crashed" if v.vehicle in crashed else v.phase
        parts.append(f"uav{v.vehicle} {phase:<10} {len(v.visits):3d}")
    return f"[{t_s:7.1f} s] coverage {coverage:6.1%} | " + " | ".join(parts)


def _run_facts(
    cfg: DemoConfig, area: Any, starts: Sequence[tuple[int, int]], fleet: Fleet, wall: float
) -> dict[str, Any]:
    """What the summary records of the run itself, beside what the flight logs say."""
    failures = {
        a.name: (a.log_text().strip().splitlines() or ["no output"])[-1]
        for i, a in enumerate(fleet.agents)
        if i not in fleet.crashed and a.returncode not in (0, None)
    }
    return {
        "area": str(cfg.area),
        "policy": cfg.policy,
        "uavs": cfg.uavs,
        "starts": [list(s) for s in starts],
        "base": list(area.base_cell),
        "faults": [f.__dict__ for f in cfg.faults],
        "crashed": sorted(fleet.crashed),
        "demo_wall_s": round(wall, 2),
        "agent_failures": failures,
        "mission": cfg.mission,
        **fleet.report(),
    }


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


def start_gcs(cfg: DemoConfig, fleet: Fleet) -> Proc:
    """``uavfleet gcs`` on the fleet's mesh (every daemon), its URL printed once it serves."""
    from uavfleet.gcs.cli import READY_LINE

    argv = [
        *fleet.command("gcs", "--mission", cfg.mission, "--area", str(cfg.area)),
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
