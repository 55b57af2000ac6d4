"""The model card (``card.json``) of a policy folder: read, write, validate. No torch.

Export writes it, the policy runtime checks it, ``uavfleet eval --record`` rewrites it; all three
go through this module, so reading a card never imports torch.

A card is sealed: its ``digest`` field is the sha256 of the card's canonical JSON (sorted keys,
no spaces) without the ``digest`` field itself. The card's ``sha256`` field is that of
``policy.pt``, so the digest covers the policy file too: editing any card field, or replacing
``policy.pt`` and its ``sha256`` together, no longer matches. The digest detects accidental and
naive edits; anyone who can write the folder can recompute it, so it is not a signature (that
would need a key the attacker does not hold). See docs/training.md.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavfleet.core.atomic import atomic_write_text
from uavfleet.core.errors import UavfleetError
from uavfleet.core.grid import ACTION_NAMES
from uavfleet.core.observation import spec_refusal

CARD_NAME = "card.json"
POLICY_NAME = "policy.pt"
FORMAT = "torchscript"
DECISIONS = ("greedy", "sample")
DIGEST_FIELD = "digest"
_HEX64 = re.compile(r"^[0-9a-f]{64}$")


class PolicyError(UavfleetError):
    """A policy that cannot be loaded or does not fit what it would be fed."""


@dataclass(frozen=True)
class AreaLimits:
    """What a size-agnostic policy accepts, as its own grid with no padding: rows and columns
    (each ``(min, max)``, inclusive) and fleet sizes (``(min, max)`` UAVs)."""

    rows: tuple[int, int]
    cols: tuple[int, int]
    uavs: tuple[int, int]

    def refusal(self, rows: int, cols: int, uavs: int | None = None) -> str | None:
        """Why an area of ``rows x cols`` flown by ``uavs`` UAVs is out of bounds (None: fits)."""
        (r0, r1), (c0, c1), (u0, u1) = self.rows, self.cols, self.uavs
        if not (r0 <= rows <= r1 and c0 <= cols <= c1):
            return (
                f"the area's grid {rows}x{cols} is outside the sizes this policy accepts "
                f"({r0}..{r1} rows, {c0}..{c1} columns)"
            )
        if uavs is not None and not u0 <= uavs <= u1:
            return f"a fleet of {uavs} UAVs is outside the {u0}..{u1} this policy accepts"
        return None

    def to_dict(self) -> dict[str, list[int]]:
        return {"rows": list(self.rows), "cols": list(self.cols), "uavs": list(self.uavs)}

    @classmethod
    def from_dict(cls, data: Any) -> AreaLimits:
        """Raises ``TypeError``/``ValueError`` on a malformed object (the card reader words it)."""
        if not isinstance(data, dict) or set(data) != {"rows", "cols", "uavs"}:
            raise ValueError("'limits' must be an object with rows, cols and uavs")
        spans = []
        for key in ("rows", "cols", "uavs"):
            low, high = (_count(x) for x in data[key])
            if not 1 <= low <= high:
                raise ValueError(
                    f"limits.{key} {data[key]!r} must be [min, max] with 1 <= min <= max"
                )
            spans.append((low, high))
        return cls(*spans)


@dataclass
class PolicyCard:
    """The model card that travels with a policy file (its digest is added by :meth:`write`)."""

    name: str
    format: str
    obs_spec_version: int
    channels: tuple[str, ...]
    grid_shape: tuple[int, int]
    actions: tuple[str, ...]
    algorithm: str
    config: dict[str, Any]
    train_steps: int
    wall_time_s: float
    torch_version: str
    sha256: str
    command: str
    evaluation: dict[str, Any] = field(default_factory=dict)
    num_agents: int = 0
    parameters: int = 0
    decision: str = "greedy"
    """How ``act`` picks by default: ``greedy`` (argmax) or ``sample`` (from the softmax, as the
    policy was trained; a stochastic policy can loop forever under argmax)."""
    temperature: float = 1.0
    """Softmax temperature when sampling (below 1: sharper than trained)."""
    limits: AreaLimits | None = None
    """A size-agnostic policy: the area sizes and fleet sizes it accepts, fed the area's own
    grid; None (older cards): a fixed-grid policy, fed areas padded to ``grid_shape``."""
    validated: list[dict[str, Any]] = field(default_factory=list)
    """The suites, grid sizes and fleet sizes it was evaluated on (``uavfleet eval --record``)."""

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["channels"] = list(self.channels)
        out["grid_shape"] = list(self.grid_shape)
        out["actions"] = list(self.actions)
        out["limits"] = None if self.limits is None else self.limits.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: Any, where: str = CARD_NAME) -> PolicyCard:
        """Validate the fields of a card (its digest is checked by :func:`read_card`)."""
        if not isinstance(data, dict):
            raise PolicyError(f"{where}: a model card must be a JSON object")
        names = {f.name for f in dataclasses.fields(cls)}
        required = {
            f.name
            for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        }
        missing = sorted(required - set(data))
        if missing:
            raise PolicyError(f"{where}: missing card field(s) {missing}")
        values = {k: v for k, v in data.items() if k in names}
        try:
            values["channels"] = tuple(_text(c) for c in values["channels"])
            values["actions"] = tuple(_text(a) for a in values["actions"])
            rows, cols = (_count(x) for x in values["grid_shape"])
            values["grid_shape"] = (rows, cols)
            for name in ("obs_spec_version", "train_steps", "num_agents", "parameters"):
                if name in values:
                    values[name] = _count(values[name])
            values["wall_time_s"] = float(values["wall_time_s"])
            values["temperature"] = float(values.get("temperature", 1.0))
            for name in ("name", "format", "algorithm", "torch_version", "sha256", "command"):
                values[name] = _text(values[name])
            if values.get("limits") is not None:
                values["limits"] = AreaLimits.from_dict(values["limits"])
            validated = values.get("validated", [])
            if not isinstance(validated, list) or not all(isinstance(v, dict) for v in validated):
                raise ValueError("'validated' must be a list of objects")
        except (TypeError, ValueError) as exc:
            raise PolicyError(f"{where}: malformed card field ({exc})") from None
        if not isinstance(values.get("config"), dict):
            raise PolicyError(f"{where}: 'config' must be an object")
        if not isinstance(values.get("evaluation", {}), dict):
            raise PolicyError(f"{where}: 'evaluation' must be an object")
        if not _HEX64.match(values["sha256"]):
            raise PolicyError(f"{where}: 'sha256' must be 64 lowercase hex digits")
        if not values["temperature"] > 0:
            raise PolicyError(f"{where}: temperature must be positive")
        if values.get("decision", "greedy") not in DECISIONS:
            raise PolicyError(
                f"{where}: decision {values['decision']!r} must be one of {', '.join(DECISIONS)}"
            )
        return cls(**values)

    def write(self, directory: str | Path) -> Path:
        """Write the sealed card atomically (``uavfleet.core.atomic``); returns its path."""
        data = self.to_dict()
        data[DIGEST_FIELD] = card_digest(data)
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
        return atomic_write_text(Path(directory) / CARD_NAME, text)


def _text(value: Any) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{value!r} is not a string")
    return value


def _count(value: Any) -> int:
    """A non-negative integer (JSON ``3``, not ``3.5``, ``"3"`` or ``true``)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{value!r} is not a non-negative integer")
    return value


