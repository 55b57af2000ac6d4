"""The demo's ``tracks.png``: who covered which cell first, the tracks, the base (matplotlib,
imported inside :func:`save_tracks_figure` only)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

# The tracks figure and the GeoJSON colour vehicles alike: one palette, kept by the geo export.
from uavfleet.geo.export import PALETTE

#: Obstacles found in flight, in the figure and the GeoJSON (declared ones stay dark).
FOUND_FILL = "#c0392b"
DECLARED_FILL = "#333333"


def save_tracks_figure(
    path: str | Path,
    area: Any,
    owner: npt.NDArray[np.integer],
    tracks: Sequence[Sequence[tuple[int, int]]],
    title: str = "coverage by vehicle",
    found: Sequence[tuple[int, int]] = (),
) -> Path:
    """The paper's Figure 2 on metric axes: each cell filled with the colour of the vehicle that
    covered it first, declared no-fly cells dark, obstacles ``found`` in flight red, each
    vehicle's track as a line, the base marked. Axes are metres east and north of the area's
    north-west corner (rotated grids show rotated)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    owner = np.asarray(owner)[: area.rows, : area.cols]
    found_set = set(found)
    fig = Figure(figsize=(7, 6), dpi=110)
    ax = fig.add_subplot()
    _draw_cells(ax, area, owner, found_set)
    _draw_tracks(ax, area, tracks)
    bx, by = area.cell_to_xy_m(area.base_cell)
    ax.plot(bx, by, marker="*", ms=16, color="gold", mec="black", zorder=5)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("east of the origin (m)")
    ax.set_ylabel("north of the origin (m)")
    ax.set_title(title)
    _legend(ax, owner, len(tracks), found_set)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path


def _draw_cells(
    ax: Any, area: Any, owner: npt.NDArray[np.integer], found: set[tuple[int, int]]
) -> None:
    """Every cell as its (possibly rotated) quadrilateral, filled by who covered it first."""
    from matplotlib.collections import PolyCollection

    rows, cols = area.rows, area.cols
    rr, cc = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    corners = np.stack(
        [np.stack([rr + dr, cc + dc], axis=-1) for dr, dc in ((0, 0), (0, 1), (1, 1), (1, 0))],
        axis=2,
    ).reshape(-1, 2)
    xy = area.frame.rc_to_xy(corners.astype(float)).reshape(rows * cols, 4, 2)
    colours = []
    for r in range(rows):
        for c in range(cols):
            if area.obstacles[r, c]:
                colours.append(DECLARED_FILL)
            elif (r, c) in found:
                colours.append(FOUND_FILL)
            elif owner[r, c] >= 0:
                colours.append(PALETTE[int(owner[r, c]) % len(PALETTE)])
            else:
                colours.append("#ffffff")
    ax.add_collection(PolyCollection(xy, facecolors=colours, edgecolors="#bbbbbb", linewidths=0.5))


def _draw_tracks(ax: Any, area: Any, tracks: Sequence[Sequence[tuple[int, int]]]) -> None:
    """Each vehicle's cell centres as a darker line of its colour, its first cell a dot."""
    from matplotlib.colors import to_rgb

    for i, track in enumerate(tracks):
        if len(track) == 0:
            continue
        centres = area.cells_to_xy_m(np.asarray(track, dtype=np.int64))
        # A small offset per vehicle keeps tracks that share cells apart on the figure.
        centres = centres + (i - (len(tracks) - 1) / 2) * 0.12 * area.cell_size_m
        dark = tuple(0.55 * x for x in to_rgb(PALETTE[i % len(PALETTE)]))
        ax.plot(centres[:, 0], centres[:, 1], "-", color=dark, lw=1.2, alpha=0.9)
        ax.plot(centres[0, 0], centres[0, 1], "o", color=PALETTE[i % len(PALETTE)], mec="black")


def _legend(
    ax: Any, owner: npt.NDArray[np.integer], vehicles: int, found: set[tuple[int, int]]
) -> None:
    from matplotlib.patches import Patch

    handles = [
        Patch(color=PALETTE[i % len(PALETTE)], label=f"UAV {i}: {int((owner == i).sum())} cells")
        for i in range(vehicles)
    ]
    handles.append(Patch(color=DECLARED_FILL, label="no-fly (declared)"))
    if found:
        handles.append(Patch(color=FOUND_FILL, label=f"found in flight: {len(found)} cells"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
