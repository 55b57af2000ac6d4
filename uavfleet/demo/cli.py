"""``uavfleet demo``: a fleet of mock vehicles covering an area on this machine, end to end.

Starts, as separate processes on loopback, N map-sharing daemons (``uavfleet mesh``), N agents
(``uavfleet fly``) and N mock ArduCopters (``uavfleet mock-vehicle``), flies the mission (faster
than real time with ``--time-scale``), shows progress from the flight logs, stops everything
cleanly and writes ``OUT/summary.json``, ``OUT/tracks.png`` and ``OUT/tracks.geojson``. The
faults it can inject are :mod:`uavfleet.demo.faults`; the mission is
:mod:`uavfleet.demo.mission`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sim.mock_vehicle.config import MAX_TIME_SCALE
from uavfleet import policies
from uavfleet.argtypes import float_in, out_folder, positive_float
from uavfleet.demo import faults as fault_language
from uavfleet.demo.config import DEFAULT_AREA, DemoConfig
from uavfleet.demo.errors import DemoError
from uavfleet.demo.faults import parse_faults


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--uavs", type=int, default=3, help="fleet size (default 3)")
    parser.add_argument(
        "--area",
        type=Path,
        default=DEFAULT_AREA,
        help=f"area file: origin JSON, GeoJSON, KML or KMZ (default {DEFAULT_AREA.name})",
    )
    parser.add_argument(
        "--cell-size-m",
        type=positive_float,
        help="cell size of a drawn area (GeoJSON, KML; KML: 10 m)",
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
        # the mock vehicles' own bound; past it an agent's derived timings rounded to 0 s
        "--time-scale",
        type=float_in(0.0, MAX_TIME_SCALE, low_open=True),
        default=3.0,
        help="vehicle s per wall s",
    )
    parser.add_argument("--out", type=out_folder, default=Path("out/demo"), help="output folder")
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
    from uavfleet.demo.mission import run_demo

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
