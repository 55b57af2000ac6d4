"""The policies that ship inside the package, found by name: ``--policy paper-20x20``.

Each one is a folder of package data (``policy.pt`` and ``card.json``) next to this module, read
through :mod:`importlib.resources`, so a wheel installed anywhere finds its own copy. In the
repository these files are links to the source folders under ``policies/``, which the wheel
build follows. Standard library only: ``fly`` and ``demo`` both look names up here.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: The policy ``uavfleet demo`` flies unless told otherwise.
DEFAULT = "coverage"


def _root() -> Path:
    # A package installed as files (a wheel, an editable install) is a plain directory.
    return Path(str(resources.files(__name__)))


def names() -> list[str]:
    """The packaged policies, sorted."""
    return sorted(p.name for p in _root().iterdir() if (p / "card.json").is_file())


def find(name: str) -> Path | None:
    """The folder of the packaged policy ``name``, or None when no such policy is packaged."""
    return _root() / name if name in names() else None
