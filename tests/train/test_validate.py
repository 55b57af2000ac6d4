"""The validation loop."""

from __future__ import annotations

import numpy as np

from uavfleet.onboard.runtime import PolicyRuntime
from uavfleet.train.pipeline import train
from uavfleet.train.validate import run_policy, validation_scenarios


def test_validation_maps_are_seeded_and_distinct():
    a, b = validation_scenarios(3, shape=(6, 7), agents=2), validation_scenarios(3, shape=(6, 7))
    assert [s.shape for s in a] == [(6, 7)] * 3 and a[0].num_agents == 2
    assert np.array_equal(a[1].obstacles, b[1].obstacles)
    assert not np.array_equal(a[0].obstacles, a[1].obstacles)


def test_run_policy_on_smaller_maps_pads_them(tmp_path, tiny_config):
    result = train(tiny_config.replace(total_steps=8 * 16), tmp_path)
    runtime = PolicyRuntime.load(result.policy_dir, num_threads=None)
    maps = validation_scenarios(4, shape=(5, 6), agents=2)
    summary = run_policy(
        runtime, [m.__class__(m.name, m.obstacles, m.starts, m.base, 20) for m in maps]
    )
    assert summary["maps"] == 4
    assert 0.0 < summary["coverage_mean"] <= 1.0


def test_write_suite_saves_the_validation_maps_for_eval(tmp_path):
    import subprocess
    import sys

    from tests.cli_run import ROOT, cli_env
    from uavfleet.core.scenario import load_suite

    path = tmp_path / "runs" / "val.json"  # a folder that does not exist yet
    argv = [sys.executable, "-m", "uavfleet.train.validate", "--write-suite", str(path)]
    done = subprocess.run([*argv, "--maps", "4"], cwd=ROOT, env=cli_env(), capture_output=True)
    assert done.returncode == 0, done.stderr
    saved = load_suite(path)
    assert [s.name for s in saved] == [f"val-{i:03d}" for i in range(4)]
    for got, want in zip(saved, validation_scenarios(4), strict=True):
        assert np.array_equal(got.obstacles, want.obstacles) and got.starts == want.starts
    # A file already there is left as it was, with one line that says so.
    before = path.read_bytes()
    done = subprocess.run(
        [*argv, "--maps", "2"], cwd=ROOT, env=cli_env(), capture_output=True, text=True
    )
    assert (
        done.returncode == 2 and "already exists" in done.stderr and "Traceback" not in done.stderr
    )
    assert path.read_bytes() == before
    # With neither a policy nor a suite to write, one line says what to give.
    done = subprocess.run(argv[:3], cwd=ROOT, env=cli_env(), capture_output=True, text=True)
    assert done.returncode == 2 and "give a POLICY_DIR" in done.stderr
