"""Classical coverage baselines behind the :class:`uavfleet.core.Policy` interface.

They import only :mod:`uavfleet.core` (never ``sim``), so the onboard agent can use them, e.g.
:class:`uavfleet.baselines.fallback.FrontierFallback` as a learned policy's safety net.
"""

from __future__ import annotations

from collections.abc import Iterable

from uavfleet.baselines.fallback import FrontierFallback
from uavfleet.baselines.frontier_walk import FrontierWalk
from uavfleet.baselines.greedy import GreedyFrontier
from uavfleet.baselines.partition import PartitionPlanner
from uavfleet.baselines.random_walk import RandomWalk
from uavfleet.core import Policy, UavfleetError

BASELINE_NAMES: tuple[str, ...] = (
    "random",
    "frontier-walk",
    "greedy",
    "greedy-noholes",
    "partition",
    "partition-static",
)


class UnknownBaselineError(UavfleetError, ValueError):
    """A baseline name that is not one of :data:`BASELINE_NAMES`."""


def make_baseline(name: str) -> Policy:
    """A fresh baseline policy by its command-line name."""
    if name == "random":
        return RandomWalk()
    if name == "frontier-walk":
        return FrontierWalk()
    if name == "greedy":
        return GreedyFrontier()
    if name == "greedy-noholes":
        return GreedyFrontier(noholes=True)
    if name == "partition":
        return PartitionPlanner()
    if name == "partition-static":
        return PartitionPlanner(replan=False)
    raise UnknownBaselineError(
        f"unknown baseline {name!r}; choose from {', '.join(BASELINE_NAMES)}"
    )


def expand_baseline_names(names: str | Iterable[str]) -> list[str]:
    """``"all"`` or comma-separated names (or a list of them) -> validated names, in order,
    without repeats."""
    items = names.split(",") if isinstance(names, str) else list(names)
    out: list[str] = []
    for raw in items:
        for name in raw.split(","):
            name = name.strip()
            if not name:
                continue
            expanded = list(BASELINE_NAMES) if name == "all" else [name]
            for item in expanded:
                if item not in BASELINE_NAMES:  # a list takes 'all' too, one baseline does not
                    raise UnknownBaselineError(
                        f"unknown baseline {item!r}; choose from {', '.join(BASELINE_NAMES)} "
                        "or 'all'"
                    )
                if item not in out:
                    out.append(item)
    return out


__all__ = [
    "BASELINE_NAMES",
    "FrontierFallback",
    "FrontierWalk",
    "GreedyFrontier",
    "PartitionPlanner",
    "RandomWalk",
    "UnknownBaselineError",
    "expand_baseline_names",
    "make_baseline",
]
