"""``uavfleet mesh``: run the map-sharing daemon; ``uavfleet mesh status``: show the mesh;
``uavfleet mesh return``: call the fleet (or one vehicle) home and wait until it says so."""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
from pathlib import Path
from typing import Any

from uavfleet.argtypes import float_in, non_negative_int, out_folder, positive_float
from uavfleet.core.errors import UavfleetError
from uavfleet.core.fusion import FusionMap
from uavfleet.fusion import codec
from uavfleet.fusion.config import MeshConfig, SessionError
from uavfleet.fusion.keys import MissionKeys, load_mission_key
from uavfleet.fusion.query import query_bodies
from uavfleet.fusion.session import AsyncSession, build_config

READY_LINE = "mesh daemon ready"

#: Longest wait and lease, s: Zenoh takes them in integer milliseconds, and a larger value (a
#: typo such as 1e300) failed as a config error that status then reported as "no connection".
MAX_WAIT_S = 3600.0
seconds = float_in(0.0, MAX_WAIT_S, low_open=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "action",
        nargs="?",
        choices=("run", "status", "return"),
        default="run",
        help="run the daemon (default), print the mesh status, or command return to base",
    )
    parser.add_argument("--mission", required=True, help="mission name (the key space)")
    parser.add_argument(
        "--listen",
        action="extend",
        nargs="+",
        default=None,
        metavar="ENDPOINT",
        help="zenoh endpoints to listen on (daemon default: tcp/127.0.0.1:7447)",
    )
    parser.add_argument(
        "--connect",
        action="extend",
        nargs="+",
        default=[],
        metavar="ENDPOINT",
        help="zenoh endpoints to connect to (other daemons or vehicles)",
    )
    parser.add_argument("--store", type=out_folder, help="directory for the persisted fused map")
    parser.add_argument("--key-file", type=Path, help="mission key file (hex); signs messages")
    parser.add_argument("--lease-s", type=seconds, default=3.0, help="zenoh link lease, seconds")
    parser.add_argument("--zenoh-config", help="zenoh JSON5 config file, passed through (TLS)")
    parser.add_argument(
        "--multicast-scouting", action="store_true", help="also find nodes by UDP multicast"
    )
    parser.add_argument(
        "--persist-period-s",
        type=positive_float,
        default=1.0,
        help="daemon: persist at most this often",
    )
    parser.add_argument(
        "--snapshot-period-s",
        type=positive_float,
        default=2.0,
        help="daemon: push the full map this often (also whenever a member joins)",
    )
    parser.add_argument(
        "--timeout",
        type=seconds,
        default=None,
        help="status: seconds to wait for answers (default 2); return: for every vehicle to "
        "acknowledge (default 10)",
    )
    parser.add_argument("--json", action="store_true", help="status: print JSON")
    parser.add_argument(
        "--vehicle",
        type=non_negative_int,
        metavar="ID",
        help="return: only this vehicle (default: all)",
    )


def run(args: argparse.Namespace) -> int:
    key = load_mission_key(args.key_file) if args.key_file else None
    codec.check_mission(args.mission)
    if args.timeout is None:
        args.timeout = 10.0 if args.action == "return" else 2.0
    if args.action in ("status", "return"):
        if not args.connect:
            raise UavfleetError(
                f"mesh {args.action} needs --connect ENDPOINT (a daemon or a vehicle)"
            )
        return asyncio.run(_status(args, key) if args.action == "status" else _return(args, key))
    if args.store is None:
        raise UavfleetError("the mesh daemon needs --store DIR for its persisted map")
    return asyncio.run(_daemon(args, key))


def _node(args: argparse.Namespace, key: bytes | None, mode: str, **fields: Any) -> MeshConfig:
    """This command's node of the mission's mesh (a router or a client, never a vehicle)."""
    return MeshConfig(
        mission=args.mission,
        vehicle_id=None,
        connect=tuple(args.connect),
        key=key,
        lease_s=args.lease_s,
        mode=mode,
        zenoh_config_file=args.zenoh_config,
        **fields,
    )


async def _daemon(args: argparse.Namespace, key: bytes | None) -> int:
    from uavfleet.fusion.daemon import DaemonConfig, run_daemon

    config = DaemonConfig(
        mesh=_node(
            args,
            key,
            "router",
            listen=tuple(args.listen or ("tcp/127.0.0.1:7447",)),
            multicast_scouting=args.multicast_scouting,
            snapshot_period_s=args.snapshot_period_s,
        ),
        store=args.store,
        persist_period_s=args.persist_period_s,
    )
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)

    def ready(mesh: Any) -> None:
        print(f"{READY_LINE}: mission {args.mission} node {mesh.node}", flush=True)

    mesh = await run_daemon(config, stop, on_ready=ready)
    print(f"mesh daemon stopped: {json.dumps(mesh.counters)}", flush=True)
    return 0


async def _status(args: argparse.Namespace, key: bytes | None) -> int:
    keys = MissionKeys(args.mission)
    settings = _node(args, key, "client", connect_timeout_s=args.timeout)
    build_config(settings)  # a bad --zenoh-config is its own error, not "no connection"
    try:
        session = await AsyncSession.open(settings)
    except SessionError as exc:
        raise UavfleetError(
            f"no mesh node of mission {args.mission!r} answered on "
            f"{', '.join(args.connect)} within {args.timeout} s (no connection)"
        ) from exc
    try:
        await asyncio.sleep(min(0.2, args.timeout / 4))  # let declarations propagate
        alive = await session.liveliness_get(keys.alive("**"), args.timeout)
        daemons = await session.liveliness_get(keys.daemon("**"), args.timeout)
        infos, bad_infos = await query_bodies(
            session, keys.info(), dict, args.mission, key, args.timeout
        )
        snapshots, bad_snapshots = await query_bodies(
            session, keys.snapshot(), FusionMap, args.mission, key, args.timeout
        )
        rejected = bad_infos + bad_snapshots
    finally:
        await session.close()
    if not (alive or daemons or infos):
        raise UavfleetError(
            f"no mesh node of mission {args.mission!r} answered on "
            f"{', '.join(args.connect)} within {args.timeout} s"
        )
    fused: FusionMap | None = None
    for snap in snapshots:
        if fused is None:
            fused = snap.copy()
        elif snap.shape == fused.shape and snap.num_agents == fused.num_agents:
            fused.merge(snap)
    report = _report(args.mission, alive, daemons, infos, fused, rejected)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print_report(report)
    return 0


