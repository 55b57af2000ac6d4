"""Every command probed with generated argument strings, as a careless user would type them.

Each example is a valid base command line of one command with one to three options appended
(later options win in argparse, so a bad value reaches the checks behind the parser), run as a
real ``uavfleet`` process. It must exit 0 or 2 with no traceback, or still be running after a
few seconds (it passed its checks and started: a vehicle, a daemon, a training run); then its
whole process group is killed.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.cli_run import ROOT, cli_env
from uavfleet.cli import COMMANDS, command_parser

pytestmark = pytest.mark.slow

#: Seconds a command may run before it counts as started.
STARTED_AFTER_S = 6.0

BASE = {
    "sim": ["sim", "--env", "random:8x8:0.1:2", "--json"],
    "eval": ["eval", "--suite", "paper-20x20", "--maps", "1", "--baselines", "greedy"],
    "train": ["train", "--out", "run", "--set", "num_envs=2", "--set", "num_steps=8"],
    "export": ["export", "run", "--out", "exported"],
    "fly": [
        "fly", "--vehicle", "udpin:127.0.0.1:0", "--id", "0", "--uavs", "1", "--mission", "fz",
        "--area", "examples/areas/demo-field.json", "--policy", "baseline:greedy",
    ],
    "mesh": ["mesh", "status", "--mission", "fz", "--connect", "tcp/127.0.0.1:9"],
    "mock-vehicle": ["mock-vehicle", "--listen", "udpin:127.0.0.1:0", "--duration", "1"],
    "demo": ["demo", "--uavs", "1", "--out", "out/demo"],
    "gcs": [
        "gcs", "--mission", "fz", "--connect", "tcp/127.0.0.1:9",
        "--area", "examples/areas/demo-field.json", "--http", "127.0.0.1:0",
    ],
    "plan": [
        "plan", "export", "--area", "examples/areas/demo-field.json", "--out", "out/fz.plan",
        "--force",
    ],
}  # fmt: skip

#: Values a user might type by mistake (or on purpose), for any option.
NASTY = [
    "nan", "inf", "-inf", "-1", "-3", "0", "1", "2.5", "1e309", "999999999999", "abc", "",
    "random:20x20:0.1:3:steps=abc", "random:5000x5000:0.1:3", "random:20x20:1..2:3",
    "random:4x4:0.1:99", "1,2,nan", "91,0", "udp:", "udp:127.0.0.1", "tcp/127.0.0.1:9",
    "a-file", "out", "policies/paper-20x20", "baseline:nope", "baseline:all", "0:0", "5:x",
    "shared", "per-agent", "caf\u00e9", "x=1",
]  # fmt: skip

#: Options left out: ones that start worker processes or write into the copied policy.
NOT_FUZZED = {"--help", "-h", "--version", "--workers", "--record"}


def _options(command: str) -> list[str]:
    parser, _ = command_parser(command)
    return sorted(set(parser._option_string_actions) - NOT_FUZZED)


#: Probes run side by side, each lane in a workspace of its own (a probe writes into its cwd).
LANES = 3


@pytest.fixture(scope="module")
def workspaces(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    lanes = []
    for _ in range(LANES):
        where = tmp_path_factory.mktemp("fuzz")
        for name in ("policies", "examples"):
            shutil.copytree(ROOT / name, where / name)
        (where / "a-file").write_text("a file, not a folder\n")
        lanes.append(where)
    return lanes


def _probe(argv: list[str], cwd: Path) -> tuple[int | None, str]:
    """(exit status or None when still running, stderr)."""
    with subprocess.Popen(
        [sys.executable, "-m", "uavfleet", *argv],
        cwd=cwd,
        env=cli_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # the command's own children go with it
    ) as proc:
        try:
            _, err = proc.communicate(timeout=STARTED_AFTER_S)
            return proc.returncode, err
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            _, err = proc.communicate()
            return None, err


def _extra(command: str) -> st.SearchStrategy[list[str]]:
    pair = st.tuples(
        st.sampled_from(_options(command)),
        st.one_of(st.sampled_from(NASTY), st.text(max_size=8)),
    )
    return st.lists(pair, min_size=1, max_size=3).map(lambda ps: [x for p in ps for x in p])


def test_every_command_has_a_base_line() -> None:
    assert set(BASE) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_generated_arguments_never_crash(command: str, workspaces: list[Path]) -> None:
    examples: list[list[str]] = []

    @settings(
        max_examples=10,
        deadline=None,
        derandomize=True,  # the same examples every run: a failure reproduces
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    @given(extra=_extra(command))
    def collect(extra: list[str]) -> None:
        if not any("\x00" in x for x in extra):  # no shell can pass a NUL in an argument
            examples.append([*BASE[command], *extra])

    collect()
    assert examples

    # Hypothesis only draws the lines; they run side by side afterwards, since most of a probe is
    # waiting (for its imports, or for the seconds after which it counts as started).
    def lane(k: int) -> list[tuple[list[str], int | None, str]]:
        return [(argv, *_probe(argv, workspaces[k])) for argv in examples[k::LANES]]

    with ThreadPoolExecutor(max_workers=LANES) as pool:
        results = [r for rs in pool.map(lane, range(LANES)) for r in rs]
    for argv, status, err in results:
        assert "Traceback" not in err, f"{argv}:\n{err}"
        assert status in (None, 0, 2), f"{argv} exited {status}:\n{err}"
        if status == 2:
            assert len(err.strip().splitlines()) == 1, f"{argv}:\n{err}"
