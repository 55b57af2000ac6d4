"""The CLI fails safe: bad input gets one ``error:`` line and exit status 2, output is never
replaced without ``--force``, and a bug gets its own status, never 1 and never a traceback."""

from __future__ import annotations

import json
import logging
import os
import shutil
from pathlib import Path

import pytest

from tests.cli_run import ROOT, one_line_error, uavfleet
from uavfleet import cli
from uavfleet.cli import COMMANDS, EXIT_INTERNAL, main

AREA = str(ROOT / "examples" / "areas" / "demo-field.json")
FLY = ["fly", "--vehicle", "udpin:127.0.0.1:14550", "--id", "0", "--uavs", "1"]
FLY += ["--mission", "m", "--area", AREA, "--policy", "baseline:greedy"]
STATUS = ["mesh", "status", "--mission", "m", "--connect", "tcp/127.0.0.1:9"]


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    where = tmp_path_factory.mktemp("inputs")
    a_file = where / "a-file"
    a_file.write_text("not a folder\n")
    latin1 = where / "latin1.toml"
    latin1.write_bytes(b'env = "random:20x20:0.1:3" # caf\xe9\n')
    return {"file": a_file, "latin1": latin1, "dir": where}


#: argv (with {file}/{latin1}/{dir} placeholders) -> a fragment of the one error line.
REFUSED = [
    (["sim", "--env", "random:20x20:0.1:3:steps=abc"], "steps must be an integer in 1..1000000"),
    (["sim", "--env", "random:20x20:1..2:3"], "density"),
    (["sim", "--env", "random:5000x5000:0.1:3"], "1..256"),
    (["sim", "--env", "random:20x20:0.1:3:min=30x30"], "larger than the map"),
    (["sim", "--seed", "-1"], "--seed: must be an integer >= 0"),
    (["--log-level", "loud", "sim"], "--log-level"),
    (["sim", "--log-level", "loud"], "--log-level"),
    (["sim", "--out", "{file}"], "is a file"),
    (["train", "--out", "{file}"], "is a file"),
    (["eval", "--suite", "paper-20x20", "--out", "{file}"], "is a file"),
    (["export", "x", "--out", "{file}"], "is a file"),
    (["eval", "--suite", "paper-20x20", "--policy", "{file}"], "is a file; give the policy"),
    (["train", "--out", "r", "--config", "{latin1}"], "not UTF-8"),
    (["train", "--out", "r", "--set", "gamma=abc"], "gamma = 'abc': expected float"),
    ([*FLY, "--patience", "-3"], "--patience"),
    ([*FLY, "--alt-m", "nan"], "--alt-m: wants a finite number"),
    ([*FLY, "--alt-m", "-5"], "--alt-m: must be a number in (0, 10000]"),
    ([*FLY[:6], "0", *FLY[7:]], "--uavs: must be an integer >= 1"),
    ([*FLY[:2], "udp:127.0.0.1", *FLY[3:]], "after 'udp:'"),
    ([*FLY[:-1], "baseline:nope"], "greedy-noholes, partition"),
    ([*STATUS, "--timeout", "nan"], "--timeout"),
    ([*STATUS, "--timeout", "-1"], "--timeout"),
    # 1e300 s overflowed Zenoh's milliseconds and was reported as "no connection"
    ([*STATUS, "--timeout", "1e300"], "--timeout: must be a number in (0, 3600]"),
    # a broken Zenoh config was reported as "no connection"; and no Rust source path
    ([*STATUS, "--zenoh-config", "{file}"], "zenoh config file"),
    (["mock-vehicle", "--home", "1,2,nan", "--duration", "5"], "--home: wants finite numbers"),
    (["mock-vehicle", "--home", "91,2"], "latitude"),
    (["sim", "--comm", "shared", "--comm-loss", "0.3"], "need --comm per-agent"),
    (["eval", "--suite", "paper-20x20", "--comm", "shared", "--comm-loss", "0.3"], "per-agent"),
    # Found by probing each command with huge, empty and wrong-kind values (issue 12's class):
    # each was an internal error (a numba typing error, an overflow, a 65 TiB allocation, a
    # UnicodeDecodeError), a memory hang, or a message that named the wrong mistake.
    (["sim", "--env", "random:20x20:0.1:3:steps=99999999999999999999"], "1..1000000"),
    (["sim", "--sense-radius", "99999999999999999999"], "sense radius must be a whole"),
    (["sim", "--env", "random:20x20:0.1:3:sense=1000"], "in 1..256"),
    (["sim", "--comm-delay", "1000000000000"], "comm delay must be in 0..1000"),
    (["sim", "--env", "{latin1}"], "is not UTF-8 text"),
    (["eval", "--suite", "{latin1}"], "is not UTF-8 text"),
    (["sim", "--env", ""], "empty env spec"),
    (["eval", "--suite", "paper-20x20", "--seeds", "99999999999999999999"], "--seeds"),
    (["train", "--out", "r", "--seed", "99999999999999999999"], "seed = 99999999999999999999"),
    (["train", "--out", "r", "--set", "seed=-1"], "seed = -1: must be in 0..4294967295"),
    (["train", "--out", "r", "--set", "num_envs=99999999999999999999"], "num_envs = "),
    (["train", "--out", "r", "--set", "rewards.new_cell=nan"], "finite numbers"),
    ([*FLY, "--policy", "{file}"], "is a file; give the policy folder"),
    # the summary is written after the flight: where it cannot go is refused before take-off
    ([*FLY, "--summary", "{dir}"], "--summary: "),
    ([*FLY, "--summary", "/proc/uavfleet/summary.json"], "/proc/uavfleet"),
    ([*FLY, "--alt-m", "1e39"], "--alt-m: must be a number in (0, 10000]"),
    ([*FLY, "--cell-size-m", "nan"], "--cell-size-m: wants a finite number"),
    (["gcs", "--replay", "x", "--alt-m", "1e39"], "--alt-m"),
    (["plan", "export", "--area", AREA, "--out", "p.plan", "--alt-m", "-1"], "--alt-m"),
    (["mesh", "--mission", "m", "--store", "{file}"], "--store: "),
    (["mock-vehicle", "--time-scale", "1e300", "--duration", "1"], "--time-scale: must be"),
    # the demo said "agent 0 exited at start: --target-resend-s ... got 0.000", and "File exists"
    (["demo", "--time-scale", "1e300"], "--time-scale: must be a number in (0, 1000]"),
    (["demo", "--out", "{file}"], "--out: "),
    (["export", "x", "--out", "p", "--evaluation", "{latin1}"], "--evaluation"),
    # an empty key (say --signing-key "$KEY" with KEY unset) flew unsigned without a word
    ([*FLY, "--signing-key", ""], "empty MAVLink signing key"),
    (["mock-vehicle", "--signing-key", "", "--duration", "1"], "empty MAVLink signing key"),
]