async def _return(args: argparse.Namespace, key: bytes | None) -> int:
    """Send RETURN until every targeted vehicle reports a returning (or landed) phase, or the
    timeout; exit 0 when all did, 1 when some did not (they are named)."""
    from uavfleet.fusion.config import MeshError
    from uavfleet.fusion.mesh import Mesh
    from uavfleet.fusion.recall import recall

    config = _node(
        args,
        key,
        "client",
        connect_timeout_s=args.timeout,
        query_timeout_s=min(1.0, args.timeout / 4),
    )
    where = f"mission {args.mission!r} on {', '.join(args.connect)}"
    try:
        mesh = await Mesh.open(config)
    except (SessionError, MeshError) as exc:
        raise UavfleetError(f"mesh return: no connection to {where}: {exc}") from None
    try:
        result = await recall(mesh, args.vehicle, args.timeout, where)
    finally:
        await mesh.close()
    for vid in sorted(result.targets):
        ack = "returning" if vid in result.acknowledged else "no acknowledgement"
        print(f"vehicle {vid}: {ack}")
    if result.missing:
        print(
            f"not acknowledged within {args.timeout} s: {', '.join(map(str, result.missing))}",
            file=sys.stderr,
        )
        return 1
    return 0


def _report(
    mission: str,
    alive: list[str],
    daemons: list[str],
    infos: list[dict[str, Any]],
    fused: FusionMap | None,
    rejected: int,
) -> dict[str, Any]:
    vehicles: dict[str, dict[str, Any]] = {}
    for info in infos:
        for vid, view in info.get("vehicles", {}).items():
            best = vehicles.setdefault(vid, dict(view))
            ago, best_ago = view.get("last_seen_ago_s"), best.get("last_seen_ago_s")
            if ago is not None and (best_ago is None or ago < best_ago):
                vehicles[vid] = dict(view)
        if info.get("vehicle_id") is not None:  # a vehicle knows itself best
            vehicles.setdefault(str(info["vehicle_id"]), {})["last_seen_ago_s"] = 0.0
    for token in alive:
        vid = token.rsplit("/", 1)[-1]
        vehicles.setdefault(vid, {})
    alive_ids = {t.rsplit("/", 1)[-1] for t in alive}
    for vid, view in vehicles.items():
        view["alive"] = vid in alive_ids
    coverage = None
    if fused is not None:
        explored = int(fused.explored.sum())
        coverage = {
            "shape": list(fused.shape),
            "num_agents": fused.num_agents,
            "explored_cells": explored,
            "cells": int(fused.explored.size),
            "explored_fraction": round(explored / fused.explored.size, 4),
        }
    return {
        "mission": mission,
        "vehicles": dict(sorted(vehicles.items(), key=lambda kv: int(kv[0]))),
        "daemons": sorted(d.rsplit("/", 1)[-1] for d in daemons),
        "fused_map": coverage,
        "nodes": {i.get("node", "?"): i.get("counters", {}) for i in infos},
        "rejected_replies": rejected,
    }


def _print_report(report: dict[str, Any]) -> None:
    out = sys.stdout
    vehicles = report["vehicles"]
    n_alive = sum(1 for v in vehicles.values() if v.get("alive"))
    print(
        f"mission {report['mission']}: {n_alive} vehicle(s) alive, "
        f"{len(report['daemons'])} daemon(s) {' '.join(report['daemons'])}",
        file=out,
    )
    print(
        f"{'vehicle':>7}  {'alive':5}  {'last seen':>10}  {'cell':9}  {'claim':9}  "
        f"{'mode':8}  {'battery':>7}",
        file=out,
    )
    for vid, v in vehicles.items():
        ago = v.get("last_seen_ago_s")
        seen = f"{ago:.1f} s ago" if ago is not None else "-"
        cell = tuple(v["cell"]) if v.get("cell") else "-"
        claim = tuple(v["claim"]) if v.get("claim") else "-"
        battery = f"{v['battery_pct']:.0f} %" if v.get("battery_pct") is not None else "-"
        print(
            f"{vid:>7}  {'yes' if v.get('alive') else 'no':5}  {seen:>10}  {cell!s:9}  "
            f"{claim!s:9}  {v.get('mode') or '-':8}  {battery:>7}",
            file=out,
        )
    fm = report["fused_map"]
    if fm is None:
        print("fused map: none received", file=out)
    else:
        print(
            f"fused map {fm['shape'][0]}x{fm['shape'][1]}, {fm['num_agents']} agents: "
            f"{fm['explored_cells']}/{fm['cells']} cells explored "
            f"({100 * fm['explored_fraction']:.1f} %)",
            file=out,
        )
    for node, counters in report["nodes"].items():
        text = " ".join(f"{k}={v}" for k, v in sorted(counters.items()))
        print(f"node {node}: {text}", file=out)
    if report["rejected_replies"]:
        print(f"rejected replies (wrong key or mission): {report['rejected_replies']}", file=out)
