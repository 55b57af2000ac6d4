"""The policy runtime: loads a shipped policy (TorchScript + model card) and runs it.

This is the only flight module that imports torch. :meth:`PolicyRuntime.load` refuses a policy
whose file or card does not match what the agent will feed it (hash, format, observation spec
version, channel tuple, action table, grid size) with a :class:`PolicyError` that says which.
A runtime is a :class:`uavfleet.core.policy.Policy`: ``reset`` then ``act(obs, masks)``.

Masking happens here, the same in evaluation and in flight: the TorchScript module returns raw
logits ``[N, 5]`` and illegal actions get :data:`MASKED_LOGIT` before the argmax or the sample.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch

from uavfleet.core.errors import UavfleetError
from uavfleet.core.grid import ACTION_DELTAS, ACTION_NAMES, NUM_ACTIONS, ActionMask
from uavfleet.core.observation import OBS_CHANNELS, OBS_SPEC_VERSION
from uavfleet.core.scenario import Scenario

log = logging.getLogger(__name__)

CARD_NAME = "card.json"
POLICY_NAME = "policy.pt"
FORMAT = "torchscript"
MASKED_LOGIT = -1e9
DECISIONS = ("greedy", "sample")


class PolicyError(UavfleetError):
    """A policy that cannot be loaded or does not fit what it would be fed."""


@dataclass
class PolicyCard:
    """The model card (``card.json``) that travels with a policy file."""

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

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["channels"] = list(self.channels)
        out["grid_shape"] = list(self.grid_shape)
        out["actions"] = list(self.actions)
        return out

    @classmethod
    def from_dict(cls, data: Any, where: str = CARD_NAME) -> PolicyCard:
        if not isinstance(data, dict):
            raise PolicyError(f"{where}: a model card must be a JSON object")
        names = {f.name for f in dataclasses.fields(cls)}
        required = {f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING}
        required -= {"evaluation"}
        missing = sorted(required - set(data))
        if missing:
            raise PolicyError(f"{where}: missing card field(s) {missing}")
        values = {k: v for k, v in data.items() if k in names}
        try:
            values["channels"] = tuple(str(c) for c in values["channels"])
            values["actions"] = tuple(str(a) for a in values["actions"])
            rows, cols = (int(x) for x in values["grid_shape"])
            values["grid_shape"] = (rows, cols)
            values["obs_spec_version"] = int(values["obs_spec_version"])
            values["train_steps"] = int(values["train_steps"])
            values["wall_time_s"] = float(values["wall_time_s"])
            values["temperature"] = float(values.get("temperature", 1.0))
        except (TypeError, ValueError) as exc:
            raise PolicyError(f"{where}: malformed card field ({exc})") from None
        if not isinstance(values.get("config"), dict):
            raise PolicyError(f"{where}: 'config' must be an object")
        if not values["temperature"] > 0:
            raise PolicyError(f"{where}: temperature must be positive")
        if values.get("decision", "greedy") not in DECISIONS:
            raise PolicyError(
                f"{where}: decision {values['decision']!r} must be one of {', '.join(DECISIONS)}"
            )
        return cls(**values)

    def write(self, directory: str | Path) -> Path:
        path = Path(directory) / CARD_NAME
        path.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=False) + "\n")
        return path


def read_card(directory: str | Path) -> PolicyCard:
    path = Path(directory) / CARD_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PolicyError(f"{directory}: no {CARD_NAME} (not a policy folder)") from None
    except OSError as exc:
        raise PolicyError(f"cannot read {path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise PolicyError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return PolicyCard.from_dict(data, str(path))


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
) -> None:
    """Raise :class:`PolicyError` unless the card fits what the agent will feed the policy."""
    if card.format != FORMAT:
        raise PolicyError(f"{where}: format {card.format!r} is not supported (want {FORMAT!r})")
    if card.obs_spec_version != OBS_SPEC_VERSION:
        raise PolicyError(
            f"{where}: trained on observation spec version {card.obs_spec_version}, this "
            f"agent builds version {OBS_SPEC_VERSION}"
        )
    if tuple(card.channels) != tuple(expect_channels):
        raise PolicyError(
            f"{where}: channel tuple {list(card.channels)} does not match the observation "
            f"channels {list(expect_channels)}"
        )
    if tuple(card.actions) != ACTION_NAMES:
        raise PolicyError(
            f"{where}: action table {list(card.actions)} does not match {list(ACTION_NAMES)}"
        )
    if expect_grid is not None:
        rows, cols = card.grid_shape
        if expect_grid[0] > rows or expect_grid[1] > cols:
            raise PolicyError(
                f"{where}: the area's grid {expect_grid[0]}x{expect_grid[1]} does not fit the "
                f"policy's {rows}x{cols} grid (a policy covers areas up to its grid size)"
            )


def pad_observations(
    obs: npt.NDArray[np.float32], grid: tuple[int, int]
) -> npt.NDArray[np.float32]:
    """Pad ``obs [N, C, h, w]`` south and east to ``grid``: obstacle channel 1, the others 0 (the
    same as :meth:`uavfleet.core.Scenario.padded` would give)."""
    n, c, h, w = obs.shape
    if (h, w) == tuple(grid):
        return obs
    out = np.zeros((n, c, grid[0], grid[1]), dtype=np.float32)
    out[:, 0] = 1.0
    out[:, :, :h, :w] = obs
    return out


class PolicyRuntime:
    """A loaded, verified policy. Use :meth:`load`."""

    def __init__(self, module: torch.jit.ScriptModule, card: PolicyCard, name: str) -> None:
        self._module = module
        self.card = card
        self.name = name
        self._rng = np.random.default_rng(0)

    @property
    def grid_shape(self) -> tuple[int, int]:
        return self.card.grid_shape

    @classmethod
    def load(
        cls,
        directory: str | Path,
        *,
        expect_grid: tuple[int, int] | None = None,
        expect_channels: tuple[str, ...] = OBS_CHANNELS,
        num_threads: int | None = 1,
    ) -> PolicyRuntime:
        """Read ``card.json`` and ``policy.pt`` from ``directory`` and verify them.

        ``num_threads=1`` (the default) sets torch's intra-op threads: onboard, batch-1 inference
        is fastest and steadiest on one thread. ``None`` leaves torch's setting alone."""
        directory = Path(directory)
        if not directory.is_dir():
            raise PolicyError(f"{directory}: no such policy folder")
        card = read_card(directory)
        where = f"policy {directory}"
        check_card(card, expect_grid=expect_grid, expect_channels=expect_channels, where=where)
        path = directory / POLICY_NAME
        if not path.is_file():
            raise PolicyError(f"{where}: no {POLICY_NAME}")
        digest = sha256_file(path)
        if digest != card.sha256:
            raise PolicyError(
                f"{where}: {POLICY_NAME} has sha256 {digest[:16]}..., the card says "
                f"{str(card.sha256)[:16]}... (file replaced or corrupt)"
            )
        if num_threads is not None:
            torch.set_num_threads(num_threads)
        try:
            module = torch.jit.load(str(path), map_location="cpu")  # type: ignore[no-untyped-call]
        except Exception as exc:
            raise PolicyError(f"{where}: {POLICY_NAME} is not a TorchScript file: {exc}") from None
        module.eval()
        runtime = cls(module, card, directory.resolve().name)
        runtime._self_test()
        return runtime

    def _self_test(self) -> None:
        """One forward pass on an empty map, so a broken file fails at load, not mid-flight."""
        obs = np.zeros((1, len(self.card.channels), *self.grid_shape), dtype=np.float32)
        try:
            logits = self.logits(obs)
        except Exception as exc:
            raise PolicyError(
                f"policy {self.name}: the module fails on a test input: {exc}"
            ) from None
        if logits.shape != (1, NUM_ACTIONS):
            raise PolicyError(
                f"policy {self.name}: the module returns shape {list(logits.shape)}, "
                f"want [N, {NUM_ACTIONS}]"
            )

    # ------------------------------------------------------------------ Policy protocol

    def reset(self, scenario: Scenario, seed: int) -> None:
        rows, cols = scenario.shape
        if rows > self.grid_shape[0] or cols > self.grid_shape[1]:
            raise PolicyError(
                f"policy {self.name}: scenario {scenario.name!r} is {rows}x{cols}, larger than "
                f"the policy's {self.grid_shape[0]}x{self.grid_shape[1]} grid"
            )
        self._rng = np.random.default_rng(seed)

    def logits(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Raw logits ``float32 [N, 5]`` for ``obs float32 [N, 7, H, W]`` (padded to the grid
        if smaller)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 4 or obs.shape[1] != len(self.card.channels):
            raise PolicyError(
                f"policy {self.name}: observations must be [N, {len(self.card.channels)}, H, W], "
                f"got {list(obs.shape)}"
            )
        if obs.shape[2] > self.grid_shape[0] or obs.shape[3] > self.grid_shape[1]:
            raise PolicyError(
                f"policy {self.name}: observation grid {obs.shape[2]}x{obs.shape[3]} is larger "
                f"than the policy's {self.grid_shape[0]}x{self.grid_shape[1]}"
            )
        obs = pad_observations(obs, self.grid_shape)
        with torch.inference_mode():
            out = self._module(torch.from_numpy(np.ascontiguousarray(obs)))
        result: npt.NDArray[np.float32] = out.numpy().astype(np.float32, copy=False)
        return result

    def act(
        self,
        obs: npt.NDArray[np.float32],
        masks: ActionMask,
        greedy: bool | None = None,
        claims: bool = True,
    ) -> npt.NDArray[np.int64]:
        """Actions ``int64 [N]``: the best legal action (``greedy``) or one sampled from the
        masked softmax with the generator seeded by :meth:`reset`; ``None`` (the default) does
        what the card's ``decision`` says (sampling at the card's ``temperature``).

        With ``claims`` and several rows (agents of one fleet), agents choose in row order and
        each claims the cell it will enter; a later agent whose choice targets a claimed cell
        takes its next choice instead (in flight the mesh's next-cell claim does the same). A
        single row is unaffected."""
        masks = np.asarray(masks, dtype=bool)
        logits = self.logits(obs)
        if masks.shape != logits.shape:
            raise PolicyError(
                f"policy {self.name}: masks must be [N, {NUM_ACTIONS}], got {list(masks.shape)}"
            )
        masks = masks.copy()
        masks[~masks.any(axis=1), 0] = True  # nothing legal: WAIT (the sim always allows it)
        if greedy is None:
            greedy = self.card.decision == "greedy"
        if greedy:
            scores = logits.astype(np.float64)
        else:
            # Gumbel-max: argmax of logits + Gumbel noise samples the softmax, and the order of
            # the perturbed scores is a sample without replacement for the claim fallbacks.
            u = self._rng.random(logits.shape)
            gumbel = -np.log(-np.log(np.clip(u, 1e-12, 1 - 1e-12)))
            scores = logits.astype(np.float64) / self.card.temperature + gumbel
        scores = np.where(masks, scores, -np.inf)
        if not claims or len(scores) == 1:
            best: npt.NDArray[np.int64] = np.argmax(scores, axis=1).astype(np.int64)
            return best
        return _claim_in_order(scores, obs)


def _claim_in_order(
    scores: npt.NDArray[np.float64], obs: npt.NDArray[np.float32]
) -> npt.NDArray[np.int64]:
    """Row by row, the best-scored legal action whose target cell no earlier row has claimed."""
    width = obs.shape[-1]
    here = np.argmax(obs[:, 1].reshape(len(obs), -1), axis=1)
    claimed: set[tuple[int, int]] = set()
    out = np.zeros(len(scores), dtype=np.int64)
    for i in range(len(scores)):
        r, c = divmod(int(here[i]), width)
        for action in np.argsort(-scores[i], kind="stable"):
            if not np.isfinite(scores[i, action]):
                break
            target = (r + int(ACTION_DELTAS[action][0]), c + int(ACTION_DELTAS[action][1]))
            if action == 0 or target not in claimed:
                out[i] = action
                claimed.add(target)
                break
    return out
