"""``--policy``: a folder, a packaged policy by name, or a baseline."""

from pathlib import Path

import pytest

from tests.e2e.conftest import write_field
from uavfleet import policies
from uavfleet.core import UavfleetError
from uavfleet.core.card import PolicyError
from uavfleet.onboard.policy_source import load_policy

REPO = Path(__file__).resolve().parents[2]


def test_the_shipped_policy_is_packaged_with_the_source_bytes():
    assert policies.DEFAULT in policies.names()
    folder = policies.find(policies.DEFAULT)
    assert folder is not None and folder.is_relative_to(Path(policies.__file__).parent)
    source = REPO / "policies" / policies.DEFAULT
    for name in ("policy.pt", "card.json"):
        assert (folder / name).read_bytes() == (source / name).read_bytes()
    assert policies.find("no-such-policy") is None
    assert policies.find("../../policies/paper-20x20") is None  # names, not paths


def test_a_packaged_policy_loads_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no folder called paper-20x20 here
    loaded = load_policy(policies.DEFAULT)
    assert loaded.kind == "torchscript" and loaded.limits is not None  # size-agnostic
    assert load_policy("paper-20x20").grid_shape == (20, 20)  # older policies by their names


def test_an_existing_folder_wins_over_a_packaged_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / policies.DEFAULT).mkdir()  # an empty folder: the runtime refuses it
    with pytest.raises(UavfleetError) as err:
        load_policy(policies.DEFAULT)
    assert "card.json" in str(err.value) or "policy.pt" in str(err.value)


def test_an_unknown_policy_names_the_packaged_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UavfleetError, match=r"no such folder or packaged policy.*paper-20x20"):
        load_policy("paper-30x30")


def test_a_file_named_as_the_policy_is_called_a_file_not_missing():
    # "no such folder" for a file that exists misled: the user named the folder's policy.pt
    named = REPO / "policies" / policies.DEFAULT / "policy.pt"
    with pytest.raises(UavfleetError, match=r"policy\.pt' is a file; give the policy folder"):
        load_policy(str(named))


def test_a_size_agnostic_policy_flies_each_area_on_its_own_grid_within_its_limits(tmp_path):
    from uavfleet.onboard.runner import prepare_grid

    loaded = load_policy("coverage")
    assert loaded.grid_shape is None and loaded.limits is not None
    _, grid = prepare_grid(str(write_field(tmp_path / "a.json", 33, 47, 5)), loaded, 5)
    assert grid.grid_shape == (33, 47)  # no padding to a training grid
    with pytest.raises(PolicyError, match=r"^policy coverage: the area's grid 65x20 is outside"):
        prepare_grid(str(write_field(tmp_path / "b.json", 65, 20, 5)), loaded, 3)
    with pytest.raises(PolicyError, match=r"a fleet of 9 UAVs is outside the 1\.\.8"):
        prepare_grid(str(write_field(tmp_path / "c.json", 20, 20, 5)), loaded, 9)
