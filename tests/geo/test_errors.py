"""Bad input fails with an AreaError, a user error that the CLI prints on one line."""

from __future__ import annotations

import pytest

from uavfleet.core import UavfleetError
from uavfleet.geo import AreaError, area_from_dict


def test_area_errors_are_user_errors():
    assert issubclass(AreaError, UavfleetError)
    with pytest.raises(AreaError, match="must be a JSON object"):
        area_from_dict([1, 2])  # type: ignore[arg-type]
