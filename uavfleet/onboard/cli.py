"""``uavfleet fly``: the onboard agent for one vehicle.

Example (one vehicle of three, beside its map-sharing daemon)::

    uavfleet fly --vehicle udpin:127.0.0.1:14550 --id 0 --uavs 3 --mission field1 \\
        --area examples/areas/demo-field.json --policy policies/paper-20x20 \\
        --mesh-daemon tcp/127.0.0.1:7447 --log uav0.jsonl
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uavfleet.argtypes import (
    altitude_m,
    altitude_step_m,
    float_in,
    int_in,
    non_negative_float,
    non_negative_int,
    out_file,
    positive_float,
    positive_int,
)
from uavfleet.core import UavfleetError
from uavfleet.core.atomic import atomic_write_text
from uavfleet.onboard.errors import AgentError
from uavfleet.onboard.flightlog import to_json

if TYPE_CHECKING:
    from uavfleet.onboard.runner import FlyOptions
    from uavfleet.onboard.settings import FlightSummary

#: The flight group's numeric options: flag, type (checks the range), default, help.
_FLIGHT_NUMBERS: tuple[tuple[str, Callable[[str], Any], float, str], ...] = (
    ("--alt-m", altitude_m, 20.0, "altitude of layer 0 above home, m"),
    ("--alt-sep-m", altitude_step_m, 3.0, "altitude step per vehicle id, m"),
    ("--patience", non_negative_int, 5, "decisions without progress before the planner fallback"),
    ("--reserve-pct", float_in(0.0, 100.0), 20.0, "battery to land with"),
    ("--ready-timeout-s", positive_float, 30.0, "wait this long for a ready vehicle"),
    ("--link-timeout-s", positive_float, 5.0, "vehicle silence that counts as link lost"),
    ("--goto-timeout-s", positive_float, 60.0, "longest one-cell hop"),
    ("--wait-s", non_negative_float, 0.5, "pause after a WAIT decision"),
    ("--landing-s", non_negative_float, 20.0, "time a landing takes (battery budget)"),
    ("--target-resend-s", positive_float, 1.0, "re-send a goto target this often"),
    ("--seed", non_negative_int, 0, "seed of sampled decisions"),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--vehicle", required=True, help="MAVLink endpoint, e.g. udpin:127.0.0.1:14550"
    )
    parser.add_argument(
        "--id", type=non_negative_int, required=True, dest="vehicle_id", help="vehicle index 0..N-1"
    )
    parser.add_argument("--uavs", type=positive_int, required=True, help="fleet size N")
    parser.add_argument("--mission", required=True, help="mission name (the mesh key space)")
    parser.add_argument(
        "--area", required=True, help="area file (origin JSON, GeoJSON, KML or KMZ)"
    )
    parser.add_argument(
        "--cell-size-m",
        type=positive_float,
        help="cell size of a drawn area (GeoJSON, KML; KML: 10 m)",
    )
    parser.add_argument(
        "--policy",
        required=True,
        help="policy folder (policy.pt + card.json), packaged policy name (paper-20x20) or "
        "baseline:NAME",
    )
    mesh = parser.add_argument_group("mesh")
    mesh.add_argument("--listen", action="append", default=[], help="Zenoh endpoint to listen on")
    mesh.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to")
    mesh.add_argument("--mesh-daemon", help="the local map-sharing daemon's Zenoh endpoint")
    mesh.add_argument("--mesh-key-file", help="file holding the mission key (signs mesh messages)")
    mesh.add_argument(
        "--lease-s", type=positive_float, default=3.0, help="Zenoh lease (fleet-wide)"
    )
    mesh.add_argument("--zenoh-config", help="Zenoh JSON5 config file, passed through")
    fl = parser.add_argument_group("flight")
    for flag, kind, default, text in _FLIGHT_NUMBERS:
        fl.add_argument(flag, type=kind, default=default, help=text)
    fl.add_argument("--signing-key", help="MAVLink 2 signing key: 64 hex digits or a passphrase")
    fl.add_argument(
        "--source-system", type=int_in(1, 255), default=254, help="our MAVLink system id"
    )
    parser.add_argument("--log", dest="log_path", help="flight log (JSON lines)")
    parser.add_argument(
        "--summary", type=out_file, help="also write the end summary to this JSON file"
    )


def options_from(args: argparse.Namespace) -> FlyOptions:
    from uavfleet.fusion.config import MeshConfig
    from uavfleet.onboard.battery import BatteryConfig
    from uavfleet.onboard.runner import FlyOptions
    from uavfleet.onboard.settings import FlightSettings

    if not 0 <= args.vehicle_id < args.uavs:
        raise UavfleetError(
            f"--id {args.vehicle_id} must be in 0..{args.uavs - 1} for --uavs {args.uavs}"
        )
    key = None
    if args.mesh_key_file:
        try:
            key = Path(args.mesh_key_file).read_bytes().strip()
        except OSError as exc:
            raise UavfleetError(
                f"cannot read the mesh key {args.mesh_key_file}: {exc.strerror}"
            ) from None
    signing = None
    if args.signing_key is not None:  # an empty key (an unset variable) is refused, not unsigned
        from uavfleet.mavlink import signing_key_from_text

        signing = signing_key_from_text(args.signing_key)
    return FlyOptions(
        vehicle=args.vehicle,
        vehicle_id=args.vehicle_id,
        num_agents=args.uavs,
        area=args.area,
        cell_size_m=args.cell_size_m,
        policy=args.policy,
        mesh=MeshConfig(
            mission=args.mission,
            vehicle_id=None,
            listen=args.listen,
            connect=[*args.connect, *([args.mesh_daemon] if args.mesh_daemon else [])],
            key=key,
            lease_s=args.lease_s,
            zenoh_config_file=args.zenoh_config,
        ),
        log_path=args.log_path,
        signing_key=signing,
        source_system=args.source_system,
        patience=args.patience,
        target_resend_s=args.target_resend_s,
        flight=FlightSettings(
            base_alt_m=args.alt_m,
            alt_separation_m=args.alt_sep_m,
            ready_timeout_s=args.ready_timeout_s,
            link_timeout_s=args.link_timeout_s,
            goto_timeout_s=args.goto_timeout_s,
            wait_s=args.wait_s,
            seed=args.seed,
        ),
        battery=BatteryConfig(reserve_pct=args.reserve_pct, landing_s=args.landing_s),
    )


def _check_writable(path: Path) -> None:
    """The summary is written when the flight ends: a folder it cannot be written into is
    refused before take-off (its parents are made, as the flight log's are)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise UavfleetError(f"--summary {path}: cannot write into {path.parent}")


async def _fly_until_stopped(options: FlyOptions) -> FlightSummary:
    """Fly; SIGTERM cancels the mission like Ctrl-C does (the agent then hands the vehicle to
    its autopilot's return to launch)."""
    from uavfleet.onboard.runner import fly

    task = asyncio.ensure_future(fly(options))
    loop = asyncio.get_running_loop()
    with contextlib.suppress(NotImplementedError, RuntimeError):
        loop.add_signal_handler(signal.SIGTERM, task.cancel)
    try:
        return await task
    except asyncio.CancelledError:
        raise KeyboardInterrupt from None


def run(args: argparse.Namespace) -> int:
    # Batch-1 inference is fastest on one thread; torch reads this when the runtime imports it.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    options = options_from(args)
    if args.summary:
        _check_writable(args.summary)
    try:
        summary = asyncio.run(_fly_until_stopped(options))
    except AgentError as exc:
        # The mission ran and failed (no vehicle answered, a refused arm or take-off, a lost
        # hop): status 1, where bad input before it is 2.
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if args.summary:
        atomic_write_text(Path(args.summary), to_json(summary.to_dict()) + "\n")
    print(
        f"vehicle {summary.vehicle}: {summary.cells_visited} cells, {summary.new_cells} new, "
        f"coverage {summary.coverage:.0%}, returned ({summary.return_reason}), "
        f"landed at base: {summary.landed_at_base}",
        file=sys.stderr,
    )
    return 0 if summary.landed else 1
