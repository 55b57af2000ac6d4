"""The one way uavfleet reaches Ray: import it (or say how to install it), join or start a cluster.

Ray is an optional extra (``pip install 'uavfleet[ray]'``); only ``--engine ray`` imports it. A
caller that finds Ray already initialized (a test's shared instance, a notebook) reuses it and
leaves it running; otherwise this module connects to ``address`` or starts a small local instance,
and shuts it down when the work is done.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from types import ModuleType
from typing import Any

from uavfleet.core.errors import UavfleetError

ENGINES = ("local", "ray")
"""``--engine`` choices: this machine's processes, or Ray tasks and actors."""


class RayUnavailable(UavfleetError):
    """``--engine ray`` without Ray installed, or a cluster that cannot be reached."""


def add_engine_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="local",
        help=f"where the {what} run: this machine's processes (default) or Ray tasks",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="a running Ray cluster (HOST:PORT or 'auto'); default: start a local instance",
    )


def check_engine(engine: str, address: str | None) -> None:
    """A one-line error for an engine name or an address that does not fit it."""
    if engine not in ENGINES:
        raise UavfleetError(f"--engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if address is not None and engine != "ray":
        raise UavfleetError("--ray-address needs --engine ray")
    if address is not None and not address.strip():
        raise UavfleetError("--ray-address is empty")


def import_ray() -> ModuleType:
    try:
        import ray
    except ImportError:
        raise RayUnavailable(
            "--engine ray needs Ray: pip install 'uavfleet[ray]' (or 'ray==2.60.0')"
        ) from None
    return ray


def local_init_kwargs(num_cpus: int | None) -> dict[str, Any]:
    """How a local instance starts: few CPUs, no dashboard, workers' logs kept off the terminal."""
    return {
        "num_cpus": num_cpus or os.cpu_count() or 1,
        "include_dashboard": False,
        "log_to_driver": False,
        "configure_logging": False,
    }


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[ModuleType]:
    """Ray, initialized: reused if it already is, else joined at ``address`` (``auto`` or
    ``HOST:PORT``) or started locally with ``num_cpus``; shut down on exit if started here."""
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    try:
        if address:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        else:
            ray.init(**local_init_kwargs(num_cpus))
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"the Ray cluster at {address!r}" if address else "a local Ray instance"
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RayUnavailable(f"cannot start or reach {where}: {first}") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def engine_session(
    engine: str, address: str | None, num_cpus: int | None
) -> AbstractContextManager[Any]:
    """One Ray session around a command's several runs (``eval --sweep``); nothing locally."""
    check_engine(engine, address)
    return ray_session(address, num_cpus) if engine == "ray" else nullcontext()
