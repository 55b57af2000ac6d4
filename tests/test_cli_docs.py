"""Every command line in README.md and docs/*.md, and every ``--help`` example, works as written.

The lines are read out of the fenced code blocks, in document order, and run in a scratch folder
that holds copies of ``policies/`` and ``examples/`` (so ``--out policies/mine`` writes nowhere
that matters). How each is checked:

* run in full, with a small budget appended (options the command documents: fewer env steps,
  one map, a one-second vehicle): ``sim``, ``train``, ``export``, ``eval``, ``mock-vehicle``,
  and the ``mesh`` daemon (until it says it is ready; then SIGTERM, which must stop it with 0);
* parsed only, by the command's own parser and option checks, because they fly a vehicle or
  query a mesh that must be up first: ``fly``, ``mesh status``, ``mesh return``, ``demo``
  (which ``make demo`` and tests/e2e fly in full), and ``gcs`` (a server until stopped, which
  tests/gcs runs);
* synopses (``[--timeout 2]``, ``...``, ``SUITE``): every option they name must exist;
* ``make TARGET``: ``make -n`` (a dry run) must know the target.

The indented (unfenced) command lines of the pages are the records of long runs (the command
that made a table or a figure: 100-map evaluations, a 45-minute training run). Those are parsed
by their command's parser, which must accept every option as written.
"""

from __future__ import annotations

import re
import shlex
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from tests.cli_run import ROOT, cli_env, uavfleet
from uavfleet.cli import COMMANDS, command_parser
from uavfleet.core.ports import free_port

pytestmark = pytest.mark.slow

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: Lines in code blocks that are not ours to run, and why.
NOT_OURS = {"make px4_sitl gz_x500": "PX4-Autopilot's own build, run in its source tree"}

#: What shrinks a run to seconds; appended, so it wins over the documented values.
TRAIN_BUDGET = [
    "--set", "num_envs=2", "--set", "num_steps=8", "--set", "minibatch_size=16",
    "--set", "imitate_rounds=1", "--set", "imitate_steps=16", "--set", "imitate_epochs=1",
    "--no-progress",
]  # fmt: skip
BUDGET = {
    "eval": ["--maps", "1", "--no-progress"],
    "mock-vehicle": ["--duration", "1"],
}

_PLACEHOLDER = re.compile(r"^[A-Z][A-Z_]*$|/NAME$")


def _lines(path: Path, *, recorded: bool = False) -> list[str]:
    """The command lines of the fenced code blocks of ``path``, or with ``recorded`` its
    indented lines outside them (the records of long runs); continuations joined."""
    out: list[str] = []
    fenced, held = False, ""
    commands = r"^uavfleet\s" if recorded else r"^(uavfleet|make)\s"
    for raw in path.read_text(encoding="utf-8").splitlines():
        if raw.strip().startswith("```"):
            fenced, held = not fenced, ""
            continue
        wanted = (not fenced and (raw.startswith("    ") or held)) if recorded else fenced
        if not wanted:
            held = ""
            continue
        line = (held + " " + raw.strip()).strip() if held else raw.strip()
        held = ""
        if line.endswith("\\"):
            held = line[:-1].strip()
            continue
        if re.match(commands, line):
            out.append(line)
    return out


def recorded() -> list[tuple[str, str]]:
    return [
        (p.relative_to(ROOT).as_posix(), line)
        for p in [*DOCS, ROOT / "benchmarks" / "README.md"]
        for line in _lines(p, recorded=True)
    ]


@pytest.mark.parametrize(("where", "line"), recorded(), ids=lambda v: v[:70])
def test_recorded_command_parses(where: str, line: str) -> None:
    words = shlex.split(line, comments=True)
    assert words[1] in COMMANDS, f"{where}: unknown command in {line!r}"
    parser, _ = command_parser(words[1])
    if _is_synopsis(words):
        _check_synopsis(parser, words, where, line)
        return
    parser.parse_args(words[2:])  # exits 2 (SystemExit) on an option it does not take


def test_the_records_are_found():
    assert len(recorded()) > 20


def documented() -> list[tuple[str, str]]:
    lines = [(p.relative_to(ROOT).as_posix(), line) for p in DOCS for line in _lines(p)]
    lines += [("the --help examples", ex) for _, _, ex in COMMANDS.values()]
    return lines


def _is_synopsis(words: list[str]) -> bool:
    return any("[" in w or w == "..." or _PLACEHOLDER.search(w) for w in words)


