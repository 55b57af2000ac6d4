"""A survey area: a grid of square cells laid on the Earth, with its obstacles and base.

Grid convention as everywhere in uavfleet: cell ``(row, col)``, row 0 on the grid's northern edge,
col 0 on its western edge (rotated by ``heading_deg``, see :mod:`uavfleet.geo.frame`). The origin
is the north-west corner of cell ``(0, 0)``. An area is a value: reading and writing files are
functions beside it (:func:`uavfleet.geo.load.load_area`, :mod:`uavfleet.geo.export`),
see docs/geo.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt
from pyproj import Transformer

from uavfleet.core.grid import Cell
from uavfleet.core.planning import distance_from
from uavfleet.core.scenario import MAX_GRID_SIDE as MAX_GRID_SIDE  # one limit, re-exported
from uavfleet.core.scenario import Scenario, ScenarioError
from uavfleet.geo.errors import AreaError, check_grid_size, finite, integer, positive
from uavfleet.geo.frame import GridFrame


@dataclass(frozen=True, eq=False)
class Area:
    """A rows x cols grid of ``cell_size_m`` square cells whose north-west corner is at
    (``origin_lat_deg``, ``origin_lon_deg``), rotated clockwise by ``heading_deg``.

    ``obstacles`` is ``bool [rows, cols]`` (True = not to be flown: outside the area or no-fly);
    ``base_cell`` is where the fleet takes off and lands. Construction validates everything and
    raises :class:`AreaError`; free space must be connected to the base.

    A value: frozen, its obstacle grid read-only, equal (and hashed) by its fields, so
    ``dataclasses.replace`` makes a changed, re-validated copy.
    """

    origin_lat_deg: float
    origin_lon_deg: float
    cell_size_m: float
    rows: int
    cols: int
    heading_deg: float
    obstacles: npt.NDArray[np.bool_] = field(repr=False)
    base_cell: Cell
    name: str = "area"
    #: The survey altitude the cell size was derived for (camera form), else None. A cell fits
    #: the camera footprint at this altitude or above.
    altitude_m: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise AreaError(f"area name must be a non-empty string, got {self.name!r}")
        where = f"area {self.name!r}"
        lat = finite(self.origin_lat_deg, "origin latitude", where)
        lon = finite(self.origin_lon_deg, "origin longitude", where)
        if not -90.0 < lat < 90.0:
            raise AreaError(
                f"{where}: origin latitude must be strictly between -90 and 90, got {lat}"
            )
        if not -180.0 <= lon <= 180.0:
            raise AreaError(f"{where}: origin longitude must be in [-180, 180], got {lon}")
        size = positive(self.cell_size_m, "cell_size_m", where)
        rows = integer(self.rows, "rows", where)
        cols = integer(self.cols, "cols", where)
        if rows < 1 or cols < 1:
            raise AreaError(f"{where}: rows and cols must be positive, got {rows}x{cols}")
        check_grid_size(rows, cols, size, where)
        heading = finite(self.heading_deg, "heading_deg", where) % 360.0
        altitude = self.altitude_m
        if altitude is not None:
            altitude = positive(altitude, "altitude_m", where)
        try:
            obstacles = np.array(self.obstacles, dtype=bool)  # a private copy, then read-only
        except (TypeError, ValueError):
            raise AreaError(f"{where}: obstacles must be a boolean [rows, cols] array") from None
        if obstacles.shape != (rows, cols):
            raise AreaError(
                f"{where}: obstacles are {'x'.join(map(str, obstacles.shape))}, "
                f"the grid is {rows}x{cols}"
            )
        obstacles.setflags(write=False)
        base = self.base_cell
        if (
            not isinstance(base, Sequence | np.ndarray)
            or len(base) != 2
            or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in base)
        ):
            raise AreaError(f"{where}: base must be [row, col] integers, got {base!r}")
        base = Cell(int(base[0]), int(base[1]))
        for name, value in (
            ("origin_lat_deg", lat),
            ("origin_lon_deg", -180.0 if lon == 180.0 else lon),  # one name for the meridian
            ("cell_size_m", size),
            ("rows", rows),
            ("cols", cols),
            ("heading_deg", heading),
            ("obstacles", obstacles),
            ("base_cell", base),
            ("altitude_m", altitude),
        ):
            object.__setattr__(self, name, value)
        self._validate_free_space()

    def _validate_free_space(self) -> None:
        where = f"area {self.name!r}"
        if self.obstacles.all():
            raise AreaError(f"{where}: no free cell (every cell is outside the area or no-fly)")
        if not self.in_grid(self.base_cell):
            raise AreaError(
                f"{where}: base {list(self.base_cell)} is off the {self.rows}x{self.cols} grid"
            )
        if self.obstacles[self.base_cell]:
            raise AreaError(
                f"{where}: base {list(self.base_cell)} is on an obstacle (outside the area or "
                "in a no-fly zone)"
            )
        unreachable = self.unreachable_cells()
        if unreachable.any():
            r, c = np.argwhere(unreachable)[0]
            raise AreaError(
                f"{where}: {int(unreachable.sum())} free cells cannot be reached from the base "
                f"{list(self.base_cell)}, e.g. [{r}, {c}]; connect them or mark them as obstacles "
                "('#' in the origin form, drop_unreachable=True for a GeoJSON area)"
            )

    def _values(self) -> tuple[Any, ...]:
        return tuple(getattr(self, f.name) for f in fields(self))

    def __eq__(self, other: object) -> bool:
        # A value: equal when every field is, the obstacle grid compared cell by cell.
        if not isinstance(other, Area):
            return NotImplemented
        mine, theirs = self._values(), other._values()
        return all(
            np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b
            for a, b in zip(mine, theirs, strict=True)
        )

    def __hash__(self) -> int:
        return hash(tuple(v.tobytes() if isinstance(v, np.ndarray) else v for v in self._values()))

    def __reduce__(self) -> tuple[type[Area], tuple[Any, ...]]:
        # Pickle (and copy) through the constructor: re-validated, obstacles read-only again,
        # and the Transformer rebuilt lazily rather than shipped.
        return (type(self), self._values())

    def unreachable_cells(self) -> npt.NDArray[np.bool_]:
        """``bool [rows, cols]``: free cells with no 4-connected path to the base."""
        return ~self.obstacles & (distance_from(self.obstacles, self.base_cell) < 0)

    # ------------------------------------------------------------------ geometry

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def free_cells(self) -> int:
        return int((~self.obstacles).sum())

    @cached_property
    def frame(self) -> GridFrame:
        """The grid's frame (projection, rotation, scale), built on first use and kept."""
        return GridFrame(
            self.origin_lat_deg, self.origin_lon_deg, self.cell_size_m, self.heading_deg
        )

    @property
    def transformer(self) -> Transformer:
        """The area's one pyproj Transformer: WGS84 (lon, lat) -> local (x east, y north) m."""
        return self.frame.transformer

    def in_grid(self, cell: tuple[int, int]) -> bool:
        return 0 <= cell[0] < self.rows and 0 <= cell[1] < self.cols

    def _checked_cells(self, cells: npt.ArrayLike) -> npt.NDArray[np.int64]:
        array = np.asarray(cells)
        if array.size and not np.issubdtype(array.dtype, np.integer):
            raise AreaError(
                f"area {self.name!r}: cells must be integer (row, col), got {array.dtype}"
            )
        array = array.astype(np.int64).reshape(-1, 2)
        off = (array[:, 0] < 0) | (array[:, 0] >= self.rows) | (array[:, 1] < 0)
        off |= array[:, 1] >= self.cols
        if off.any():
            r, c = array[int(np.argmax(off))]
            raise AreaError(
                f"area {self.name!r}: cell [{r}, {c}] is off the {self.rows}x{self.cols} grid"
            )
        return array

    def cells_to_xy_m(self, cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Cell centres ``int [K, 2]`` -> local metres ``float64 [K, 2]`` (x east, y north of
        the origin)."""
        return self.frame.rc_to_xy(self._checked_cells(cells) + 0.5)

    def cell_to_xy_m(self, cell: tuple[int, int]) -> tuple[float, float]:
        x, y = self.cells_to_xy_m([cell])[0]
        return float(x), float(y)

    def cells_to_latlon(self, cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Cell centres ``int [K, 2]`` -> ``float64 [K, 2]`` of (lat_deg, lon_deg), vectorized."""
        return self.frame.rc_to_latlon(self._checked_cells(cells) + 0.5)

    def cell_to_latlon(self, cell: tuple[int, int]) -> tuple[float, float]:
        """The WGS84 (lat_deg, lon_deg) of a cell's centre."""
        lat, lon = self.cells_to_latlon([cell])[0]
        return float(lat), float(lon)

    def latlons_to_cells(self, latlon: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Points ``float [K, 2]`` of (lat_deg, lon_deg) -> cells ``int64 [K, 2]``; rows of
        ``-1`` for points outside the grid."""
        rc = np.floor(self.frame.latlon_to_rc(latlon))
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < self.rows) & (rc[:, 1] >= 0) & (rc[:, 1] < self.cols)
        return np.where(inside[:, None], rc, -1).astype(np.int64)

    def latlon_to_cell(self, lat_deg: float, lon_deg: float) -> Cell | None:
        """The cell containing (lat_deg, lon_deg), or None outside the grid."""
        row, col = self.latlons_to_cells([(lat_deg, lon_deg)])[0]
        return None if row < 0 else Cell(int(row), int(col))

    def latlon_to_xy_m(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Local metres (x east, y north of the origin) of any point."""
        x, y = self.frame.latlon_to_xy([(lat_deg, lon_deg)])[0]
        return float(x), float(y)

    def distance_m(self, cell_a: tuple[int, int], cell_b: tuple[int, int]) -> float:
        """Ground distance between two cell centres in metres (straight line, not grid steps);
        agrees with the WGS84 geodesic to well under a centimetre across a field."""
        self._checked_cells([cell_a, cell_b])
        return self.cell_size_m * math.hypot(cell_a[0] - cell_b[0], cell_a[1] - cell_b[1])

    # ------------------------------------------------------------------ the coverage problem

    def to_scenario(
        self,
        starts: Sequence[tuple[int, int]] | None = None,
        max_steps: int | None = None,
        name: str | None = None,
        *,
        num_agents: int = 1,
    ) -> Scenario:
        """This area as a :class:`uavfleet.core.Scenario`.

        ``starts`` defaults to ``num_agents`` distinct cells clustered at the base (the base
        first, then the nearest free cells by grid path, row-major on ties). ``max_steps``
        defaults to ``2 * free_cells + rows + cols``, enough for one UAV to cover and return.
        """
        if starts is None:
            if num_agents < 1:
                raise AreaError(
                    f"area {self.name!r}: num_agents must be positive, got {num_agents}"
                )
            if num_agents > self.free_cells:
                raise AreaError(
                    f"area {self.name!r}: {num_agents} agents need distinct start cells but the "
                    f"area has only {self.free_cells} free cells"
                )
            dist = distance_from(self.obstacles, self.base_cell)
            free = np.argwhere(dist >= 0)  # row-major
            order = np.argsort(dist[free[:, 0], free[:, 1]], kind="stable")[:num_agents]
            starts = [Cell(int(r), int(c)) for r, c in free[order]]
        if max_steps is None:
            max_steps = 2 * self.free_cells + self.rows + self.cols
        try:
            return Scenario(
                name or self.name,
                self.obstacles,
                tuple(Cell(int(r), int(c)) for r, c in starts),
                self.base_cell,
                max_steps,
            )
        except ScenarioError as exc:
            raise AreaError(str(exc)) from None
