"""Where the agent's policy comes from: a policy folder, a packaged policy, or a baseline by name.

``--policy policies/paper-20x20`` loads the TorchScript policy in that folder through the runtime
(which checks its card); ``--policy paper-20x20`` loads the policy of that name that ships inside
the package (:mod:`uavfleet.policies`), so an installed wheel needs no repository; an existing
folder wins over a packaged name. ``--policy baseline:greedy`` uses a classical baseline (for
testing and operations: it flies any grid size).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from uavfleet import policies
from uavfleet.core import Policy, UavfleetError
from uavfleet.core.card import AreaLimits, PolicyError

BASELINE_PREFIX = "baseline:"


@dataclass(frozen=True)
class LoadedPolicy:
    policy: Policy
    name: str
    grid_shape: tuple[int, int] | None
    """The grid the policy was trained on; None: it takes any grid."""
    kind: str
    """``torchscript`` or ``baseline``."""
    limits: AreaLimits | None = None
    """A size-agnostic policy's accepted areas and fleets (None: any, or the fixed grid's)."""

    def check_fits(self, rows: int, cols: int, uavs: int) -> None:
        """Raise a one-line :class:`PolicyError` when the policy cannot fly this area and fleet."""
        why = self.limits.refusal(rows, cols, uavs) if self.limits is not None else None
        if why is not None:
            raise PolicyError(f"policy {self.name}: {why}")


def load_policy(spec: str) -> LoadedPolicy:
    """Load ``spec``: a policy folder, or ``baseline:NAME``. Raises a :class:`UavfleetError`
    (``PolicyError`` for a policy that does not load or fit) with a one-line reason."""
    if spec.startswith(BASELINE_PREFIX):
        from uavfleet.baselines import make_baseline

        name = spec[len(BASELINE_PREFIX) :]
        policy = make_baseline(name)
        return LoadedPolicy(policy, f"baseline:{policy.name}", None, "baseline")
    path = Path(spec)
    if path.exists() and not path.is_dir():  # e.g. the folder's policy.pt named instead
        raise UavfleetError(
            f"policy {spec!r} is a file; give the policy folder (with policy.pt and card.json), "
            "a packaged policy name or baseline:NAME"
        )
    if not path.is_dir():
        packaged = policies.find(spec)
        if packaged is None:
            raise UavfleetError(
                f"policy {spec!r}: no such folder or packaged policy; give a policy folder "
                "(with policy.pt and card.json), a packaged policy "
                f"({', '.join(policies.names()) or 'none installed'}) or baseline:NAME "
                "(e.g. baseline:greedy)"
            )
        path = packaged
    from uavfleet.onboard.runtime import PolicyRuntime

    runtime = PolicyRuntime.load(path)
    if runtime.size_agnostic:  # each area flies on its own grid, within the card's limits
        return LoadedPolicy(runtime, runtime.name, None, "torchscript", runtime.card.limits)
    return LoadedPolicy(runtime, runtime.name, tuple(runtime.grid_shape), "torchscript")  # type: ignore[arg-type]
