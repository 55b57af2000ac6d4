"""The unknown-terrain and lost-vehicle options of ``uavfleet eval`` and ``uavfleet sim``, defined
once: ``--hidden-obstacles F``, ``--sense-radius R``, ``--lose-uavs K``."""

from __future__ import annotations

import argparse
from typing import Any


def add_terrain_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--hidden-obstacles",
        type=float,
        default=None,
        metavar="F",
        help="share of each map's obstacles not declared before take-off, 0..1 (found by "
        "sensing; default 0, or the suite's own)",
    )
    parser.add_argument(
        "--sense-radius",
        type=int,
        default=None,
        metavar="R",
        help="cells a UAV senses around itself (Chebyshev, >= 1; default 1)",
    )
    parser.add_argument(
        "--lose-uavs",
        type=int,
        default=None,
        metavar="K",
        help="UAVs lost per episode at seeded steps in 10-60 %% of the lower bound (default 0, "
        "or the suite's own)",
    )


def terrain_kwargs(
    args: argparse.Namespace, defaults: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The simulator options these flags give, over ``defaults`` (a suite's conditions), checked
    by :func:`sim.make_options` (a one-line :class:`sim.SimConfigError` when out of range)."""
    import sim

    out = {
        key: value
        for key, value in (defaults or {}).items()
        if key in ("hidden_obstacles", "sense_radius", "lose_uavs")
    }
    for key in ("hidden_obstacles", "sense_radius", "lose_uavs"):
        value = getattr(args, key)
        if value is not None:
            out[key] = value
    sim.make_options(**out)
    return out
