"""The onboard side: the policy runtime and the per-vehicle agent.

Kept light on purpose: importing this package does not import torch. ``PolicyRuntime`` is
loaded from :mod:`uavfleet.onboard.runtime` on first use; ``PolicyError`` and ``PolicyCard``
come from the torch-free :mod:`uavfleet.core.card`.
"""

from __future__ import annotations

from typing import Any

_LAZY = {"PolicyRuntime", "PolicyError", "PolicyCard"}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name == "PolicyRuntime":
        from uavfleet.onboard import runtime

        return runtime.PolicyRuntime
    if name in _LAZY:
        from uavfleet.core import card

        return getattr(card, name)
    raise AttributeError(f"module 'uavfleet.onboard' has no attribute {name!r}")