@pytest.mark.parametrize(
    ("argv", "fragment"), REFUSED, ids=[" ".join(argv)[-60:] for argv, _ in REFUSED]
)
def test_bad_input_is_one_line_and_exit_2(argv, fragment, files, tmp_path):
    argv = [a.format(**files) for a in argv]
    done = uavfleet(argv, cwd=tmp_path, timeout=60)
    line = one_line_error(done)
    assert done.returncode == 2, done.stderr
    assert fragment in line
    assert "<class" not in line and "'all'" not in line and ".cargo" not in line
    assert done.stdout == ""  # nothing started: the mock vehicle never says it is up
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # and nothing was written


def test_resume_refuses_what_it_would_drop(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"an earlier run")
    dropped = [["--set", "gamma=0.5"], ["--env", "random:10x10:0.1:2"], ["--seed", "0"]]
    dropped += [["--preset", "fast"], ["--mode", "ippo"], ["--config", str(run / "c.toml")]]
    # in this process: the refusal is main's, the same one line as a shell sees (one process,
    # not six, pays for the training stack's imports)
    for extra in dropped:
        assert main(["train", "--out", str(run), "--resume", *extra]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert err.startswith("error: --resume keeps the config") and extra[0] in err, err
    assert (run / "checkpoint.pt").read_bytes() == b"an earlier run"


def test_export_never_replaces_a_policy_without_force(tmp_path):
    policy = tmp_path / "paper-20x20"
    shutil.copytree(ROOT / "policies" / "paper-20x20", policy)
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in policy.iterdir()}
    done = uavfleet(["export", str(tmp_path / "no-run"), "--out", str(policy)], timeout=60)
    assert done.returncode == 2
    assert "pass --force" in one_line_error(done)
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in policy.iterdir()} == before
    # with --force it goes on, to the next check (here: there is no checkpoint)
    done = uavfleet(["export", str(tmp_path / "no-run"), "--out", str(policy), "--force"])
    assert done.returncode == 2 and "no checkpoint" in one_line_error(done)


def test_eval_never_replaces_results_without_force(tmp_path, capsys):
    out = tmp_path / "eval"
    argv = ["eval", "--suite", "paper-20x20", "--maps", "1", "--baselines", "greedy"]
    argv += ["--no-progress", "--out", str(out)]
    assert main(argv) == 0
    first = (out / "results.jsonl").read_bytes()
    (out / "results.jsonl").write_bytes(first + b"\n")  # mark it, to see a rewrite
    capsys.readouterr()
    assert main([*argv, "--seed", "5"]) == 2
    assert "already holds results.jsonl" in capsys.readouterr().err
    assert (out / "results.jsonl").read_bytes() == first + b"\n"
    assert main([*argv, "--seed", "5", "--force"]) == 0
    assert (out / "results.jsonl").read_bytes() not in (first, first + b"\n")


