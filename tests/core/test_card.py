"""The model card module: torch-free, sealed by a digest over its canonical JSON."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from uavfleet.core.card import AreaLimits, PolicyError, read_card, reseal_card, update_card

SHIPPED = sorted(p.parent for p in Path("policies").glob("*/card.json"))


def test_reading_and_rewriting_a_card_never_imports_torch(tmp_path):
    # eval --record and the export's card updates read JSON: no torch for that
    shutil.copytree("policies/paper-20x20", tmp_path / "p")
    code = (
        "import sys, uavfleet.core.card as c, uavfleet.evaluate.cli; "
        f"c.update_card({str(tmp_path / 'p')!r}, name='renamed'); "
        f"print(c.read_card({str(tmp_path / 'p')!r}).name, 'torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["renamed", "False"]


@pytest.mark.parametrize("folder", SHIPPED, ids=lambda p: p.name)
def test_the_shipped_cards_are_sealed(folder):
    assert read_card(folder).num_agents == 3


def test_the_digest_is_over_content_not_layout(tmp_path):
    shutil.copytree("policies/paper-20x20-ppo", tmp_path / "p")
    path = tmp_path / "p" / "card.json"
    data = json.loads(path.read_text())
    path.write_text(json.dumps(dict(reversed(list(data.items())))))  # other order, one line
    assert read_card(tmp_path / "p").name == "paper-20x20-ppo"
    data["evaluation"]["note"] = "better than it is"  # deep inside, still covered
    path.write_text(json.dumps(data))
    with pytest.raises(PolicyError, match="does not match its digest"):
        read_card(tmp_path / "p")


def test_update_refuses_to_reseal_an_edited_card(tmp_path):
    shutil.copytree("policies/paper-20x20-ppo", tmp_path / "p")
    path = tmp_path / "p" / "card.json"
    data = json.loads(path.read_text())
    path.write_text(json.dumps({**data, "num_agents": 9}))
    before = path.read_bytes()
    with pytest.raises(PolicyError, match="digest"):
        update_card(tmp_path / "p", name="x")
    assert path.read_bytes() == before  # nothing overwritten
    assert reseal_card(tmp_path / "p").num_agents == 9  # an explicit, checked re-seal
    assert read_card(tmp_path / "p").num_agents == 9


def test_limits_round_trip_and_malformed_ones_are_refused(tmp_path):
    shutil.copytree("policies/paper-20x20", tmp_path / "p")
    assert read_card(tmp_path / "p").limits is None  # a fixed-grid card from before limits
    limits = {"rows": [12, 64], "cols": [10, 40], "uavs": [1, 8]}
    card = update_card(tmp_path / "p", limits=limits)
    assert card.limits == AreaLimits((12, 64), (10, 40), (1, 8))
    assert read_card(tmp_path / "p").limits == card.limits
    assert card.limits.refusal(64, 40, 8) is None
    assert "10..40 columns" in (card.limits.refusal(20, 41) or "")
    for bad in ({"rows": [12, 64]}, {**limits, "uavs": [0, 8]}, {**limits, "rows": [64, 12]}):
        with pytest.raises(PolicyError, match="malformed card field"):
            update_card(tmp_path / "p", limits=bad)
    assert read_card(tmp_path / "p").limits == card.limits  # nothing overwritten
