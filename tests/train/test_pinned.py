"""The numbers of tiny seeded runs, pinned: a refactor of the training code must not move them.

``tests/train/data/pinned_runs.json`` holds every metric of every update (wall-clock columns
aside) and a checksum of the final weights, for one tiny run per network layout: shared,
IPPO with shared experience, MAPPO, and DAgger followed by PPO. It was written by the code
before the training modules were split up (``python -m tests.train.test_pinned`` rewrites it;
do that only for a change that is meant to change what training computes, and say so).
``data/pre-split-run`` is the DAgger-then-PPO run of that code stopped after two updates (its
checkpoint and metrics.csv), so a resume of a checkpoint written before the split is checked too.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest
import torch

from uavfleet.train.checkpoint import load_checkpoint_file
from uavfleet.train.config import from_dict
from uavfleet.train.metrics import read_metrics

from .conftest import TINY

PINNED = Path(__file__).parent / "data" / "pinned_runs.json"
PRE_SPLIT_RUN = Path(__file__).parent / "data" / "pre-split-run"
#: Columns that depend on the machine's speed, not on the computation.
_CLOCK = ("time/elapsed_s", "charts/SPS")
RUNS: dict[str, dict[str, Any]] = {
    "shared-trunk": {"mode": "shared", "shared_trunk": True},
    "ippo-share-exp": {"mode": "ippo", "share_experience": True},
    "mappo": {"mode": "mappo"},
    "dagger-then-ppo": {
        "mode": "shared",
        "imitate_teacher": "greedy-noholes",
        "imitate_rounds": 2,
        "imitate_steps": 8 * 20,
        "imitate_epochs": 1,
    },
}


def run_numbers(name: str, out: Path, resume: bool = False) -> dict[str, Any]:
    from uavfleet.train.pipeline import train

    cfg = from_dict({**TINY, "total_steps": 8 * 16 * 3, "seed": 7, **RUNS[name]})
    train(cfg, out, export=False, resume=resume)
    rows = [
        {k: v for k, v in row.items() if k not in _CLOCK}
        for row in read_metrics(out / "metrics.csv")
    ]
    nets = load_checkpoint_file(out / "checkpoint.pt")["nets"]
    weights = {k: float(v.double().abs().sum()) for k, v in sorted(nets.items())}
    return {"rows": rows, "weights": weights}


def _same(got: float, want: float) -> bool:
    if math.isnan(want):
        return math.isnan(got)
    return got == pytest.approx(want, rel=1e-6, abs=1e-9)


def _assert_pinned(got: dict[str, Any], want: dict[str, Any]) -> None:
    assert len(got["rows"]) == len(want["rows"]) == 3
    for i, (g, w) in enumerate(zip(got["rows"], want["rows"], strict=True)):
        # A column added since the pins were written (a feature these runs do not use) must
        # be empty in them; every pinned column must still be there.
        assert set(w) <= set(g)
        assert all(g[k] is None or math.isnan(g[k]) for k in set(g) - set(w)), g
        moved = {k: (g[k], w[k]) for k in w if not _same(g[k], w[k])}
        assert not moved, f"update {i + 1}: {moved}"
    assert list(got["weights"]) == list(want["weights"])
    moved = {k: v for k, v in got["weights"].items() if not _same(v, want["weights"][k])}
    assert not moved, moved


@pytest.mark.parametrize("name", list(RUNS))
def test_a_tiny_seeded_run_gives_the_pinned_numbers(tmp_path, name):
    torch.set_num_threads(1)
    _assert_pinned(run_numbers(name, tmp_path), json.loads(PINNED.read_text())[name])


def test_a_checkpoint_written_before_the_split_resumes(tmp_path, caplog):
    # Networks, optimizer, generators and counters always come back; the environments only
    # while the simulator's classes are those the checkpoint was written with (the simulator
    # has changed since, so today it resumes on fresh episodes and says so). With its
    # environments back, the resumed update is the pinned one exactly.
    torch.set_num_threads(1)
    shutil.copytree(PRE_SPLIT_RUN, tmp_path, dirs_exist_ok=True)
    want = json.loads(PINNED.read_text())["dagger-then-ppo"]
    with caplog.at_level("WARNING"):
        got = run_numbers("dagger-then-ppo", tmp_path, resume=True)
    assert not (tmp_path / "imitation.csv").exists()  # the rounds were not flown again
    for g, w in zip(got["rows"][:2], want["rows"][:2], strict=True):  # rows before it are kept
        assert all(_same(g[k], w[k]) for k in w), (g, w)
    assert got["rows"][2]["global_step"] == want["rows"][2]["global_step"]
    if "fresh episodes" in caplog.text:
        return
    _assert_pinned(got, want)


if __name__ == "__main__":  # rewrite the pinned numbers (see the module docstring)
    import tempfile

    torch.set_num_threads(1)
    pinned = {}
    for run in RUNS:
        with tempfile.TemporaryDirectory() as tmp:
            pinned[run] = run_numbers(run, Path(tmp))
    PINNED.parent.mkdir(exist_ok=True)
    PINNED.write_text(json.dumps(pinned, indent=1, allow_nan=True) + "\n")
    print(f"wrote {PINNED}", file=sys.stderr)
