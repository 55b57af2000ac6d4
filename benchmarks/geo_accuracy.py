"""Geo figures: grid distances against pyproj's Geod, and conversion speed.

    .venv/bin/python benchmarks/geo_accuracy.py

Accuracy: ``Area.distance_m`` (cell size x grid distance) against ``Geod(ellps="WGS84").inv``
between the cells' WGS84 centres, for small grids at five latitudes and four headings (all
pairs) and for large grids (random pairs). Speed: best of 5, one thread.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np
from pyproj import Geod

from uavfleet.geo import Area, area_geojson

GEOD = Geod(ellps="WGS84")


def free_area(lat: float, lon: float, size: float, rows: int, cols: int, heading: float) -> Area:
    return Area(lat, lon, size, rows, cols, heading, np.zeros((rows, cols), bool), (0, 0))


def errors(area: Area, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    la, lb = area.cells_to_latlon(a), area.cells_to_latlon(b)
    _, _, true = GEOD.inv(la[:, 1], la[:, 0], lb[:, 1], lb[:, 0])
    return np.abs(area.cell_size_m * np.hypot(*(a - b).T) - true)


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    worst = 0.0
    for lat, heading in itertools.product([0, 45, 60, 78, -78], [0, 37.5, 90, 211]):
        area = free_area(lat, 7.25, 10.0, 8, 11, heading)
        cells = np.argwhere(np.ones(area.shape, bool))
        pairs = np.array(list(itertools.combinations(range(len(cells)), 2)))
        worst = max(worst, float(errors(area, cells[pairs[:, 0]], cells[pairs[:, 1]]).max()))
    print(
        f"8x11 cells of 10 m, 5 latitudes x 4 headings, all pairs: max error {worst * 1e3:.1e} mm"
    )
    rng = np.random.default_rng(5)
    for rows, cols, size in [
        (200, 150, 20.0),
        (256, 256, 40.0),
        (256, 256, 100.0),
        (256, 256, 195.0),
    ]:
        area = free_area(52.1, -1.3, size, rows, cols, 12.0)
        a = np.stack([rng.integers(0, rows, 20_000), rng.integers(0, cols, 20_000)], axis=1)
        b = np.stack([rng.integers(0, rows, 20_000), rng.integers(0, cols, 20_000)], axis=1)
        err = errors(area, a, b)
        print(
            f"{rows}x{cols} cells of {size:g} m ({rows * size / 1e3:.1f} x "
            f"{cols * size / 1e3:.1f} km), 20k random pairs: max error {err.max() * 1e3:.2f} mm"
        )

    start = time.perf_counter()
    area = free_area(45.0, 7.0, 10.0, 256, 256, 30.0)
    _ = area.transformer
    build = time.perf_counter() - start
    cells = np.argwhere(np.ones(area.shape, bool))
    latlon = area.cells_to_latlon(cells)
    forward = best_of(lambda: area.cells_to_latlon(cells))
    backward = best_of(lambda: area.latlons_to_cells(latlon))
    one_fwd = best_of(lambda: [area.cell_to_latlon((r, c)) for r, c in cells[:1000]]) / 1000
    one_back = best_of(lambda: [area.latlon_to_cell(la, lo) for la, lo in latlon[:1000]]) / 1000
    export = best_of(lambda: area_geojson(area), repeat=2)
    print(f"first Area + Transformer: {build * 1e3:.1f} ms")
    print(f"cells_to_latlon, 65536 cells: {forward * 1e3:.1f} ms")
    print(f"latlons_to_cells, 65536 points: {backward * 1e3:.1f} ms")
    print(
        f"cell_to_latlon, one cell: {one_fwd * 1e6:.0f} us; latlon_to_cell: {one_back * 1e6:.0f} us"
    )
    print(f"area_geojson, 256x256 cells: {export:.2f} s")


if __name__ == "__main__":
    # No options: the parser gives --help, and refuses a mistyped option rather than running.
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    main()
