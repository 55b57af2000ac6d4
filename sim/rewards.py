"""Reward terms and their weights: one frozen config, defaults from the paper.

Every term is ``weight * indicator`` (or ``weight * count``) per agent per step, so a weight of 0
switches a term off and any other value rescales it. Signs are part of the weight: penalties are
negative numbers.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from numbers import Real
from typing import Any

from uavfleet.core.errors import UavfleetError


class RewardConfigError(UavfleetError, ValueError):
    """An unknown reward term name, or a weight that is not a finite number."""


@dataclass(frozen=True, slots=True)
class RewardConfig:
    """Per-term reward weights (see docs/simulator.md for when each term fires)."""

    new_cell: float = 2.0
    """Entering a cell that the agent's own map had not marked explored."""
    frontier_approach: float = 0.1
    """A move (while exploring) that lowers the BFS distance to the nearest unexplored cell."""
    revisit: float = -0.5
    """Entering a cell that was already explored."""
    illegal: float = -1.0
    """A policy-chosen move that was refused (off grid, obstacle, occupied, same target)."""
    lazy: float = -1.0
    """Choosing WAIT while exploring."""
    completion: float = 100.0
    """To every agent, on the step when all free cells are first covered (ground truth)."""
    return_home: float = 10.0
    """Reaching the base cell as a returning agent (the agent becomes DONE)."""
    lfusion_lambda: float = 0.05
    """L-fusion penalty ``-lfusion_lambda * L`` with ``L`` the visits of the entered cell before
    the entry (agent's own map); 0 on a new cell."""
    makespan: float = 0.0
    """To every agent, on each step until the ground truth is fully covered (the covering step
    included), so an episode's sum is ``makespan * steps to full coverage``. Not in the paper: a
    negative weight makes the return's optimum the makespan that the evaluation scores."""

    def __post_init__(self) -> None:
        # A NaN or infinite weight trains nothing: every return and gradient becomes NaN.
        weights = {f.name: getattr(self, f.name) for f in fields(self)}
        bad = {
            name: value
            for name, value in weights.items()
            if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value)
        }
        if bad:
            raise RewardConfigError(f"reward weights must be finite numbers, got {bad}")

    @classmethod
    def terms(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def without(self, *names: str) -> RewardConfig:
        """This config with the named terms switched off (weight 0)."""
        self._check(names)
        return replace(self, **dict.fromkeys(names, 0.0))

    def only(self, *names: str) -> RewardConfig:
        """Only the named terms on, at their current weights."""
        self._check(names)
        return replace(self, **{n: 0.0 for n in self.terms() if n not in names})

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RewardConfig:
        cls._check(tuple(data))
        return cls(**{k: float(v) for k, v in data.items()})

    @classmethod
    def _check(cls, names: tuple[str, ...]) -> None:
        unknown = set(names) - set(cls.terms())
        if unknown:
            raise RewardConfigError(
                f"unknown reward term(s) {sorted(unknown)}; known: {', '.join(cls.terms())}"
            )