def _check_synopsis(parser: Any, words: list[str], where: str, line: str) -> None:
    """Every option a synopsis names must exist."""
    known = set(parser._option_string_actions)
    named = {w.strip("[]").split("=")[0] for w in words if w.strip("[").startswith("--")}
    assert named <= known, f"{where}: {line!r} names unknown options {named - known}"


@pytest.fixture(scope="module")
def workspaces(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One scratch folder per document, made on first use: a reader follows one page's
    commands in order (train, then export what was trained), not two pages' in one folder."""
    return {}


def _workspace(made: dict[str, Path], where: str, factory: pytest.TempPathFactory) -> Path:
    import shutil

    if where not in made:
        folder = factory.mktemp("docs")
        for name in ("policies", "examples"):
            shutil.copytree(ROOT / name, folder / name)
        # docs/training.md trains from "my.toml", a config file of the user's; this is one.
        (folder / "my.toml").write_text('preset = "fast"\nseed = 3\n')
        made[where] = folder
    return made[where]


def _command(words: list[str]) -> str:
    return (
        "mesh " + words[2]
        if words[1] == "mesh" and words[2:3] in (["status"], ["return"])
        else words[1]
    )


def test_the_docs_have_commands_to_check():
    found = documented()
    assert len(found) > 20
    assert {w.split()[1] for _, w in found if w.startswith("uavfleet")} >= set(COMMANDS)


@pytest.mark.parametrize(("where", "line"), documented(), ids=lambda v: v[:70])
def test_documented_command_works(
    where: str, line: str, workspaces: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> None:
    scratch = _workspace(workspaces, where, tmp_path_factory)
    words = shlex.split(line, comments=True)
    text = " ".join(words)
    if text in NOT_OURS:
        pytest.skip(NOT_OURS[text])
    if words[0] == "make":
        done = subprocess.run(["make", "-n", *words[1:]], cwd=ROOT, capture_output=True, text=True)
        assert done.returncode == 0, f"{where}: {line}\n{done.stderr}"
        return
    name = words[1]
    assert name in COMMANDS, f"{where}: unknown command in {line!r}"
    parser, module = command_parser(name)
    if _is_synopsis(words):
        _check_synopsis(parser, words, where, line)
        return
    cmd = _command(words)
    if cmd in ("fly", "mesh status", "mesh return", "demo", "gcs"):
        args = parser.parse_args(words[2:])  # exits 2 (SystemExit) on a bad option
        if cmd == "fly":
            module.options_from(args)  # the checks fly makes before it opens a link
            assert (scratch / args.area).is_file()
            assert args.policy.startswith("baseline:") or (scratch / args.policy).is_dir()
        return
    if name == "mesh":
        _run_daemon(words[2:], where, line, scratch)
        return
    extra = list(BUDGET.get(name, []))
    if name == "train":
        extra += TRAIN_BUDGET
        if "--total-steps" not in words or words[words.index("--total-steps") + 1] != "0":
            extra += ["--total-steps", "16"]
    if name == "mock-vehicle":
        words = [_free_listen(w) if w.startswith(("udpin:", "tcpin:")) else w for w in words]
    done = uavfleet([*words[1:], *extra], cwd=scratch, timeout=300)
    assert done.returncode == 0, f"{where}: {line}\n{done.stderr[-2000:]}"
    assert "Traceback" not in done.stderr


def _free_listen(endpoint: str) -> str:
    kind, _, rest = endpoint.partition(":")
    host = rest.rpartition(":")[0]
    sock = socket.SOCK_DGRAM if kind.startswith("udp") else socket.SOCK_STREAM
    return f"{kind}:{host}:{free_port(sock)}"


def _run_daemon(args: list[str], where: str, line: str, scratch: Path) -> None:
    """The daemon as documented (on a free port), until it is ready; SIGTERM stops it with 0."""
    port = free_port()
    args = [re.sub(r"127\.0\.0\.1:\d+", f"127.0.0.1:{port}", a) for a in args]
    with subprocess.Popen(
        [sys.executable, "-m", "uavfleet", "mesh", *args],
        cwd=scratch,
        env=cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ) as proc:
        watchdog = threading.Timer(60.0, proc.kill)  # never ready: killed, and the test fails
        watchdog.start()
        try:
            assert proc.stdout is not None
            first = proc.stdout.readline()  # the ready line, or "" when it exits first
            if first.startswith("mesh daemon ready"):
                proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
        finally:
            watchdog.cancel()
            watchdog.join()  # no thread outlives the test
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert first.startswith("mesh daemon ready"), f"{where}: {line}\n{err}"
    assert proc.returncode == 0, f"{where}: {line}\n{err}"
