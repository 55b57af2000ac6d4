"""The policy runtime on real TorchScript files: loading, masking, padding, and each refusal."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest
import torch

from uavfleet.core import Policy, Scenario
from uavfleet.core.card import card_digest, reseal_card
from uavfleet.onboard.runtime import PolicyError, PolicyRuntime, pad_observations
from uavfleet.train.agents import MultiAgentNets
from uavfleet.train.config import from_dict
from uavfleet.train.export import export_policy

GRID = (8, 10)


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    cfg = from_dict(
        {
            "env": [f"random:{GRID[0]}x{GRID[1]}:0.1:2"],
            "num_envs": 2,
            "num_steps": 8,
            "minibatch_size": 16,
            "conv_padding": 1,
            "hidden": [32],
        }
    )
    torch.manual_seed(0)
    nets = MultiAgentNets(cfg, (7, *GRID), None)
    with torch.no_grad():
        nets.actors[0].head[-1].bias.copy_(torch.tensor([0.0, 5.0, 4.0, 3.0, 2.0]))
    return export_policy(
        nets,
        cfg,
        tmp_path_factory.mktemp("pol") / "tiny-8x10",
        grid_shape=GRID,
        train_steps=1,
        wall_time_s=0.1,
        command="test",
    )


@pytest.fixture
def copy_dir(policy_dir, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(policy_dir, dst)
    return dst


def _edit_card(directory, *, seal=True, **changes):
    """Change card fields; ``seal`` gives the card a matching digest again (a card that is
    consistent but says something else), without it the edit is a naive one."""
    path = directory / "card.json"
    card = json.loads(path.read_text())
    card.update(changes)
    if seal:
        card["digest"] = card_digest(card)
    path.write_text(json.dumps(card))


def _obs(n: int, grid=GRID) -> np.ndarray:
    obs = np.zeros((n, 7, *grid), dtype=np.float32)
    for i in range(n):
        obs[i, 1, i, 0] = 1.0
    return obs


def test_runtime_is_a_policy_and_masks_illegal_actions(policy_dir):
    rt = PolicyRuntime.load(policy_dir, expect_grid=GRID, num_threads=None)
    assert isinstance(rt, Policy)
    assert rt.name == "tiny-8x10" and rt.grid_shape == GRID and rt.card.format == "torchscript"
    obs = _obs(2)
    masks = np.ones((2, 5), dtype=bool)
    assert rt.card.decision == "sample"  # what export writes by default: as trained
    assert rt.act(obs, masks, greedy=True).tolist() == [1, 1]  # UP has the largest bias
    masks[0, 1] = False
    masks[1, [1, 2]] = False
    assert rt.act(obs, masks, greedy=True).tolist() == [2, 3]
    only_wait = np.zeros((2, 5), dtype=bool)
    only_wait[:, 0] = True
    assert rt.act(obs, only_wait, greedy=True).tolist() == [0, 0]
    assert rt.act(obs, only_wait).tolist() == [0, 0]


def test_later_agents_give_way_to_claimed_cells(policy_dir):
    rt = PolicyRuntime.load(policy_dir, num_threads=None)
    obs = np.zeros((2, 7, *GRID), dtype=np.float32)
    obs[0, 1, 1, 1] = 1.0  # agent 0 at (1, 1): UP is masked, so it goes DOWN to (2, 1)
    obs[1, 1, 3, 1] = 1.0  # agent 1 at (3, 1): its UP would enter (2, 1) too
    masks = np.ones((2, 5), dtype=bool)
    masks[0, 1] = False
    assert rt.act(obs, masks, greedy=True, claims=False).tolist() == [2, 1]
    assert rt.act(obs, masks, greedy=True).tolist() == [2, 2]  # the next best: DOWN
    assert rt.act(obs[1:], masks[1:], greedy=True).tolist() == [1]  # one row: no claims


def test_a_uav_that_only_waits_claims_no_cell(policy_dir):
    # Agent 0 is lost (or done) at (1, 1): it can only wait, and its teammates no longer see it,
    # so agent 1's mask lets it go UP into (1, 1). Its wait must not hold the cell for good.
    rt = PolicyRuntime.load(policy_dir, num_threads=None)
    obs = np.zeros((2, 7, *GRID), dtype=np.float32)
    obs[0, 1, 1, 1] = 1.0
    obs[1, 1, 2, 1] = 1.0
    masks = np.ones((2, 5), dtype=bool)
    masks[0, 1:] = False
    assert rt.act(obs, masks, greedy=True).tolist() == [0, 1]


def test_card_decision_sets_the_default(copy_dir):
    _edit_card(copy_dir, decision="greedy")
    rt = PolicyRuntime.load(copy_dir, num_threads=None)
    obs = _obs(2)
    masks = np.ones((2, 5), dtype=bool)
    assert all(rt.act(obs, masks).tolist() == [1, 1] for _ in range(5))
    _edit_card(copy_dir, decision="vote")
    with pytest.raises(PolicyError, match="decision 'vote'"):
        PolicyRuntime.load(copy_dir)
    _edit_card(copy_dir, decision="sample", temperature=0)
    with pytest.raises(PolicyError, match="temperature"):
        PolicyRuntime.load(copy_dir)


def test_a_low_temperature_sharpens_sampling(copy_dir):
    scn = Scenario("s", np.zeros(GRID, dtype=bool), ((0, 0), (1, 0)), (0, 0), 10)
    obs, masks = _obs(2), np.ones((2, 5), dtype=bool)

    def share_of_best(temperature: float) -> float:
        _edit_card(copy_dir, decision="sample", temperature=temperature)
        rt = PolicyRuntime.load(copy_dir, num_threads=None)
        rt.reset(scn, seed=1)
        picks = np.concatenate([rt.act(obs, masks, claims=False) for _ in range(200)])
        return float(np.mean(picks == 1))

    assert share_of_best(0.2) > share_of_best(1.0) + 0.2


def test_sampling_respects_masks_and_the_reset_seed(policy_dir):
    rt = PolicyRuntime.load(policy_dir, num_threads=None)
    scn = Scenario("s", np.zeros(GRID, dtype=bool), ((0, 0), (1, 0)), (0, 0), 10)
    masks = np.ones((2, 5), dtype=bool)
    masks[:, 1] = False
    rt.reset(scn, seed=5)
    first = [rt.act(_obs(2), masks, greedy=False).tolist() for _ in range(30)]
    rt.reset(scn, seed=5)
    again = [rt.act(_obs(2), masks, greedy=False).tolist() for _ in range(30)]
    assert first == again
    assert all(a != 1 for row in first for a in row)
    assert len({a for row in first for a in row}) > 1


def test_smaller_observations_are_padded_with_obstacles(policy_dir):
    rt = PolicyRuntime.load(policy_dir, expect_grid=(6, 7), num_threads=None)
    small = _obs(2, (6, 7))
    padded = pad_observations(small, GRID)
    assert padded.shape == (2, 7, *GRID)
    assert padded[:, 0, 6:, :].all() and padded[:, 0, :, 7:].all()
    assert not padded[:, 1:, 6:, :].any()
    np.testing.assert_array_equal(rt.logits(small), rt.logits(padded))


def test_refuses_an_area_larger_than_its_grid(policy_dir):
    with pytest.raises(PolicyError, match=r"12x10 does not fit the policy's 8x10"):
        PolicyRuntime.load(policy_dir, expect_grid=(12, 10))
    rt = PolicyRuntime.load(policy_dir, num_threads=None)
    big = Scenario("big", np.zeros((9, 10), dtype=bool), ((0, 0),), (0, 0), 10)
    with pytest.raises(PolicyError, match="larger than"):
        rt.reset(big, 0)
    with pytest.raises(PolicyError, match="larger than"):
        rt.logits(_obs(1, (9, 10)))


def test_refuses_a_replaced_file(copy_dir):
    data = bytearray((copy_dir / "policy.pt").read_bytes())
    data[-30] ^= 0xFF
    (copy_dir / "policy.pt").write_bytes(bytes(data))
    with pytest.raises(PolicyError, match="sha256"):
        PolicyRuntime.load(copy_dir)


def test_refuses_a_card_edited_after_export(copy_dir):
    _edit_card(copy_dir, seal=False, num_agents=7)
    with pytest.raises(PolicyError, match="does not match its digest"):
        PolicyRuntime.load(copy_dir)


def test_refuses_policy_and_card_sha256_replaced_together(copy_dir):
    # what the policy.pt hash alone missed: a new file plus its hash written into the card
    data = bytearray((copy_dir / "policy.pt").read_bytes())
    data[-30] ^= 0xFF
    (copy_dir / "policy.pt").write_bytes(bytes(data))
    _edit_card(copy_dir, seal=False, sha256=hashlib.sha256(bytes(data)).hexdigest())
    with pytest.raises(PolicyError, match="does not match its digest"):
        PolicyRuntime.load(copy_dir)
    # what it does not stop: whoever recomputes the digest gets past it (no key, no signature)
    reseal_card(copy_dir)
    with pytest.raises(PolicyError, match="not a TorchScript file"):
        PolicyRuntime.load(copy_dir)


def test_refuses_a_card_without_a_digest_until_resealed(copy_dir):
    path = copy_dir / "card.json"
    card = json.loads(path.read_text())
    del card["digest"]
    path.write_text(json.dumps(card))
    with pytest.raises(PolicyError, match=r"no digest.*reseal_card"):
        PolicyRuntime.load(copy_dir, num_threads=None)
    reseal_card(copy_dir)
    assert PolicyRuntime.load(copy_dir, num_threads=None).card.num_agents == card["num_agents"]


@pytest.mark.parametrize(
    "changes",
    [{"num_agents": -1}, {"num_agents": "3"}, {"train_steps": 1.5}, {"sha256": "abc"}],
)
def test_a_malformed_field_is_never_sealed(copy_dir, changes):
    _edit_card(copy_dir, seal=False, **changes)
    with pytest.raises(PolicyError, match=r"malformed card field|sha256"):
        reseal_card(copy_dir)


def test_refuses_other_channels(copy_dir):
    _edit_card(copy_dir, channels=["obstacle", "self", "teammates", "explored", "frontier"])
    with pytest.raises(PolicyError, match="channel tuple"):
        PolicyRuntime.load(copy_dir)
    with pytest.raises(PolicyError, match="channel tuple"):
        PolicyRuntime.load(copy_dir, expect_channels=("a", "b"))


def test_refuses_another_spec_version(copy_dir):
    _edit_card(copy_dir, obs_spec_version=99)
    with pytest.raises(PolicyError, match="spec version 99"):
        PolicyRuntime.load(copy_dir)


def test_a_spec_1_policy_flies_declared_areas_only(copy_dir):
    # spec 1 read the true obstacles: the same observation as spec 2 where all are declared
    _edit_card(copy_dir, obs_spec_version=1)
    assert PolicyRuntime.load(copy_dir).card.obs_spec_version == 1
    with pytest.raises(PolicyError, match="with hidden obstacles it needs version 2"):
        PolicyRuntime.load(copy_dir, hidden_terrain=True)
    _edit_card(copy_dir, obs_spec_version=2)
    assert PolicyRuntime.load(copy_dir, hidden_terrain=True).card.obs_spec_version == 2


def test_refuses_another_action_table(copy_dir):
    _edit_card(copy_dir, actions=["WAIT", "DOWN", "UP", "LEFT", "RIGHT"])
    with pytest.raises(PolicyError, match="action table"):
        PolicyRuntime.load(copy_dir)


def test_refuses_another_format(copy_dir):
    _edit_card(copy_dir, format="onnx")
    with pytest.raises(PolicyError, match="format 'onnx'"):
        PolicyRuntime.load(copy_dir)


def test_refuses_missing_or_broken_files(copy_dir, tmp_path):
    with pytest.raises(PolicyError, match="no such policy folder"):
        PolicyRuntime.load(tmp_path / "absent")
    (copy_dir / "card.json").write_text("{not json")
    with pytest.raises(PolicyError, match="not valid JSON"):
        PolicyRuntime.load(copy_dir)
    (copy_dir / "card.json").write_text(json.dumps({"name": "x"}))
    with pytest.raises(PolicyError, match="missing card field"):
        PolicyRuntime.load(copy_dir)


def test_refuses_a_file_that_is_not_torchscript(copy_dir):
    junk = b"not a model"
    (copy_dir / "policy.pt").write_bytes(junk)
    _edit_card(copy_dir, sha256=hashlib.sha256(junk).hexdigest())
    with pytest.raises(PolicyError, match="not a TorchScript file"):
        PolicyRuntime.load(copy_dir)


def test_importing_onboard_does_not_import_torch():
    import subprocess
    import sys

    code = "import sys, uavfleet.onboard; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
