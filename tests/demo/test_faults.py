import pytest

from uavfleet.demo.errors import DemoError
from uavfleet.demo.faults import Fault, parse_faults


def test_faults_parse_and_bad_ones_name_the_forms():
    faults = parse_faults(["crash:1@30,loss:0.2", "mesh-restart:0@12.5", "outage:2@5+3"], 3)
    assert faults == [
        Fault("crash", 1, at_s=30.0),
        Fault("loss", None, value=0.2),
        Fault("mesh-restart", 0, at_s=12.5),
        Fault("outage", 2, at_s=5.0, duration_s=3.0),
    ]
    with pytest.raises(DemoError, match="use crash:ID@T"):
        parse_faults(["explode:1"], 3)
    with pytest.raises(DemoError, match=r"not in 0\.\.2"):
        parse_faults(["crash:3@1"], 3)
    with pytest.raises(DemoError, match="probability"):
        parse_faults(["loss:1.5"], 3)
