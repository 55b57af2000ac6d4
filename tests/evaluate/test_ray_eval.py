"""``uavfleet eval --engine ray``: the same chunks as Ray tasks give the same results.jsonl."""

import json
import sys

import pytest

from tests.evaluate.conftest import make_policy_dir, tiny_scenarios
from uavfleet.cli import main
from uavfleet.core import UavfleetError
from uavfleet.evaluate.runner import EvalOptions, MethodSpec, evaluate

pytestmark = [pytest.mark.slow, pytest.mark.ray]


def _eval(out, suite_file, *extra):
    argv = ["eval", "--suite", str(suite_file), "--seeds", "2", "--chunk-size", "2"]
    argv += ["--comm", "per-agent", "--comm-loss", "0.2", "--no-progress", "--out", str(out)]
    return main([*argv, *extra])


def test_ray_results_are_the_default_engines_byte_for_byte(ray_local, suite_file, tmp_path):
    policy = make_policy_dir(tmp_path / "pol", (6, 9), [4.0, 2.0, 0.0, 1.0, 3.0])
    methods = ["--baselines", "random,partition", "--policy", str(policy), "--fallback", "3"]
    assert _eval(tmp_path / "local", suite_file, *methods, "--workers", "1") == 0
    assert _eval(tmp_path / "ray", suite_file, *methods, "--engine", "ray") == 0
    local = (tmp_path / "local" / "results.jsonl").read_bytes()
    assert (tmp_path / "ray" / "results.jsonl").read_bytes() == local
    rows = [json.loads(line) for line in local.splitlines()]
    assert len(rows) == 3 * 3 * 2 and len({r["seed"] for r in rows}) == 6
    assert ray_local.is_initialized()  # the shared instance is reused, not shut down


def test_our_error_inside_a_ray_task_comes_back_as_itself(ray_local, tmp_path):
    # a policy folder that vanished after the parent checked it: the task itself raises
    gone = MethodSpec(name="gone", policy_dir=str(tmp_path / "gone"), grid_shape=(6, 9))
    with pytest.raises(UavfleetError) as caught:
        evaluate([gone], tiny_scenarios(), EvalOptions(), engine="ray")
    assert type(caught.value).__module__.startswith("uavfleet")
    assert "gone" in str(caught.value) and "Traceback" not in str(caught.value)


def test_ray_address_without_the_ray_engine_is_refused(suite_file, tmp_path, capsys):
    assert _eval(tmp_path / "out", suite_file, "--ray-address", "auto") == 2
    assert "--ray-address needs --engine ray" in capsys.readouterr().err
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_a_missing_ray_gives_the_install_hint(monkeypatch, suite_file, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    assert _eval(tmp_path / "out", suite_file, "--baselines", "random", "--engine", "ray") == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: --engine ray needs Ray: pip install 'uavfleet[ray]' (or 'ray==2.60.0')"
