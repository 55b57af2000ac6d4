"""A policy trained with ``uavfleet train --engine ray`` flies the demo: what Ray makes is a
policy folder like any other, and ``uavfleet demo`` takes it as it is."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.e2e.test_fleet import fly_demo
from tests.train.test_train import _cli_args
from uavfleet.cli import main
from uavfleet.onboard.flightlog import read_flight_log
from uavfleet.onboard.runtime import PolicyRuntime
from uavfleet.train.envs import ConcatVectorEnv
from uavfleet.train.metrics import read_metrics

pytestmark = [pytest.mark.e2e, pytest.mark.zenoh, pytest.mark.slow, pytest.mark.ray]


def _train_on_ray(run, monkeypatch):
    def learner_must_not_step(self, actions):
        raise AssertionError("the learner stepped its own environments")

    # the actors are other processes: only the learner's env is patched
    with monkeypatch.context() as patched:
        patched.setattr(ConcatVectorEnv, "step", learner_must_not_step)
        # a few updates on 6x6 maps with 2 UAVs: the policy's grid holds the 5x6 field
        argv = _cli_args(run, "--total-steps", str(8 * 16 * 2), "--engine", "ray")
        assert main(argv) == 0
    rows = read_metrics(run / "metrics.csv")
    assert [r["update"] for r in rows] == [1, 2]
    assert rows[-1]["global_step"] == 8 * 16 * 2
    assert all(np.isfinite(r["losses/value_loss"]) for r in rows)
    card = json.loads((run / "policy" / "card.json").read_text())
    assert "--engine ray --rollout-workers 2" in card["command"]
    assert card["train_steps"] == 8 * 16 * 2
    runtime = PolicyRuntime.load(run / "policy", num_threads=None)
    obs = np.random.default_rng(2).random((2, 7, 6, 6)).astype(np.float32)
    logits = runtime.logits(obs)
    assert logits.shape == (2, 5) and np.isfinite(logits).all()


async def test_a_ray_trained_policy_flies_the_demo_to_full_coverage(
    ray_local, field_5x6, tmp_path, monkeypatch
):
    run = tmp_path / "run"
    _train_on_ray(run, monkeypatch)

    out = tmp_path / "out"
    summary = await fly_demo(field_5x6, out, uavs=2, policy=str(run / "policy"))
    assert summary["agent_failures"] == {}
    assert summary["coverage"] == 1.0 and summary["returned"] == [0, 1]
    for i in range(2):
        log = read_flight_log(out / "logs" / f"uav_{i}.jsonl")
        (start,) = [r for r in log if r["event"] == "start"]
        assert start["grid"] == [6, 6]  # the Ray policy's grid, not the shipped 20x20 one
