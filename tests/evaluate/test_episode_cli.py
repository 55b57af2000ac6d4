"""The ``uavfleet sim`` command: one rendered episode with a baseline."""

import json

import pytest

from uavfleet.cli import main
from uavfleet.core.scenario import scenario_from_dict


@pytest.fixture
def make_scenario():
    def make(grid, starts, base, max_steps=100):
        return scenario_from_dict(
            {
                "name": "hand",
                "grid": list(grid),
                "starts": [list(x) for x in starts],
                "base": list(base),
                "max_steps": max_steps,
            }
        )

    return make


@pytest.mark.parametrize("policy", ["greedy", "random"])
def test_sim_command_runs_an_episode_and_writes_the_figure(tmp_path, capsys, policy):
    rc = main(
        [
            "sim",
            "--env",
            "random:8x9:0.1:2:steps=150",
            "--policy",
            policy,
            "--seed",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "coverage" in out and "+---------+" in out
    assert (tmp_path / "coverage.png").stat().st_size > 1000
    if policy == "greedy":
        metrics = json.loads(out[out.index("{") : out.rindex("}") + 1])
        assert metrics["coverage"] == 1.0 and metrics["all_returned"]


def test_sim_command_json_and_scenario_file(tmp_path, capsys, make_scenario):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(make_scenario(["....", "...."], [(0, 0)], (0, 0)).to_dict()))
    assert (
        main(["sim", "--env", str(path), "--json", "--comm", "per-agent", "--comm-loss", "0.5"])
        == 0
    )
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["coverage"] == 1.0 and metrics["scenario"] == "hand"


def test_sim_command_reports_bad_input(capsys, tmp_path):
    assert main(["sim", "--env", "random:0x5:0.1:2"]) == 2
    assert "error:" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"grid": ["..x"]}')
    assert main(["sim", "--env", str(bad)]) == 2
    assert "error:" in capsys.readouterr().err


def test_sim_command_flies_hidden_terrain_and_a_lost_uav(capsys):
    argv = ["sim", "--env", "random:10x10:0.2:3", "--json", "--policy", "greedy"]
    assert main([*argv, "--hidden-obstacles", "1", "--lose-uavs", "1", "--sense-radius", "2"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["coverage"] == 1.0 and len(metrics["lost_agents"]) == 1
    assert metrics["obstacles_found"] == metrics["hidden_obstacles"] > 0
    assert main([*argv, "--sense-radius", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: sense radius must be") and "Traceback" not in err
