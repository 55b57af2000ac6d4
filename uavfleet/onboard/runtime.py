"""The policy runtime: loads a shipped policy (TorchScript + model card) and runs it.

This is the only flight module that imports torch. :meth:`PolicyRuntime.load` refuses a policy
whose file or card does not match what the agent will feed it (card digest, file hash, format,
observation spec version, channel tuple, action table, grid size) with a :class:`PolicyError`
that says which. The card itself is read and checked by :mod:`uavfleet.core.card` (no torch).
A runtime is a :class:`uavfleet.core.policy.Policy`: ``reset`` then ``act(obs, masks)``.

Two kinds of policy: a fixed-grid one (its card has no ``limits``) is fed areas padded south and
east to its grid (:func:`pad_observations`); a size-agnostic one is fed the area's own grid, with
no padding, for any area and fleet within its card's ``limits``, and refuses one beyond them.

Masking happens here, the same in evaluation and in flight: the TorchScript module returns raw
logits ``[N, 5]`` and illegal actions get :data:`MASKED_LOGIT` before the argmax or the sample.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import numpy.typing as npt
import torch

from uavfleet.core.card import (
    CARD_NAME,
    FORMAT,
    POLICY_NAME,
    PolicyCard,
    PolicyError,
    check_card,
    read_card,
    sha256_file,
)
from uavfleet.core.claims import claim_in_order
from uavfleet.core.grid import NUM_ACTIONS, ActionMask
from uavfleet.core.observation import OBS_CHANNELS
from uavfleet.core.scenario import Scenario

log = logging.getLogger(__name__)

MASKED_LOGIT = -1e9

__all__ = [
    "CARD_NAME",
    "FORMAT",
    "POLICY_NAME",
    "PolicyCard",
    "PolicyError",
    "PolicyRuntime",
    "check_card",
    "pad_observations",
    "read_card",
    "sha256_file",
]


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
        """The grid it was trained on (a fixed-grid policy's areas are padded to it)."""
        return self.card.grid_shape

    @property
    def size_agnostic(self) -> bool:
        """It takes each area's own grid, within ``card.limits``."""
        return self.card.limits is not None

    def refusal(self, rows: int, cols: int, uavs: int | None = None) -> str | None:
        """Why this policy cannot fly a ``rows x cols`` area with ``uavs`` UAVs (None: it can)."""
        limits = self.card.limits
        if limits is not None:
            return limits.refusal(rows, cols, uavs)
        if rows > self.grid_shape[0] or cols > self.grid_shape[1]:
            return (
                f"the area's grid {rows}x{cols} is larger than the policy's "
                f"{self.grid_shape[0]}x{self.grid_shape[1]} grid"
            )
        return None

    @classmethod
    def load(
        cls,
        directory: str | Path,
        *,
        expect_grid: tuple[int, int] | None = None,
        expect_channels: tuple[str, ...] = OBS_CHANNELS,
        num_threads: int | None = 1,
        hidden_terrain: bool = False,
    ) -> PolicyRuntime:
        """Read ``card.json`` and ``policy.pt`` from ``directory`` and verify them.

        ``num_threads=1`` (the default) sets torch's intra-op threads: onboard, batch-1 inference
        is fastest and steadiest on one thread. ``None`` leaves torch's setting alone."""
        directory = Path(directory)
        if not directory.is_dir():
            raise PolicyError(f"{directory}: no such policy folder")
        card = read_card(directory)
        where = f"policy {directory}"
        check_card(
            card,
            expect_grid=expect_grid,
            expect_channels=expect_channels,
            where=where,
            hidden_terrain=hidden_terrain,
        )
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
        refusal = self.refusal(*scenario.shape, scenario.num_agents)
        if refusal is not None:
            raise PolicyError(f"policy {self.name}: scenario {scenario.name!r}: {refusal}")
        self._rng = np.random.default_rng(seed)

    def logits(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Raw logits ``float32 [N, 5]`` for ``obs float32 [N, 7, H, W]`` (a fixed-grid
        policy's padded to its grid if smaller; a size-agnostic one's as they are)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 4 or obs.shape[1] != len(self.card.channels):
            raise PolicyError(
                f"policy {self.name}: observations must be [N, {len(self.card.channels)}, H, W], "
                f"got {list(obs.shape)}"
            )
        refusal = self.refusal(obs.shape[2], obs.shape[3])
        if refusal is not None:
            raise PolicyError(f"policy {self.name}: observations: {refusal}")
        if not self.size_agnostic:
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
        return claim_in_order(scores, obs)
