"""``uavfleet gcs``: the ground station, a local web page over the mission's mesh or over
flight logs.

Live, beside a fleet (the mesh of mission ``field1``, reached through a daemon)::

    uavfleet gcs --mission field1 --connect tcp/127.0.0.1:7447 \\
        --area examples/areas/demo-field.json --http 127.0.0.1:8765

Replayed, from the logs ``uavfleet fly --log`` wrote::

    uavfleet gcs --replay out/demo/logs/uav_*.jsonl
"""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import signal
import sys
from pathlib import Path

from uavfleet.argtypes import altitude_m, altitude_step_m, positive_float
from uavfleet.core.errors import UavfleetError

READY_LINE = "ground station ready"
DEFAULT_HTTP = "127.0.0.1:8765"


def http_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (an IP address; IPv6 in brackets) to bind the web server to."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    try:
        ipaddress.ip_address(host)
        number = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"wants HOST:PORT with an IP address, e.g. {DEFAULT_HTTP}, got {text!r}"
        ) from None
    if not sep or not 1 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 1..65535, got {text!r}")
    return host, number


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mission", help="live: the mission name (the mesh key space)")
    parser.add_argument(
        "--connect",
        action="extend",
        nargs="+",
        default=[],
        metavar="ENDPOINT",
        help="live: Zenoh endpoints of the mesh (a daemon or a vehicle), e.g. tcp/127.0.0.1:7447",
    )
    parser.add_argument(
        "--area", type=Path, help="the area file the fleet flies (replay: default, the logs' own)"
    )
    parser.add_argument(
        "--replay", nargs="+", type=Path, metavar="LOG", help="replay these flight logs instead"
    )
    parser.add_argument("--mission-key-file", type=Path, help="live: the mission key file")
    parser.add_argument(
        "--http",
        type=http_address,
        default=http_address(DEFAULT_HTTP),
        metavar="HOST:PORT",
        help=f"where the page is served (default {DEFAULT_HTTP}, loopback only)",
    )
    parser.add_argument(
        "--tiles", help="optional map tile URL with {z}/{x}/{y} (default: no tiles, a plain grid)"
    )
    parser.add_argument("--lease-s", type=positive_float, default=3.0, help="Zenoh link lease, s")
    parser.add_argument("--zenoh-config", help="Zenoh JSON5 config file, passed through (TLS)")
    parser.add_argument(
        "--alt-m", type=altitude_m, default=20.0, help="the fleet's layer 0 altitude (as fly)"
    )
    parser.add_argument(
        "--alt-sep-m", type=altitude_step_m, default=3.0, help="the fleet's altitude step (as fly)"
    )


def run(args: argparse.Namespace) -> int:
    from uavfleet.gcs.replay import Replay
    from uavfleet.geo import load_area

    if args.tiles is not None and not args.tiles.startswith(("http://", "https://")):
        raise UavfleetError(f"--tiles must be an http(s) URL with {{z}}/{{x}}/{{y}}: {args.tiles}")
    area = load_area(args.area) if args.area is not None else None
    if args.replay:
        if args.connect or args.mission:
            raise UavfleetError("--replay shows logs; it takes no --mission or --connect")
        return asyncio.run(_serve(args, Replay(args.replay, area)))
    if not args.mission or not args.connect:
        raise UavfleetError("gcs needs --mission and --connect ENDPOINT (or --replay LOG...)")
    if area is None:
        raise UavfleetError("gcs needs --area FILE: the area the fleet flies")
    return asyncio.run(_live(args, area))


async def _live(args: argparse.Namespace, area: object) -> int:
    from uavfleet.fusion.config import MeshConfig, MeshError, SessionError
    from uavfleet.fusion.keys import load_mission_key
    from uavfleet.gcs.live import Altitudes, LiveFeed

    key = load_mission_key(args.mission_key_file) if args.mission_key_file else None
    config = MeshConfig(
        mission=args.mission,
        vehicle_id=None,
        connect=tuple(args.connect),
        key=key,
        lease_s=args.lease_s,
        mode="client",
        zenoh_config_file=args.zenoh_config,
    )
    feed = LiveFeed(area, config, Altitudes(args.alt_m, args.alt_sep_m))  # type: ignore[arg-type]
    try:
        await feed.open()
    except (SessionError, MeshError) as exc:
        where = ", ".join(args.connect)
        raise UavfleetError(
            f"gcs: no connection to mission {args.mission!r} on {where}: {exc}"
        ) from None
    try:
        return await _serve(args, feed)
    finally:
        await feed.close()


async def _serve(args: argparse.Namespace, source: object) -> int:
    from uavfleet.gcs.live import LiveFeed
    from uavfleet.gcs.server import Station, serve

    host, port = args.http
    station = Station(source, host, port, tiles=args.tiles)  # type: ignore[arg-type]
    if isinstance(source, LiveFeed):
        source.on_change(station.changed.set)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)

    def ready() -> None:
        if not ipaddress.ip_address(host).is_loopback:
            print(
                f"gcs: serving on {host}, not loopback: anyone who reaches it sees the fleet "
                "(commands still need the token)",
                file=sys.stderr,
            )
        print(f"{READY_LINE}: {station.url}", flush=True)
        print(f"command token: {station.token}", flush=True)

    try:
        await serve(station, stop, ready)
    except OSError as exc:
        raise UavfleetError(f"gcs: cannot serve on {host}:{port}: {exc.strerror}") from None
    return 0