def card_digest(data: Mapping[str, Any]) -> str:
    """sha256 of the canonical JSON of ``data`` without its ``digest`` field."""
    body = {k: v for k, v in data.items() if k != DIGEST_FIELD}
    try:
        text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except ValueError as exc:
        raise PolicyError(f"a model card must be plain JSON ({exc})") from None
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _read_json(directory: str | Path) -> tuple[Path, Any]:
    path = Path(directory) / CARD_NAME
    try:
        return path, json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PolicyError(f"{directory}: no {CARD_NAME} (not a policy folder)") from None
    except OSError as exc:
        raise PolicyError(f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise PolicyError(f"{path}: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise PolicyError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None


def read_card(directory: str | Path) -> PolicyCard:
    """The card of a policy folder, fields and digest checked (:class:`PolicyError` if not)."""
    path, data = _read_json(directory)
    card = PolicyCard.from_dict(data, str(path))
    stored = data.get(DIGEST_FIELD)
    if stored is None:
        raise PolicyError(
            f"{path}: no digest (a card from before cards were sealed, or one whose digest was "
            "removed); re-export the policy, or re-seal a card you have checked with "
            "uavfleet.core.card.reseal_card"
        )
    if stored != card_digest(data):
        raise PolicyError(
            f"{path}: the card does not match its digest (a field was edited after export, or "
            "the file is corrupt)"
        )
    return card


def update_card(directory: str | Path, **fields: Any) -> PolicyCard:
    """Change fields (e.g. ``evaluation``, ``name``) of a sealed card and seal it again."""
    card = read_card(directory)
    where = str(Path(directory) / CARD_NAME)
    changed = PolicyCard.from_dict({**card.to_dict(), **fields}, where)
    changed.write(directory)
    return changed


def reseal_card(directory: str | Path) -> PolicyCard:
    """Seal a card that has no digest yet (or a hand-edited one you have checked): validates its
    fields and writes it back with a fresh digest. It vouches for nothing it did not check."""
    path, data = _read_json(directory)
    if isinstance(data, dict):
        data.pop(DIGEST_FIELD, None)
    card = PolicyCard.from_dict(data, str(path))
    card.write(directory)
    return card


def sha256_file(path: str | Path) -> str:
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def check_card(
    card: PolicyCard,
    *,
    expect_grid: tuple[int, int] | None,
    expect_channels: tuple[str, ...],
    where: str,
    hidden_terrain: bool = False,
) -> None:
    """Raise :class:`PolicyError` unless the card fits what the agent will feed the policy
    (``hidden_terrain``: the area may hold obstacles that are not declared)."""
    if card.format != FORMAT:
        raise PolicyError(f"{where}: format {card.format!r} is not supported (want {FORMAT!r})")
    refusal = spec_refusal(card.obs_spec_version, hidden_terrain=hidden_terrain)
    if refusal is not None:
        raise PolicyError(f"{where}: {refusal}")
    if tuple(card.channels) != tuple(expect_channels):
        raise PolicyError(
            f"{where}: channel tuple {list(card.channels)} does not match the observation "
            f"channels {list(expect_channels)}"
        )
    if tuple(card.actions) != ACTION_NAMES:
        raise PolicyError(
            f"{where}: action table {list(card.actions)} does not match {list(ACTION_NAMES)}"
        )
    if expect_grid is not None and card.limits is not None:
        refusal = card.limits.refusal(*expect_grid)
        if refusal is not None:
            raise PolicyError(f"{where}: {refusal}")
    elif expect_grid is not None:
        rows, cols = card.grid_shape
        if expect_grid[0] > rows or expect_grid[1] > cols:
            raise PolicyError(
                f"{where}: the area's grid {expect_grid[0]}x{expect_grid[1]} does not fit the "
                f"policy's {rows}x{cols} grid (a policy covers areas up to its grid size)"
            )
