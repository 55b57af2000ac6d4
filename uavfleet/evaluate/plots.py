"""PNG figures of an evaluation: a bar chart per metric, coverage maps side by side, and the
loss-rate sweep. Matplotlib's object API on the Agg canvas (no pyplot state, no display)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from uavfleet.core import Scenario
from uavfleet.evaluate.table import Summary

if TYPE_CHECKING:
    from uavfleet.evaluate.paired import Paired

#: metric file stem -> (label, getter, scale)
BAR_METRICS: dict[str, tuple[str, str, float]] = {
    "coverage": ("Coverage %", "coverage", 100.0),
    "overlap": ("Overlap %", "overlap", 100.0),
    "makespan": ("Makespan median (steps)", "makespan_median", 1.0),
    "makespan_ratio": ("Makespan / lower bound, median", "ratio_median", 1.0),
    "full_coverage": ("Fully covered maps %", "full", 100.0),
    "return_success": ("Return success %", "returned", 100.0),
}


def _figure(width: float, height: float) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=100)


def bar_charts(summaries: Sequence[Summary], out_dir: Path, title: str) -> list[Path]:
    """``bar_<metric>.png`` for each metric of :data:`BAR_METRICS`."""
    paths = []
    names = [s.method for s in summaries]
    for stem, (label, attr, scale) in BAR_METRICS.items():
        values = [getattr(s, attr) for s in summaries]
        heights = [np.nan if v is None else v * scale for v in values]
        fig = _figure(max(4.0, 1.1 * len(names) + 1.5), 3.6)
        ax = fig.add_subplot()
        bars = ax.bar(range(len(names)), np.nan_to_num(heights, nan=0.0), color="#4c72b0")
        for bar, h in zip(bars, heights, strict=True):
            text = "n/a" if np.isnan(h) else f"{h:.3g}"
            ax.annotate(
                text,
                (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                ha="center",
                va="bottom",
                fontsize=8,
            )
        ax.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
        ax.set_ylabel(label)
        ax.set_title(f"{title}: {label}", fontsize=9)
        fig.tight_layout()
        path = out_dir / f"bar_{stem}.png"
        fig.savefig(path)
        paths.append(path)
    return paths


def coverage_maps(
    scenario: Scenario,
    owners: Mapping[str, npt.NDArray[np.integer]],
    path: Path,
) -> Path:
    """One panel per method: each cell coloured by the UAV that covered it first, obstacles
    black, unexplored white, base and starts marked."""
    from sim.render import PALETTE

    methods = list(owners)
    h, w = scenario.shape
    cols = min(len(methods), 3)
    rows = (len(methods) + cols - 1) // cols
    panel = max(2.6, min(5.0, w * 0.18))
    fig = _figure(panel * cols + 0.4, panel * rows * h / w + 0.8 * rows)
    for k, method in enumerate(methods):
        ax = fig.add_subplot(rows, cols, k + 1)
        owner = np.asarray(owners[method])
        img = np.full((h, w, 3), 255, dtype=np.uint8)
        owned = owner >= 0
        img[owned] = PALETTE[owner[owned] % len(PALETTE)]
        img[np.asarray(scenario.obstacles)] = 0
        ax.imshow(img, interpolation="nearest")
        ax.plot(
            scenario.base.col,
            scenario.base.row,
            marker="s",
            markersize=7,
            markerfacecolor="none",
            markeredgecolor="black",
            markeredgewidth=1.5,
        )
        for s in scenario.starts:
            ax.plot(s.col, s.row, marker="o", markersize=3, color="black")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(method, fontsize=9)
    fig.suptitle(f"coverage by UAV, {scenario.name}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return path


def line_plot(
    path: Path,
    series: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    xlabel: str,
    ylabel: str,
    title: str,
) -> Path:
    """One line per method (``series``: method -> (xs, ys)), markers on the points."""
    fig = _figure(5.0, 3.6)
    ax = fig.add_subplot()
    for method, (xs, ys) in series.items():
        ax.plot(xs, ys, marker="o", label=method)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return path


def sweep_plots(summaries: Sequence[Summary], out_dir: Path, title: str) -> list[Path]:
    """Coverage and median makespan / lower bound against the comm loss rate, per method."""
    methods: dict[str, list[Summary]] = {}
    for s in summaries:
        methods.setdefault(s.method, []).append(s)
    paths = []
    for stem, attr, label, scale in (
        ("sweep_coverage", "coverage", "Coverage %", 100.0),
        ("sweep_makespan", "ratio_median", "Makespan / lower bound, median", 1.0),
    ):
        series = {}
        for method, items in methods.items():
            items = sorted(items, key=lambda s: s.comm_loss)
            xs = [s.comm_loss for s in items]
            ys = [np.nan if getattr(s, attr) is None else getattr(s, attr) * scale for s in items]
            series[method] = (xs, ys)
        paths.append(
            line_plot(
                out_dir / f"{stem}.png",
                series,
                "map-sharing loss rate",
                label,
                f"{title}: {label} vs loss",
            )
        )
    return paths


def paired_plot(results: Sequence[Paired], out_dir: Path, title: str) -> Path | None:
    """``paired_<reference>.png``: each method's per-map makespan ratio to the reference with
    its 90 % interval, in the run's method order (so a series of checkpoints reads as a curve),
    against the line of parity. With several sets of conditions, the first set's are drawn."""
    if not results:
        return None
    first = [p for p in results if p.conditions == results[0].conditions]
    ratios = np.array([p.ratio for p in first])
    errors = np.array([[p.ratio - p.low for p in first], [p.high - p.ratio for p in first]])
    fig = _figure(max(4.5, 0.9 * len(first) + 2.0), 3.6)
    ax = fig.add_subplot()
    ax.errorbar(range(len(first)), ratios, yerr=errors, fmt="o-", capsize=4, color="#4c72b0")
    ax.axhline(1.0, color="0.4", linestyle="--", linewidth=1)
    ax.set_xticks(range(len(first)), [p.method for p in first], rotation=20, ha="right", fontsize=8)
    reference = first[0].reference
    ax.set_ylabel(f"makespan / {reference}'s, per map (geo-mean)", fontsize=8)
    ax.set_title(f"{title}: paired against {reference} (90 % interval)", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out_dir / f"paired_{reference}.png"
    fig.savefig(path)
    return path
