"""Which install extra brings which third-party module, so that a command that needs a missing
one says what to install in one line instead of a traceback.

``uavfleet[fly]`` (the companion computer) has the policy runtime but no training stack;
``uavfleet[train]`` adds it. Standard library only: the CLI imports this before any command.
"""

from __future__ import annotations

import importlib.util

TRAINING_STACK = ("numba", "pettingzoo", "gymnasium", "matplotlib", "tqdm")

#: top-level module -> (extra, what that extra is)
PROVIDED_BY: dict[str, tuple[str, str]] = {
    "torch": ("fly", "the policy runtime"),
    "aiohttp": ("fly", "the ground station's web server"),
    **{name: ("train", "the training stack") for name in TRAINING_STACK},
}

#: command -> the modules it cannot start without, checked before it does any work (a module a
#: command needs only sometimes, such as torch for a learned policy, is caught where it is imported)
NEEDS: dict[str, tuple[str, ...]] = {
    "train": ("torch", *TRAINING_STACK),
    "export": ("torch",),
    "eval": TRAINING_STACK,
    "sim": TRAINING_STACK,
    "demo": ("matplotlib",),  # the report's figure, drawn after the mission has flown
    "gcs": ("aiohttp",),
}


def missing_extra_hint(command: str, exc: ModuleNotFoundError) -> str | None:
    """The one-line hint for ``exc``, raised while ``uavfleet COMMAND`` ran, or None when the
    missing module is not one an extra brings (a real bug: let it show)."""
    top = (exc.name or "").split(".")[0]
    if top not in PROVIDED_BY:
        return None
    extra, what = PROVIDED_BY[top]
    return f"uavfleet {command} needs {what}: pip install 'uavfleet[{extra}]'"


def require(command: str) -> None:
    """Raise :class:`ModuleNotFoundError` for the first module ``uavfleet COMMAND`` needs that is
    not installed, so it fails before its work starts rather than half-way."""
    for name in NEEDS.get(command, ()):
        if importlib.util.find_spec(name) is None:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
