"""A tiny suite file and a tiny exported policy (a real TorchScript file with its card)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uavfleet.core import Cell, Scenario, save_suite


def tiny_scenarios() -> list[Scenario]:
    """Three non-square 6 x 9 maps, 2 UAVs."""
    rng = np.random.default_rng(7)
    out = []
    for k in range(3):
        obstacles = rng.random((6, 9)) < 0.1
        obstacles[0, :3] = False
        obstacles[5, 6:] = False
        obstacles[1:5, 4] = True
        obstacles[2, 4] = False  # a door in the middle wall
        out.append(Scenario(f"tiny-{k}", obstacles, (Cell(0, 0), Cell(5, 8)), Cell(0, 1), 120))
    return out


@pytest.fixture
def suite_file(tmp_path):
    path = tmp_path / "tiny.json"
    save_suite(path, tiny_scenarios())
    return path


def make_policy_dir(directory, grid, bias):
    """A policy that always prefers the actions in ``bias`` order (a constant-logit module)."""
    import torch

    from uavfleet.core import ACTION_NAMES, OBS_CHANNELS, OBS_SPEC_VERSION
    from uavfleet.core.card import PolicyCard, sha256_file

    class Constant(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("bias", torch.tensor(bias, dtype=torch.float32))

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return obs.sum(dim=(1, 2, 3))[:, None] * 0.0 + self.bias

    directory.mkdir(parents=True)
    torch.jit.script(Constant()).save(str(directory / "policy.pt"))
    card = PolicyCard(
        name=directory.name,
        format="torchscript",
        obs_spec_version=OBS_SPEC_VERSION,
        channels=tuple(OBS_CHANNELS),
        grid_shape=tuple(grid),
        actions=tuple(ACTION_NAMES),
        algorithm="test",
        config={},
        train_steps=0,
        wall_time_s=0.0,
        torch_version=torch.__version__,
        sha256=sha256_file(directory / "policy.pt"),
        command="test",
    )
    card.write(directory)
    json.loads((directory / "card.json").read_text())
    return directory


@pytest.fixture(scope="module")
def waiting_policy(tmp_path_factory):
    """Always WAIT, on an 8 x 10 grid (larger than the tiny maps: they get padded)."""
    return make_policy_dir(
        tmp_path_factory.mktemp("pol") / "always-wait", (8, 10), [5.0, 0.0, 0.0, 0.0, 0.0]
    )
