"""The locks pin what pyproject.toml asks for, agree with each other, and are what is installed;
the flight lock holds no training stack; `make type` checks every strict package."""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from uavfleet.extras import TRAINING_STACK

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
EXTRAS = ("fly", "train", "dev")


def pins(lock: str) -> dict[str, str]:
    text = (REPO / "requirements" / lock).read_text()
    found = re.findall(r"^([A-Za-z0-9][A-Za-z0-9_.-]*)==(\S+)", text, flags=re.MULTILINE)
    return {canonicalize_name(name): version for name, version in found}


def wanted(extra: str) -> list[Requirement]:
    """Base requirements plus ``extra``'s, with uavfleet's own extras expanded."""
    project = PYPROJECT["project"]
    out = [Requirement(r) for r in project["dependencies"]]
    for raw in project["optional-dependencies"][extra]:
        req = Requirement(raw)
        if canonicalize_name(req.name) == "uavfleet":
            for inner in sorted(req.extras):
                out += wanted(inner)
        else:
            out.append(req)
    return out


@pytest.mark.parametrize("extra", EXTRAS)
def test_each_lock_pins_every_requirement_of_its_extra(extra):
    locked = pins(f"{extra}.lock")
    for req in wanted(extra):
        name = canonicalize_name(req.name)
        assert name in locked, f"{extra}.lock lacks {req}: run make lock"
        assert req.specifier.contains(locked[name], prereleases=True), (
            f"{extra}.lock pins {name}=={locked[name]}, outside {req}: run make lock"
        )


def test_the_locks_agree_and_nest():
    fly, train, dev = (pins(f"{e}.lock") for e in EXTRAS)
    assert fly.items() <= train.items() <= dev.items()
    assert fly["torch"].startswith("2.13.0")  # the CPU wheel
    assert dev["pettingzoo"] == "1.28.0" and dev["gymnasium"] == "1.4.0"


def test_the_flight_lock_has_no_training_stack():
    assert not set(TRAINING_STACK) & set(pins("fly.lock"))


def test_this_environment_is_the_dev_lock():
    # What `make install` put here: a version that differs means the lock or the venv is stale.
    stale = {}
    for name, version in pins("dev.lock").items():
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            installed = None
        if installed != version:
            stale[name] = (version, installed)
    assert not stale, f"locked vs installed: {stale}; run make install (or make lock)"


def test_make_type_checks_exactly_the_strict_packages():
    mypy = PYPROJECT["tool"]["mypy"]
    strict = next(o["module"] for o in mypy["overrides"] if o.get("strict"))
    assert sorted(f"{p}.*" for p in mypy["packages"]) == sorted(strict)
