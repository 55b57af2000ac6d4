"""The simulator's communication and sensing options, as ``uavfleet sim`` and ``uavfleet eval``
both take them, with one rule for ``--comm``.

The rule: a delta loss or delay only exists in the per-agent model, so ``--comm-loss`` or
``--comm-delay`` without ``--comm`` selects ``per-agent``, and with an explicit ``--comm shared``
it is refused (never silently ignored).
"""

from __future__ import annotations

import argparse

from uavfleet.argtypes import non_negative_int, probability
from uavfleet.core.errors import UavfleetError

COMM_MODES = ("shared", "per-agent")


def add_sim_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--comm",
        choices=COMM_MODES,
        default=None,
        help="map sharing: one shared map, or per-UAV maps merged from teammates' deltas "
        "(default: shared, per-agent when --comm-loss or --comm-delay is given)",
    )
    parser.add_argument(
        "--comm-loss",
        type=probability,
        default=0.0,
        metavar="P",
        help="probability that a map delta is dropped (per-agent model)",
    )
    parser.add_argument(
        "--comm-delay",
        type=non_negative_int,
        default=0,
        metavar="K",
        help="steps a map delta takes to arrive (per-agent model)",
    )
    parser.add_argument(
        "--obs-noise",
        type=probability,
        default=0.0,
        metavar="Q",
        help="probability of misreading a cell's explored state",
    )


def comm_mode(args: argparse.Namespace) -> str:
    """``--comm`` after the rule of this module; raises :class:`UavfleetError` for a loss or a
    delay asked of the shared map."""
    lossy = bool(args.comm_loss or args.comm_delay)
    if args.comm == "shared" and lossy:
        raise UavfleetError(
            "--comm-loss and --comm-delay need --comm per-agent (the shared map has no deltas)"
        )
    return args.comm or ("per-agent" if lossy else "shared")