def test_a_crash_while_recording_leaves_the_card_whole(tmp_path, monkeypatch, capsys):
    import uavfleet.core.atomic as atomic

    policy = tmp_path / "policy"
    shutil.copytree(ROOT / "policies" / "paper-20x20", policy)
    card = (policy / "card.json").read_bytes()
    names = sorted(p.name for p in policy.iterdir())
    real_replace = os.replace

    def power_cut(src, dst):
        if Path(dst).name == "card.json":
            raise OSError(5, "Input/output error", str(dst))
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", power_cut)
    argv = ["eval", "--suite", "paper-20x20", "--maps", "1", "--baselines", "none"]
    argv += ["--policy", str(policy), "--record", "--no-progress", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "Input/output error" in capsys.readouterr().err
    assert (policy / "card.json").read_bytes() == card
    assert sorted(p.name for p in policy.iterdir()) == names  # and no temporary file left


def test_sim_and_eval_apply_one_comm_rule():
    """A loss alone selects the per-agent model in both; ``uavfleet sim`` used to ignore it."""
    lossy = uavfleet(["sim", "--json", "--comm-loss", "0.3"], timeout=60)
    explicit = uavfleet(["sim", "--json", "--comm", "per-agent", "--comm-loss", "0.3"])
    shared = uavfleet(["sim", "--json"], timeout=60)
    assert lossy.returncode == explicit.returncode == shared.returncode == 0
    assert json.loads(lossy.stdout) == json.loads(explicit.stdout) != json.loads(shared.stdout)


def test_an_unexpected_exception_is_one_line_with_its_own_status(monkeypatch, capsys):
    import uavfleet.evaluate.episode_cli as episode_cli

    def broken(args):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(episode_cli, "run", broken)
    assert main(["sim"]) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" in err and "RuntimeError: boom" in err
    assert "Traceback" not in err
    assert EXIT_INTERNAL not in (0, 1, 2)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_shows_defaults_and_an_example(command, capsys):
    assert main([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert f"example:\n  uavfleet {command} " in text
    assert "(default: " in text and "--log-level" in text


def test_logging_options_work_after_the_command(monkeypatch):
    import uavfleet.evaluate.episode_cli as episode_cli

    seen = {}
    monkeypatch.setattr(
        episode_cli, "run", lambda args: seen.update(level=logging.getLogger().level) or 0
    )
    assert main(["sim", "--log-level", "debug", "--log-json"]) == 0
    assert seen["level"] == logging.DEBUG
    assert isinstance(logging.getLogger().handlers[0].formatter, cli._JsonFormatter)
    assert main(["--log-level", "error", "sim"]) == 0 and seen["level"] == logging.ERROR


def test_the_preset_weights_go_with_the_preset_specs():
    """The README's ``--preset fast --env random:20x20:0.1:3`` kept the preset's two weights."""
    from uavfleet.train.config import build_config

    assert build_config("fast").env_weights == (3.0, 1.0)
    cfg = build_config("fast", env=("random:20x20:0.1:3",))
    assert cfg.env == ("random:20x20:0.1:3",) and cfg.env_weights == ()
    both = build_config(
        "fast", None, ["env_weights=[1.0, 2.0]"], env=("random:20x20:0.1:3", "random:20x20:0.2:3")
    )
    assert both.env_weights == (1.0, 2.0)  # weights given with the new specs stay


def test_the_flight_log_is_strict_json(tmp_path):
    from uavfleet.onboard.flightlog import FlightLog, to_json

    with FlightLog(tmp_path / "log.jsonl", 0) as log:
        log.write("position", alt_m=float("nan"), battery_pct=float("inf"), cell=(1, 2))

    def refuse(name):
        raise ValueError(f"bare {name} in the log")

    (line,) = (tmp_path / "log.jsonl").read_text().splitlines()
    record = json.loads(line, parse_constant=refuse)
    assert record["alt_m"] is None and record["battery_pct"] is None and record["cell"] == [1, 2]
    assert to_json({"a": [1.5, float("-inf")]}) == '{"a": [1.5, null]}'


@pytest.mark.slow
def test_a_short_training_run_says_what_it_has(tmp_path):
    """No episode ends within one tiny update: the run says so, in words, with the coverage of
    the running episodes, instead of 'last coverage nan, return nan'."""
    argv = ["train", "--preset", "fast", "--env", "random:20x20:0.1:3", "--out", str(tmp_path)]
    argv += ["--set", "num_envs=2", "--set", "num_steps=8", "--set", "minibatch_size=16"]
    argv += ["--total-steps", "16", "--no-export"]
    done = uavfleet(argv, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "no episode has finished in this run yet" in done.stdout
    assert "coverage of the running episodes" in done.stdout and "nan" not in done.stdout
    assert "live=" in done.stderr and "none ended yet" in done.stderr  # the progress bar
    assert (tmp_path / "curves.png").stat().st_size > 0


def test_a_mission_that_ran_and_failed_exits_1(tmp_path):
    # Nothing answers on the vehicle's port: the input was fine, the mission ran (it waited for
    # a vehicle) and failed, so the status is 1, with one line saying why.
    import socket

    from uavfleet.core.ports import free_port

    port = free_port(socket.SOCK_DGRAM)
    argv = [*FLY, "--vehicle", f"udpin:127.0.0.1:{port}", "--ready-timeout-s", "1"]
    done = uavfleet(argv, cwd=tmp_path, timeout=60)
    assert done.returncode == 1, done.stderr
    assert "no heartbeat" in one_line_error(done)
