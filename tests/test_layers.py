"""The import layers of DESIGN.md, checked module by module in fresh interpreters.

Every module of a layer is imported on its own (a package's lazy ``__init__`` proves nothing) and
``sys.modules`` is read afterwards. Modules are found on disk, so a new module is checked the day
it is added.
"""

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLIGHT_PACKAGES = (
    "uavfleet/geo",
    "uavfleet/mavlink",
    "uavfleet/fusion",
    "uavfleet/onboard",
    "uavfleet/gcs",
)
#: Inside flight code only the policy runtime imports torch (DESIGN.md).
TORCH_IN_FLIGHT = {"uavfleet.onboard.runtime"}
TRAINING_STACK = ("uavfleet.train", "uavfleet.baselines", "uavfleet.evaluate", "uavfleet.demo")
pytestmark = pytest.mark.slow  # a fresh interpreter per module

GRID_WORLD = {"sim.world", "sim.env", "sim.vector", "sim.kernels", "sim.rewards", "sim.comm"}


def modules_under(*folders: str) -> list[str]:
    """Dotted names of every module below ``folders`` (packages included)."""
    names = []
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _import_alone(module: str) -> frozenset[str]:
    code = (
        f"import sys, json, importlib; importlib.import_module({module!r}); "
        "print(json.dumps(sorted(sys.modules)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert out.returncode == 0, f"importing {module} failed:\n{out.stderr}"
    return frozenset(json.loads(out.stdout.splitlines()[-1]))


@cache
def imported_by_each(modules: tuple[str, ...]) -> dict[str, frozenset[str]]:
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(modules, pool.map(_import_alone, modules), strict=True))


def top(names: frozenset[str] | set[str]) -> set[str]:
    return {n.split(".")[0] for n in names}


def test_module_discovery_sees_every_layer():
    core = modules_under("uavfleet/core")
    assert "uavfleet.core" in core and "uavfleet.core.observation" in core
    assert "uavfleet.onboard.runtime" in modules_under(*FLIGHT_PACKAGES)


def test_every_core_module_imports_only_numpy_and_the_standard_library():
    for module, mods in imported_by_each(tuple(modules_under("uavfleet/core"))).items():
        third_party = (
            top(mods)
            - set(sys.stdlib_module_names)
            - {"numpy", "uavfleet", "__main__", "_distutils_hack"}
        )
        assert not third_party, f"{module} pulls in {sorted(third_party)}"
        upward = {
            m for m in mods if m.startswith("uavfleet.") and not m.startswith("uavfleet.core")
        }
        assert not upward, f"{module} imports {sorted(upward)}"


def test_no_flight_module_imports_sim_or_training_and_only_the_runtime_imports_torch():
    for module, mods in imported_by_each(tuple(modules_under(*FLIGHT_PACKAGES))).items():
        assert "sim" not in top(mods), f"{module} imports sim"
        training = {m for m in mods if m.startswith(TRAINING_STACK)}
        assert not training, f"{module} imports {sorted(training)}"
        if module not in TORCH_IN_FLIGHT:
            assert "torch" not in top(mods), f"{module} imports torch"


def test_no_grid_world_module_imports_training_flight_or_torch():
    world = tuple(m for m in modules_under("sim") if not m.startswith("sim.mock"))
    for module, mods in imported_by_each(world).items():
        above = {m for m in mods if m.startswith((*TRAINING_STACK, "uavfleet.onboard"))}
        assert not above, f"{module} imports {sorted(above)}"
        assert "torch" not in top(mods), f"{module} imports torch"


def test_no_mock_vehicle_module_loads_the_grid_world():
    # the two halves of sim are independent at import time too (sim/__init__ is lazy)
    mock = tuple(m for m in modules_under("sim") if m.startswith("sim.mock"))
    assert mock, "no mock vehicle modules found"
    for module, mods in imported_by_each(mock).items():
        assert not GRID_WORLD & mods, f"{module} loads {sorted(GRID_WORLD & mods)}"
        assert not {"pettingzoo", "numba", "torch"} & top(mods), f"{module} loads the sim stack"
        above = {m for m in mods if m.startswith((*TRAINING_STACK, "uavfleet.onboard"))}
        assert not above, f"{module} imports {sorted(above)}"


def test_cli_help_is_light():
    out = subprocess.run(
        [sys.executable, "-m", "uavfleet", "--help"], capture_output=True, text=True, check=True
    )
    assert "train" in out.stdout and "fly" in out.stdout
    mods = _import_alone("uavfleet.cli")
    assert "torch" not in top(mods) and "zenoh" not in top(mods)


def test_the_sim_package_import_stays_lazy():
    mods = _import_alone("sim")
    assert not {m for m in mods if m.startswith(("uavfleet.train", "uavfleet.onboard"))}
    assert "torch" not in top(mods)
