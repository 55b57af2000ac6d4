"""``uavfleet eval`` end to end on a tiny suite, through the real simulator."""

import json
import math
import shutil
import sys

import pytest

from tests.evaluate.conftest import make_policy_dir, tiny_scenarios
from uavfleet.cli import main
from uavfleet.core.card import update_card
from uavfleet.evaluate.runner import EvalOptions, MethodSpec, evaluate

ROW_FIELDS = {
    "method",
    "scenario",
    "coverage",
    "overlap",
    "makespan",
    "steps",
    "lower_bound",
    "returned",
    "illegal_moves",
    "seed",
    "makespan_ratio",
    "all_returned",
}


def _rows(out):
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def test_eval_writes_results_table_and_figures(suite_file, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["eval", "--suite", str(suite_file), "--baselines", "all", "--out", str(out)])
    assert rc == 0
    rows = _rows(out)
    assert len(rows) == 6 * 3
    assert all(ROW_FIELDS <= set(r) for r in rows)
    assert [r["method"] for r in rows[:3]] == ["random"] * 3
    assert {r["scenario"] for r in rows} == {"tiny-0", "tiny-1", "tiny-2"}
    for r in rows:
        if r["method"] in ("greedy", "greedy-noholes", "partition", "partition-static"):
            assert r["coverage"] == 1.0 and r["makespan"] >= r["lower_bound"]
            assert r["makespan_ratio"] == r["makespan"] / r["lower_bound"]
    table = (out / "table.md").read_text()
    assert "3 maps x 1 seed(s)" in table and "| partition |" in table
    assert "Makespan/LB median" in table and "Return success %" in table
    for stem in ("coverage", "overlap", "makespan", "makespan_ratio", "full_coverage"):
        assert (out / f"bar_{stem}.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "coverage_maps.png").stat().st_size > 1000
    assert "| greedy-noholes |" in capsys.readouterr().out


def test_same_rows_every_time_and_with_two_workers(suite_file):
    methods = [MethodSpec.for_baseline(n) for n in ("frontier-walk", "partition")]
    scns = tiny_scenarios()
    opts = EvalOptions(comm="per-agent", comm_loss=0.3, comm_delay=1, chunk_size=2, seeds=2)
    one = evaluate(methods, scns, opts, workers=1)
    again = evaluate(methods, scns, opts, workers=1)
    two = evaluate(methods, scns, opts, workers=2)
    assert one.rows == again.rows == two.rows
    assert len(one.rows) == 2 * 3 * 2
    # both repeats ran with their own seeds; each method saw the same ones
    seeds = {(r["method"], r["repeat"], r["scenario"]): r["seed"] for r in one.rows}
    assert (
        seeds[("partition", 1, "tiny-2")]
        == seeds[("frontier-walk", 1, "tiny-2")]
        != seeds[("partition", 0, "tiny-2")]
    )


def test_sweep_runs_each_loss_rate(suite_file, tmp_path):
    out = tmp_path / "sweep"
    argv = ["eval", "--suite", str(suite_file), "--baselines", "greedy", "--out", str(out)]
    rc = main([*argv, "--sweep", "--sweep-losses", "0,0.5", "--maps", "2", "--no-progress"])
    assert rc == 0
    rows = _rows(out)
    assert sorted({(r["comm"], r["comm_loss"]) for r in rows}) == [
        ("per-agent", 0.0),
        ("per-agent", 0.5),
    ]
    assert (out / "sweep_coverage.png").exists() and (out / "sweep_makespan.png").exists()
    assert "loss 0.5" in (out / "table.md").read_text()


def test_learned_policy_with_and_without_fallback(suite_file, tmp_path, waiting_policy):
    argv = ["eval", "--suite", str(suite_file), "--baselines", "none", "--no-progress"]
    assert main([*argv, "--policy", str(waiting_policy), "--out", str(tmp_path / "a")]) == 0
    plain = _rows(tmp_path / "a")
    assert {r["method"] for r in plain} == {"always-wait"}
    # it only moves when the simulator flies it home at the end of the budget
    assert all(r["makespan"] is None and r["fallback_decisions"] is None for r in plain)
    argv += ["--policy", str(waiting_policy), "--fallback", "2", "--out", str(tmp_path / "b")]
    assert main(argv) == 0
    rescued = _rows(tmp_path / "b")
    assert all(r["coverage"] == 1.0 and r["fallback_decisions"] > 0 for r in rescued)
    assert "Fallback decisions %" in (tmp_path / "b" / "table.md").read_text()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--baselines", "greedie"], "unknown baseline 'greedie'"),
        (["--comm", "shared", "--comm-loss", "0.2"], "need --comm per-agent"),
        (["--comm-loss", "1.5"], "loss"),
        (["--policy", "/nonexistent/policy"], "no such folder"),
        (["--sweep", "--sweep-losses", "0,x"], "sweep-losses"),
        (["--sense-radius", "0"], "sense radius must be"),
        (["--hidden-obstacles", "2"], "hidden_obstacles must be a share in [0, 1]"),
        (["--lose-uavs", "-1"], "lose_uavs must be a whole number >= 0"),
        (["--lose-uavs", "2"], "at least one of the 2 UAVs"),
        (["--sweep", "--robustness"], "two studies"),
        (["--baselines", "greedy", "--against", "partition"], "--against partition: not a method"),
    ],
)
def test_bad_options_exit_2_with_a_message(suite_file, tmp_path, capsys, extra, message):
    argv = ["eval", "--suite", str(suite_file), "--out", str(tmp_path / "o"), "--no-progress"]
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err


