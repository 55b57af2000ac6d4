"""The import layers of DESIGN.md, checked in fresh interpreters by reading ``sys.modules``."""

import json
import subprocess
import sys

import pytest

FLIGHT = ["uavfleet.geo", "uavfleet.mavlink", "uavfleet.fusion", "uavfleet.onboard"]


def imported_by(module: str) -> set[str]:
    code = (
        f"import sys, json, importlib; importlib.import_module({module!r}); "
        "print(json.dumps(sorted(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout))


def top(names: set[str]) -> set[str]:
    return {n.split(".")[0] for n in names}


def test_core_imports_only_numpy_and_the_standard_library():
    mods = imported_by("uavfleet.core")
    third_party = (
        top(mods)
        - set(sys.stdlib_module_names)
        - {"numpy", "uavfleet", "__main__", "_distutils_hack"}
    )
    assert not third_party, f"uavfleet.core pulls in {sorted(third_party)}"
    assert not {m for m in mods if m.startswith("uavfleet.") and not m.startswith("uavfleet.core")}


@pytest.mark.parametrize("module", FLIGHT)
def test_flight_code_never_imports_sim_or_training(module):
    pytest.importorskip(module)
    mods = imported_by(module)
    assert "sim" not in top(mods)
    assert not {m for m in mods if m.startswith("uavfleet.train")}
    if module != "uavfleet.onboard":
        assert "torch" not in top(mods), f"{module} imports torch"


def test_sim_does_not_import_training():
    pytest.importorskip("sim")
    mods = imported_by("sim")
    assert not {m for m in mods if m.startswith(("uavfleet.train", "uavfleet.onboard"))}
    assert "torch" not in top(mods)


def test_cli_help_is_light():
    out = subprocess.run(
        [sys.executable, "-m", "uavfleet", "--help"], capture_output=True, text=True, check=True
    )
    assert "train" in out.stdout and "fly" in out.stdout
    mods = imported_by("uavfleet.cli")
    assert "torch" not in top(mods) and "zenoh" not in top(mods)
    json.dumps(sorted(mods))


def test_the_mock_vehicle_does_not_load_the_grid_world():
    # the two halves of sim are independent at import time too (sim/__init__ is lazy)
    mods = imported_by("sim.mock_vehicle")
    assert not {"sim.world", "sim.env", "sim.kernels"} & mods
    assert not {"pettingzoo", "numba", "torch"} & top(mods)
