"""The demo's defaults are package data, not paths into the repository."""

from pathlib import Path

import uavfleet.demo
from uavfleet.demo.config import DEFAULT_AREA, DemoConfig

REPO = Path(__file__).resolve().parents[2]


def test_the_default_area_is_package_data_with_the_example_bytes():
    assert DEFAULT_AREA.is_relative_to(Path(uavfleet.demo.__file__).parent)
    assert DEFAULT_AREA.read_bytes() == (REPO / "examples/areas/demo-field.json").read_bytes()


def test_the_default_policy_is_a_packaged_name():
    assert DemoConfig().policy == "coverage" and DemoConfig().area == DEFAULT_AREA
