"""``--policy``: a folder, a packaged policy by name, or a baseline."""

from pathlib import Path

import pytest

from uavfleet import policies
from uavfleet.core import UavfleetError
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
    assert loaded.kind == "torchscript" and loaded.grid_shape == (20, 20)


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