def test_bad_suite_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{"scenarios": [{"name": "r", "grid": ["...", ".."], "starts": [[0, 0]], '
        '"base": [0, 0], "max_steps": 9}]}'
    )
    assert main(["eval", "--suite", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "ragged" in capsys.readouterr().err
    assert main(["eval", "--suite", "no-such-suite", "--out", str(tmp_path / "o")]) == 2
    assert "neither a built-in suite" in capsys.readouterr().err


def test_a_policy_smaller_than_the_maps_is_refused(suite_file, tmp_path, capsys):
    small = make_policy_dir(tmp_path / "small", (4, 4), [1.0, 0.0, 0.0, 0.0, 0.0])
    argv = ["eval", "--suite", str(suite_file), "--baselines", "none", "--policy", str(small)]
    assert main([*argv, "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "cannot fly scenario" in capsys.readouterr().err


def test_record_writes_the_figures_into_the_policy_card(
    suite_file, tmp_path, waiting_policy, monkeypatch, capsys
):
    policy = tmp_path / "always-wait"  # a copy: the module's fixture stays as it was
    shutil.copytree(waiting_policy, policy)

    def run(*extra):
        argv = ["eval", "--suite", str(suite_file), "--policy", str(policy)]
        argv += ["--baselines", "greedy", "--no-progress", "--record", *extra]
        monkeypatch.setattr(sys, "argv", ["uavfleet", *argv])  # the command the card records
        assert main(argv) == 0

    run("--out", str(tmp_path / "a"))
    run("--out", str(tmp_path / "b"), "--sweep", "--sweep-losses", "0.3", "--comm-delay", "1")
    run("--out", str(tmp_path / "a"), "--force")  # the same command again replaces its entry
    card = json.loads((policy / "card.json").read_text())
    runs = card["evaluation"]["runs"]
    assert len(runs) == 2 and all(r["maps"] == 3 for r in runs)
    assert (
        runs[0]["command"].startswith("uavfleet eval --suite") and "--sweep" in runs[0]["command"]
    )
    shared, lossy = runs[1]["conditions"][0], runs[0]["conditions"][0]
    assert (shared["comm"], lossy["comm"], lossy["comm_loss"]) == ("shared", "per-agent", 0.3)
    assert shared["greedy"]["coverage_mean"] == 1.0
    assert shared["always-wait"]["makespan_ratio_median"] is None
    # the sizes it was evaluated on, once per size however often the suite ran
    sizes = sorted({(*s.shape, s.num_agents) for s in tiny_scenarios()})
    assert [(v["rows"], v["cols"], v["uavs"]) for v in card["validated"]] == sizes
    assert {v["suite"] for v in card["validated"]} == {runs[0]["suite"]}
    # the policy still loads: the card stays valid and the file hash is untouched
    from uavfleet.onboard.runtime import PolicyRuntime

    PolicyRuntime.load(policy, num_threads=None)
    capsys.readouterr()
    argv = ["eval", "--suite", str(suite_file), "--baselines", "greedy", "--record"]
    assert main([*argv, "--out", str(tmp_path / "c")]) == 2
    assert "exactly one --policy" in capsys.readouterr().err


def test_robustness_runs_each_condition_alone_and_together(suite_file, tmp_path):
    out = tmp_path / "robust"
    argv = ["eval", "--suite", str(suite_file), "--baselines", "greedy,partition-static"]
    assert main([*argv, "--out", str(out), "--robustness", "--maps", "1", "--no-progress"]) == 0
    rows = _rows(out)
    conds = {(r["hidden_share"], r["lose_uavs"], r["comm_loss"], r["comm_delay"]) for r in rows}
    for want in [(0.0, 0, 0.0, 0), (1.0, 0, 0.0, 0), (0.0, 1, 0.0, 0), (0.0, 0, 0.1, 2)]:
        assert want in conds
    assert (1.0, 1, 0.1, 2) in conds  # all together
    assert len(conds) == 7  # and the sweep's extra levels (no 2 lost of 2 UAVs)
    hidden = [r for r in rows if r["hidden_share"] == 1.0]
    assert all(r["hidden_obstacles"] > 0 and r["obstacles_found"] > 0 for r in hidden)
    lost = [r for r in rows if r["lose_uavs"] == 1]
    assert all(len(r["lost_agents"]) == 1 for r in lost)
    assert all(r["survivor_lower_bound"] > r["lower_bound"] for r in lost)
    assert all(r["coverage"] == 1.0 for r in rows if r["method"] == "greedy")
    table = (out / "table.md").read_text()
    assert "## Robustness" in table and "| greedy | " in table and "surv." in table
    for factor in ("hidden", "lost", "comm"):
        assert (out / f"robustness_{factor}.png").read_bytes()[:4] == b"\x89PNG"


def test_the_robust_suite_flies_its_own_conditions(tmp_path):
    out = tmp_path / "r"
    argv = ["eval", "--suite", "robust-20x20", "--maps", "1", "--baselines", "greedy"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 0
    (row,) = _rows(out)
    assert (row["comm"], row["comm_loss"], row["comm_delay"]) == ("per-agent", 0.1, 2)
    assert row["lose_uavs"] == 1 and len(row["lost_agents"]) == 1
    assert row["hidden_obstacles"] > 0 and row["coverage"] == 1.0
    assert main([*argv, "--out", str(out), "--no-progress", "--comm", "shared", "--force"]) == 0
    assert _rows(out)[0]["comm"] == "shared"  # the command line wins


def test_a_spec_1_policy_is_refused_on_hidden_terrain(suite_file, tmp_path, capsys):
    old = make_policy_dir(tmp_path / "old", (6, 9), [0.0, 1.0, 1.0, 1.0, 1.0])
    update_card(old, obs_spec_version=1)
    argv = ["eval", "--suite", str(suite_file), "--baselines", "none", "--policy", str(old)]
    argv += ["--maps", "1", "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0  # declared maps: served
    assert main([*argv, "--out", str(tmp_path / "b"), "--hidden-obstacles", "0.5"]) == 2
    assert "with hidden obstacles it needs version 2" in capsys.readouterr().err


def test_against_adds_the_paired_ratio_of_each_method(suite_file, tmp_path):
    out = tmp_path / "out"
    argv = ["eval", "--suite", str(suite_file), "--baselines", "greedy,random", "--out", str(out)]
    assert main([*argv, "--against", "greedy", "--against", "random", "--no-progress"]) == 0
    table = (out / "table.md").read_text()
    assert "## Paired against greedy" in table and "## Paired against random" in table
    assert (out / "paired_greedy.png").stat().st_size > 0 and (out / "paired_random.png").exists()
    line = next(row for row in table.splitlines() if row.startswith("| random | comm"))
    ratio = float(line.split("|")[4])
    # The figure is the geometric mean of the maps' own ratios (a failure at its step budget).
    rows = _rows(out)
    span = {(r["method"], r["scenario_index"]): r["makespan"] or r["steps"] for r in rows}
    logs = [math.log(span[("random", i)] / span[("greedy", i)]) for m, i in span if m == "greedy"]
    assert ratio == pytest.approx(math.exp(sum(logs) / len(logs)), abs=5e-4)
    # Against itself a method has no row; against random, greedy's ratio is the inverse.
    against_greedy, against_random = table.split("## Paired against random")
    assert not any(row.startswith("| greedy | comm") for row in against_greedy.splitlines())
    back = next(row for row in against_random.splitlines() if row.startswith("| greedy | comm"))
    assert float(back.split("|")[4]) == pytest.approx(1 / ratio, abs=1e-3)
