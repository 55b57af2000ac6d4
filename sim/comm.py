"""The communication model between UAVs: one shared map, or a copy per UAV fed by lossy, late
deltas and periodic snapshots.

``shared``: every UAV reads and writes one global fusion map (how the paper trains).

``per-agent``: each UAV keeps its own fusion map copy. Every step, a UAV that entered a cell sends
that one-cell delta (the cell and its own visit counter there) to each teammate; each copy is lost
with probability ``loss`` independently and, if kept, merged ``delay`` steps later (0 = the same
step). Lost deltas are never resent; instead every ``snapshot_every`` steps each UAV's full map is
merged by each teammate (each snapshot lost with probability ``snapshot_loss``, by default
``loss``; snapshots are not delayed). Teammate *positions* are always known. Merges follow the
CRDT of :mod:`uavfleet.core.fusion` (explored OR, per-agent visit counters by max).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from uavfleet.core.errors import UavfleetError

CommMode = Literal["shared", "per-agent"]
COMM_MODES: tuple[str, ...] = ("shared", "per-agent")


#: Longest delta delay, steps. The world queues every delta in flight (an array that grows with
#: the delay), and a delay longer than an episode (500 steps on the paper's maps) only means the
#: delta never arrives, which ``loss`` models.
MAX_DELAY = 1000


class CommConfigError(UavfleetError, ValueError):
    """A communication option out of range."""


@dataclass(frozen=True, slots=True)
class CommConfig:
    """How the UAVs' fusion maps are kept in sync (see the module docstring)."""

    mode: CommMode = "shared"
    """``shared`` (one global map) or ``per-agent`` (a copy per UAV)."""
    loss: float = 0.0
    """Probability that one delta to one teammate is lost (per-agent mode)."""
    delay: int = 0
    """Steps between sending a delta and its merge at the teammate (per-agent mode)."""
    snapshot_every: int = 20
    """Full-map exchange period in steps; 0 = never (per-agent mode)."""
    snapshot_loss: float | None = None
    """Loss probability of one snapshot to one teammate; None = the same as ``loss``."""

    def __post_init__(self) -> None:
        if self.mode not in COMM_MODES:
            raise CommConfigError(
                f"unknown comm mode {self.mode!r}; use one of {', '.join(COMM_MODES)}"
            )
        for name in ("loss", "snapshot_loss"):
            value = getattr(self, name)
            if value is not None and not 0.0 <= value <= 1.0:
                raise CommConfigError(f"comm {name} must be a probability in [0, 1], got {value}")
        if not 0 <= self.delay <= MAX_DELAY:
            raise CommConfigError(f"comm delay must be in 0..{MAX_DELAY} steps, got {self.delay}")
        if self.mode == "shared" and (self.loss > 0.0 or self.delay > 0):
            raise CommConfigError("comm loss and delay need comm='per-agent' (one shared map)")
        if self.snapshot_every < 0:
            raise CommConfigError(f"snapshot_every must be >= 0, got {self.snapshot_every}")

    @property
    def per_agent(self) -> bool:
        return self.mode == "per-agent"

    @property
    def effective_snapshot_loss(self) -> float:
        return self.loss if self.snapshot_loss is None else self.snapshot_loss
