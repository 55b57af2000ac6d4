"""``uavfleet mock-vehicle``: run one or more mock ArduCopters from the command line.

    uavfleet mock-vehicle --out udpout:127.0.0.1:14550 --home -35.3632,149.1652,584 --sysid 1
    uavfleet mock-vehicle --out udpout:127.0.0.1:14550 --count 3 --time-scale 5 --loss-out 0.1

With ``--count K`` the vehicles get system ids N..N+K-1 and ports P..P+K-1. Each prints one line
``mock-vehicle sysid=N endpoint=... local=HOST:PORT`` on stdout when it is up. SIGINT/SIGTERM (or
``--duration``) stops them cleanly.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import re
import signal
import sys

from sim.mock_vehicle import (
    DEFAULT_HOME,
    Faults,
    MockVehicle,
    MockVehicleConfig,
    MockVehicleError,
    run_fleet,
)
from sim.mock_vehicle.config import MAX_TIME_SCALE
from sim.mock_vehicle.proximity import load_obstacles
from uavfleet.argtypes import (
    float_in,
    int_in,
    non_negative_float,
    non_negative_int,
    positive_float,
    probability,
)
from uavfleet.mavlink.endpoint import Endpoint
from uavfleet.mavlink.errors import MavlinkError
from uavfleet.mavlink.link import signing_key_from_text


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"wants LAT,LON[,ALT], got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"wants numbers LAT,LON[,ALT], got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"wants finite numbers, got {text!r}")
    lat, lon = values[0], values[1]
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
        raise argparse.ArgumentTypeError(
            f"{lat:g},{lon:g} is not a latitude in (-90, 90) and a longitude in [-180, 180]"
        )
    return (lat, lon, values[2] if len(values) == 3 else 0.0)


def _window(text: str) -> tuple[float, float]:
    start, sep, duration = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"wants START:DURATION in seconds, got {text!r}")
    return _seconds(start, text), _seconds(duration, text)


def _open_window(text: str) -> tuple[float, float | None]:
    start, sep, duration = text.partition(":")
    return _seconds(start, text), (_seconds(duration, text) if sep else None)


def _seconds(part: str, text: str) -> float:
    try:
        return non_negative_float(part)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"wants START[:DURATION] in seconds >= 0, got {text!r}"
        ) from None


percent = float_in(0.0, 100.0)


#: Negative numbers and comma lists of them (``-35.36,149.17``) are values, not options.
_NEGATIVE_VALUE = re.compile(r"^-\d*\.?\d+(,-?\d*\.?\d+)*$")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # argparse takes "--home -35.36,149.17" (a southern home) for an unknown option; widen its
    # negative-number test so the value is read as one. ``--home=-35.36,149.17`` works anyway.
    if hasattr(parser, "_negative_number_matcher"):
        parser._negative_number_matcher = _NEGATIVE_VALUE
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--out",
        help="send to a ground station/agent (default udpout:127.0.0.1:14550); udpout: or tcp:",
    )
    where.add_argument("--listen", help="listen instead: udpin:HOST:PORT or tcpin:HOST:PORT")
    parser.add_argument(
        "--home",
        type=_home,
        default=DEFAULT_HOME,
        help="LAT,LON[,ALT_AMSL] (default ArduPilot CMAC)",
    )
    parser.add_argument("--sysid", type=int_in(1, 254), default=1, help="MAVLink system id")
    parser.add_argument(
        "--count", type=int_in(1, 250), default=1, help="vehicles to run (ids and ports +1 each)"
    )
    parser.add_argument(
        "--time-scale",
        type=float_in(0.0, MAX_TIME_SCALE, low_open=True),
        default=1.0,
        help="simulated s per wall s",
    )
    parser.add_argument(
        "--cruise-speed", type=positive_float, default=5.0, help="m/s (WPNAV_SPEED)"
    )
    parser.add_argument("--climb-rate", type=positive_float, default=2.5, help="m/s")
    parser.add_argument("--accel", type=positive_float, default=3.0, help="m/s^2")
    parser.add_argument(
        "--rtl-alt", type=positive_float, default=15.0, help="RTL altitude, m above home"
    )
    parser.add_argument(
        "--battery-drain-per-s", type=non_negative_float, default=0.05, help="%% per s armed"
    )
    parser.add_argument(
        "--battery-drain-per-m", type=non_negative_float, default=0.005, help="%% per m flown"
    )
    parser.add_argument(
        "--battery-failsafe-pct", type=percent, default=20.0, help="RTL below this %%"
    )
    parser.add_argument(
        "--battery-start",
        type=float_in(0.0, 100.0, low_open=True),
        default=100.0,
        help="initial charge, %%",
    )
    parser.add_argument("--signing-key", help="MAVLink 2 signing: 64 hex digits or a passphrase")
    parser.add_argument(
        "--seed", type=non_negative_int, default=None, help="seed for packet-loss draws"
    )
    parser.add_argument(
        "--duration",
        type=non_negative_float,
        default=0.0,
        help="stop after S wall seconds (0: run)",
    )
    parser.add_argument(
        "--obstacles",
        help="GeoJSON polygons the proximity sensor sees (OBSTACLE_DISTANCE) and the collision "
        "guard keeps the vehicle out of; not given to the agents",
    )
    parser.add_argument(
        "--proximity-range",
        type=float_in(0.0, 655.0, low_open=True),
        default=40.0,
        help="proximity sensor range, m",
    )
    faults = parser.add_argument_group("faults (times in simulated seconds since start)")
    faults.add_argument("--loss-in", type=probability, default=0.0, help="drop P of incoming")
    faults.add_argument("--loss-out", type=probability, default=0.0, help="drop P of outgoing")
    faults.add_argument(
        "--latency-ms", type=non_negative_float, default=0.0, help="added one-way delay (wall)"
    )
    faults.add_argument(
        "--outage", type=_window, action="append", default=[], help="START:DURATION, link silent"
    )
    faults.add_argument("--gps-loss", type=_open_window, help="START[:DURATION] without a GPS fix")
    faults.add_argument(
        "--battery-failsafe-at", type=non_negative_float, help="battery failsafe (RTL) at T"
    )
    faults.add_argument("--crash-at", type=non_negative_float, help="stop answering entirely at T")


def build_configs(args: argparse.Namespace) -> list[MockVehicleConfig]:
    """One config per vehicle from the parsed options; raises MockVehicleError on bad values."""
    if args.count < 1 or args.count > 250:
        raise MockVehicleError(f"--count must be in 1..250, got {args.count}")
    if args.sysid + args.count - 1 > 254:
        raise MockVehicleError(f"--sysid {args.sysid} --count {args.count} exceeds system id 254")
    text = args.listen if args.listen is not None else (args.out or "udpout:127.0.0.1:14550")
    try:
        base = Endpoint.parse(text)
        # An empty --signing-key (an unset variable) is refused, never read as "unsigned".
        key = None if args.signing_key is None else signing_key_from_text(args.signing_key)
    except MavlinkError as exc:
        raise MockVehicleError(str(exc)) from None
    if base.kind == "serial":
        raise MockVehicleError("the mock vehicle needs a network endpoint, not a serial device")
    wants_listen = args.listen is not None
    if wants_listen != base.listens:
        flag = "--listen" if wants_listen else "--out"
        raise MockVehicleError(
            f"{flag} {text}: use udpin:/tcpin: with --listen, udpout:/tcp: with --out"
        )
    if args.count > 1 and base.port == 0:
        raise MockVehicleError("--count needs an explicit port (consecutive ports per vehicle)")
    if base.port + args.count - 1 > 65535:
        raise MockVehicleError(f"ports {base.port}..{base.port + args.count - 1} exceed 65535")
    faults = Faults(
        loss_in=args.loss_in,
        loss_out=args.loss_out,
        latency_ms=args.latency_ms,
        outages=tuple(args.outage),
        gps_loss=args.gps_loss,
        battery_failsafe_at=args.battery_failsafe_at,
        crash_at=args.crash_at,
    )
    obstacles = None if args.obstacles is None else load_obstacles(args.obstacles)
    configs = []
    for i in range(args.count):
        endpoint = str(base.with_port(base.port + i) if base.port else base)
        configs.append(
            MockVehicleConfig(
                sysid=args.sysid + i,
                home=args.home,
                out=None if wants_listen else endpoint,
                listen=endpoint if wants_listen else None,
                time_scale=args.time_scale,
                cruise_speed_m_s=args.cruise_speed,
                accel_m_s2=args.accel,
                climb_rate_m_s=args.climb_rate,
                rtl_alt_m=args.rtl_alt,
                battery_start_pct=args.battery_start,
                battery_drain_pct_per_s=args.battery_drain_per_s,
                battery_drain_pct_per_m=args.battery_drain_per_m,
                battery_failsafe_pct=args.battery_failsafe_pct,
                signing_key=key,
                faults=faults,
                seed=None if args.seed is None else args.seed + i,
                obstacles=obstacles,
                proximity_range_m=args.proximity_range,
            )
        )
    return configs


def _announce(vehicle: MockVehicle) -> None:
    host, port = vehicle.local_address or ("", 0)
    print(
        f"mock-vehicle sysid={vehicle.config.sysid} endpoint={vehicle.config.endpoint} "
        f"local={host}:{port}",
        flush=True,
    )


async def _serve(configs: list[MockVehicleConfig], duration_s: float) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    timer = loop.call_later(duration_s, stop.set) if duration_s > 0 else None
    try:
        await run_fleet(configs, stop, on_started=_announce)
    finally:
        if timer is not None:
            timer.cancel()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.remove_signal_handler(sig)


def run(args: argparse.Namespace) -> int:
    configs = build_configs(args)
    asyncio.run(_serve(configs, args.duration))
    print("mock-vehicle stopped", file=sys.stderr, flush=True)
    return 0
