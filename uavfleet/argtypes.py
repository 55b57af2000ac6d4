"""argparse ``type=`` converters that check a value where the user typed it.

A value out of range is a usage error (exit status 2, one line naming the option), caught before
a command starts, not a traceback or a hang inside it (``--timeout nan`` or ``-1``, ``--seed -1``,
``--alt-m nan``). Standard library only: flight commands use these too.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Iterable
from pathlib import Path

from uavfleet.core.errors import UavfleetError


def _number(text: str, kind: type[int] | type[float], what: str) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"wants {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"wants a finite number, got {text!r}")
    return value


def int_in(low: int, high: int | None = None) -> Callable[[str], int]:
    """An integer in ``low..high`` (``>= low`` without ``high``)."""

    def convert(text: str) -> int:
        value = int(_number(text, int, "an integer"))
        if value < low or (high is not None and value > high):
            bound = f">= {low}" if high is None else f"in {low}..{high}"
            raise argparse.ArgumentTypeError(f"must be an integer {bound}, got {value}")
        return value

    convert.__name__ = "integer"  # argparse names the type in some messages
    return convert


def float_in(
    low: float = -math.inf, high: float = math.inf, *, low_open: bool = False
) -> Callable[[str], float]:
    """A finite float in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"

    def convert(text: str) -> float:
        value = _number(text, float, "a number")
        if value < low or value > high or (low_open and value == low):
            if high == math.inf:
                bound = f"> {low:g}" if low_open else f">= {low:g}"
                raise argparse.ArgumentTypeError(f"must be a number {bound}, got {text}")
            raise argparse.ArgumentTypeError(f"must be a number in {interval}, got {text}")
        return value

    convert.__name__ = "number"
    return convert


#: The common cases, named.
non_negative_int = int_in(0)
positive_int = int_in(1)
finite_float = float_in()
non_negative_float = float_in(0.0)
positive_float = float_in(0.0, low_open=True)
probability = float_in(0.0, 1.0)

#: Heights above home, m. 10 km is past any multirotor's ceiling: a typo like ``1e39`` would
#: otherwise reach the vehicle as infinity (MAVLink's position fields are float32).
MAX_ALTITUDE_M = 10_000.0
altitude_m = float_in(0.0, MAX_ALTITUDE_M, low_open=True)
#: The step between two vehicles' layers (0: all at one altitude).
altitude_step_m = float_in(0.0, 1_000.0)


def out_folder(text: str) -> Path:
    """A folder to write into: one that does not exist yet (it is created) or a folder, never
    an existing file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file; name a folder to write into")
    return path


def out_file(text: str) -> Path:
    """A file to write: never an existing folder (found before a command starts, not after a
    flight or a run, when the file is finally written)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder; name the file to write")
    return path


def refuse_overwrite(folder: Path, names: Iterable[str], force: bool) -> None:
    """Raise :class:`UavfleetError` when ``folder`` already holds one of ``names``, unless
    ``force``: output a user made earlier is never replaced without asking."""
    present = [name for name in names if (folder / name).exists()]
    if present and not force:
        raise UavfleetError(
            f"{folder} already holds {', '.join(present)}; pass --force to replace "
            "it, or choose another folder"
        )
