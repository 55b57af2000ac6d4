"""A size-agnostic policy (arch = "field") from a real TorchScript file on disk: it flies each
area's own grid within its card's limits, with no padding, and refuses areas beyond them; the
older fixed-grid policies still load and fly padded."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from uavfleet.core import build_observations, generate_scenario
from uavfleet.core.card import AreaLimits, read_card
from uavfleet.onboard.runtime import PolicyError, PolicyRuntime
from uavfleet.train.export import FIELD_LIMITS, export_untrained_policy

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def field_dir(tmp_path_factory):
    return export_untrained_policy(
        tmp_path_factory.mktemp("field") / "field",
        (20, 20),
        command="tests: untrained field actor",
        arch="field",
        hidden=(32,),
    )


def _observations(shape, n, seed=0):
    rng = np.random.default_rng(seed)
    scn = generate_scenario(rng, shape[0], shape[1], 0.1, n, starts="random")
    explored = np.zeros(scn.shape, dtype=bool)
    explored[: shape[0] // 3] = True
    return scn, build_observations(
        scn.obstacles,
        explored[None],
        explored[None].astype(np.int64),
        np.array(scn.starts),
        np.zeros(n, dtype=np.int64),
        np.array(scn.base),
    )


def test_card_records_the_limits(field_dir):
    card = read_card(field_dir)
    assert card.limits == FIELD_LIMITS
    assert card.config["arch"] == "field"


@pytest.mark.parametrize("shape", [(12, 12), (20, 20), (33, 47), (64, 64)])
def test_flies_each_grid_unpadded_for_one_to_eight_uavs(field_dir, shape):
    runtime = PolicyRuntime.load(field_dir)
    assert runtime.size_agnostic
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        module = torch.jit.load(str(field_dir / "policy.pt"))
    for n in range(1, 9):
        scn, obs = _observations(shape, n, seed=n)
        runtime.reset(scn, seed=0)
        logits = runtime.logits(obs)
        assert logits.shape == (n, 5)
        # what the module says of the area's own grid: nothing was padded on the way
        with torch.no_grad():
            np.testing.assert_allclose(logits, module(torch.from_numpy(obs)).numpy(), rtol=1e-6)
        masks = np.ones((n, 5), dtype=bool)
        masks[:, 1] = False  # UP illegal for all
        actions = runtime.act(obs, masks, greedy=True)
        assert actions.shape == (n,) and not (actions == 1).any()


@pytest.mark.parametrize(
    ("shape", "n", "why"),
    [
        ((65, 20), 3, r"grid 65x20 is outside the sizes this policy accepts \(12\.\.64 rows"),
        ((11, 30), 3, r"grid 11x30 is outside"),
        ((20, 20), 9, r"a fleet of 9 UAVs is outside the 1\.\.8"),
    ],
)
def test_refuses_beyond_its_limits(field_dir, shape, n, why):
    runtime = PolicyRuntime.load(field_dir)
    scn, obs = _observations(shape, n)
    with pytest.raises(PolicyError, match=why):
        runtime.reset(scn, seed=0)
    if n <= 8:
        with pytest.raises(PolicyError, match=why):
            runtime.logits(obs)


def test_eval_cli_refuses_a_suite_beyond_the_limits(tmp_path):
    """One line and exit 2, before any episode runs: rooms-32x32 is larger than this card's
    limits of 12..24 cells."""
    policy = export_untrained_policy(
        tmp_path / "small-field", (20, 20), command="tests", arch="field", hidden=(16,)
    )
    from uavfleet.core.card import update_card

    update_card(policy, limits=AreaLimits((12, 24), (12, 24), (1, 8)).to_dict())
    proc = subprocess.run(
        [
            *(sys.executable, "-m", "uavfleet", "eval", "--suite", "rooms-32x32", "--maps", "2"),
            *("--policy", str(policy), "--baselines", "none", "--out", str(tmp_path / "ev")),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "is outside the sizes this policy accepts (12..24 rows" in lines[0]
    assert not (tmp_path / "ev" / "results.jsonl").exists()


@pytest.mark.parametrize("name", ["paper-20x20", "paper-20x20-ppo"])
def test_shipped_fixed_grid_policies_still_fly_padded(name):
    runtime = PolicyRuntime.load(REPO / "policies" / name)
    assert not runtime.size_agnostic and runtime.grid_shape == (20, 20)
    scn, obs = _observations((12, 12), 3)
    runtime.reset(scn, seed=0)
    assert runtime.logits(obs).shape == (3, 5)  # padded to 20x20 on the way
    big, obs = _observations((33, 47), 3)
    with pytest.raises(PolicyError, match="33x47 is larger than the policy's 20x20 grid"):
        runtime.reset(big, seed=0)
