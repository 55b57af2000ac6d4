"""A command that needs an extra which is not installed says which, in one line."""

import subprocess
import sys
from pathlib import Path

import pytest

from uavfleet.extras import TRAINING_STACK, missing_extra_hint

REPO = Path(__file__).resolve().parents[1]

# Runs the CLI with some top-level modules made uninstallable, as on a smaller install.
HIDING_CLI = """
import sys
hidden = set(sys.argv[1].split(","))
class Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in hidden:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Hide())
from uavfleet.cli import main
sys.exit(main(sys.argv[2:]))
"""


def cli_without(hidden: tuple[str, ...], *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", HIDING_CLI, ",".join(hidden), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


@pytest.mark.parametrize(
    "args",
    [
        ("train", "--preset", "fast", "--out", "runs/mine"),
        ("sim", "--env", "random:20x20:0.1:3", "--policy", "greedy", "--out", "out/sim"),
        ("demo", "--uavs", "2", "--out", "out/demo"),
    ],
)
def test_training_side_commands_on_a_flight_install_name_the_train_extra(tmp_path, args):
    out = cli_without(TRAINING_STACK, *args, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert out.stderr == (
        f"error: uavfleet {args[0]} needs the training stack: pip install 'uavfleet[train]'\n"
    )
    assert not list(tmp_path.iterdir()), "it wrote something before refusing"


def test_fly_with_a_learned_policy_and_no_torch_names_the_fly_extra(tmp_path):
    out = cli_without(
        ("torch", *TRAINING_STACK),
        *("fly", "--vehicle", "udpin:127.0.0.1:9", "--id", "0", "--uavs", "1"),
        *("--mission", "m", "--area", str(REPO / "examples/areas/demo-field.json")),
        *("--policy", "paper-20x20"),
        cwd=tmp_path,
    )
    assert out.returncode == 2, out.stderr
    assert out.stderr.splitlines()[-1] == (
        "error: uavfleet fly needs the policy runtime: pip install 'uavfleet[fly]'"
    )
    assert "Traceback" not in out.stderr


def test_a_module_no_extra_brings_is_a_bug_not_a_hint():
    assert missing_extra_hint("fly", ModuleNotFoundError("x", name="uavfleet.nope")) is None
    hint = missing_extra_hint("eval", ModuleNotFoundError("x", name="matplotlib.pyplot"))
    assert hint == "uavfleet eval needs the training stack: pip install 'uavfleet[train]'"
