"""The built wheel, installed into a fresh venv outside the repository: ``[fly]`` flies without
the training stack, and adding ``[train]`` runs ``uavfleet demo`` from the packaged policy and
area. Slow (it installs torch into the venv): ``make test-fast`` skips it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from uavfleet.extras import TRAINING_STACK

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
LOCKS = REPO / "requirements"
# Every module of these is flight code and must import on a [fly] install.
FLIGHT_PACKAGES = [
    "uavfleet.core",
    "uavfleet.geo",
    "uavfleet.mavlink",
    "uavfleet.fusion",
    "uavfleet.onboard",
    "uavfleet.gcs",
    "uavfleet.baselines",
    "uavfleet.policies",
]
FLIGHT_MODULES = ["uavfleet.cli", "uavfleet.extras"]

IMPORT_ALL = """
import importlib, importlib.util, json, pkgutil, sys
packages, modules = json.loads(sys.argv[1]), json.loads(sys.argv[2])
for name in packages:
    package = importlib.import_module(name)
    modules += [m.name for m in pkgutil.walk_packages(package.__path__, name + ".")]
for name in modules:
    importlib.import_module(name)
stack = json.loads(sys.argv[3])
print(json.dumps({
    "imported": modules,
    "loaded": sorted({m.split(".")[0] for m in sys.modules}),
    "installed": [m for m in stack if importlib.util.find_spec(m) is not None],
    "uavfleet": importlib.import_module("uavfleet").__file__,
}))
"""


@dataclass
class Venv:
    root: Path
    """A temporary folder outside the repository: the venv, the wheel and the outputs."""
    bin: Path
    wheel: Path
    env: dict[str, str]

    def run(self, *args: str | Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [str(a) for a in args],
            cwd=self.root,
            env=self.env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def pip_install(self, *args: str | Path) -> None:
        # --no-compile: byte-compiling all of torch would cost more than the imports below need.
        out = self.run(
            self.bin / "python", "-m", "pip", "install", "--quiet", "--no-compile", *args
        )
        assert out.returncode == 0, out.stderr[-3000:]


@pytest.fixture(scope="module")
def venv(tmp_path_factory: pytest.TempPathFactory) -> Venv:
    root = tmp_path_factory.mktemp("wheel-install")
    assert not root.resolve().is_relative_to(REPO), "the venv must live outside the repository"
    # No PYTHONPATH: the installed wheel, not this checkout, must be what runs.
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    build = [
        "wheel",
        "--quiet",
        "--no-deps",
        "--no-build-isolation",
        f"--wheel-dir={root / 'dist'}",
    ]
    built = subprocess.run(
        [sys.executable, "-m", "pip", *build, str(REPO)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert built.returncode == 0, built.stderr[-3000:]
    (wheel,) = (root / "dist").glob("uavfleet-*.whl")
    made = subprocess.run(
        [sys.executable, "-m", "venv", str(root / "venv")], capture_output=True, text=True
    )
    assert made.returncode == 0, made.stderr
    v = Venv(root, root / "venv" / "bin", wheel, env)
    v.pip_install("torch==2.13.0", "-c", LOCKS / "fly.lock")  # first: the CPU wheel
    v.pip_install(f"{wheel}[fly]", "-c", LOCKS / "fly.lock")
    return v


def test_the_fly_install_has_no_training_stack_and_every_flight_module_imports(venv):
    out = venv.run(
        venv.bin / "python",
        "-c",
        IMPORT_ALL,
        json.dumps(FLIGHT_PACKAGES),
        json.dumps(FLIGHT_MODULES),
        json.dumps(TRAINING_STACK),
    )
    assert out.returncode == 0, out.stderr[-3000:]
    found = json.loads(out.stdout)
    assert Path(found["uavfleet"]).is_relative_to(venv.root / "venv")
    assert {"uavfleet.onboard.runtime", "uavfleet.fusion.mesh", "uavfleet.cli"} <= set(
        found["imported"]
    )
    assert not set(TRAINING_STACK) & set(found["loaded"]), "a flight module loads training code"
    assert "sim" not in found["loaded"]
    assert found["installed"] == [], f"the [fly] install brought {found['installed']}"


def test_the_fly_install_flies_and_points_training_at_its_extra(venv):
    helped = venv.run(venv.bin / "uavfleet", "fly", "--help")
    assert helped.returncode == 0 and "--policy" in helped.stdout, helped.stderr
    refused = venv.run(venv.bin / "uavfleet", "train", "--preset", "fast", "--out", "runs/x")
    assert refused.returncode == 2
    assert refused.stderr == (
        "error: uavfleet train needs the training stack: pip install 'uavfleet[train]'\n"
    )


def test_with_train_added_the_demo_flies_from_package_data(venv):
    venv.pip_install(f"{venv.wheel}[train]", "-c", LOCKS / "train.lock")
    out_dir = venv.root / "demo"
    flown = venv.run(
        # at 10 vehicle s per wall s, as the e2e fleets fly: the default 3 costs a minute more
        *(venv.bin / "uavfleet", "demo", "--uavs", "2", "--time-scale", "10"),
        *("--out", out_dir, "--quiet"),
        timeout=900,
    )
    assert flown.returncode == 0, flown.stderr[-3000:]
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["coverage"] == 1.0 and summary["returned"] == [0, 1]
    assert summary["agent_failures"] == {}
    site = venv.root / "venv"
    assert Path(summary["policy"]).is_relative_to(site), summary["policy"]  # the packaged copy
    assert Path(summary["area"]).is_relative_to(site), summary["area"]
    assert (out_dir / "tracks.png").stat().st_size > 0
