"""Grid cells on the Earth: survey areas, cell <-> WGS84 through one reused pyproj Transformer.

Flight code: imports numpy, pyproj, shapely, fastkml and :mod:`uavfleet.core` only (never ``sim``
or torch). See docs/geo.md for the area file forms, the conventions and the module layout.
"""

from uavfleet.geo.area import Area
from uavfleet.geo.camera import camera_cell_size_m
from uavfleet.geo.drawing import DrawnOptions
from uavfleet.geo.errors import MAX_EXTENT_M, MAX_GRID_SIDE, AreaError
from uavfleet.geo.export import area_geojson, cells_geojson
from uavfleet.geo.frame import GridFrame
from uavfleet.geo.geojson import area_from_geojson
from uavfleet.geo.kml import DEFAULT_CELL_SIZE_M, area_from_kml
from uavfleet.geo.load import load_area
from uavfleet.geo.origin import area_from_dict, area_to_dict
from uavfleet.geo.polygon import points_in_any, points_in_polygon

__all__ = [
    "DEFAULT_CELL_SIZE_M",
    "MAX_EXTENT_M",
    "MAX_GRID_SIDE",
    "Area",
    "AreaError",
    "DrawnOptions",
    "GridFrame",
    "area_from_dict",
    "area_from_geojson",
    "area_from_kml",
    "area_geojson",
    "area_to_dict",
    "camera_cell_size_m",
    "cells_geojson",
    "load_area",
    "points_in_any",
    "points_in_polygon",
]
