"""Training curves as a PNG: episode reward with its moving average (the paper's Figures 5-7)
and coverage, against environment steps."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from uavfleet.train.metrics import read_metrics


def moving_average(
    values: np.ndarray, window: int, weights: np.ndarray | None = None
) -> np.ndarray:
    """Trailing (weighted) mean over up to ``window`` points, ignoring NaN (NaN where none yet).

    Weights are the episodes behind each point, so an update in which one short episode ended
    does not count as much as one in which fifty did."""
    values = np.asarray(values, dtype=float)
    w = np.ones(len(values)) if weights is None else np.nan_to_num(np.asarray(weights, float))
    out = np.full(len(values), math.nan)
    for i in range(len(values)):
        lo = max(0, i - window + 1)
        chunk, cw = values[lo : i + 1], w[lo : i + 1]
        ok = ~np.isnan(chunk) & (cw > 0)
        if ok.any():
            out[i] = float(np.average(chunk[ok], weights=cw[ok]))
    return out


def plot_curves(metrics_csv: str | Path, out_png: str | Path, window: int = 20) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(metrics_csv)
    steps = np.array([r.get("global_step", math.nan) for r in rows])

    def col(name: str) -> np.ndarray:
        return np.array([r.get(name, math.nan) for r in rows], dtype=float)

    fig, (ax_r, ax_c) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    eps = col("charts/episodes")
    ret = col("charts/episodic_return")
    ok = ~np.isnan(ret)
    ax_r.plot(steps[ok], ret[ok], color="tab:blue", alpha=0.35, lw=1, label="episode reward")
    ax_r.plot(
        steps,
        moving_average(ret, window, eps),
        color="tab:blue",
        lw=2,
        label=f"moving average ({window} updates, by episodes)",
    )
    ax_r.set_ylabel("team episode reward")
    if ok.any():
        ax_r.legend(loc="lower right")
    else:  # a short run: say so rather than draw empty axes
        ax_r.set_yticks([])
        ax_r.text(
            0.5,
            0.5,
            "no episode has finished yet",
            transform=ax_r.transAxes,
            ha="center",
            va="center",
        )
    ax_r.grid(alpha=0.3)
    cov = col("coverage/mean")
    full = col("coverage/full_rate")
    ok = ~np.isnan(cov)
    ax_c.plot(steps[ok], 100 * cov[ok], color="tab:green", alpha=0.35, lw=1)
    ax_c.plot(
        steps,
        100 * moving_average(cov, window, eps),
        color="tab:green",
        lw=2,
        label="mean coverage at episode end",
    )
    ax_c.plot(
        steps,
        100 * moving_average(full, window, eps),
        color="tab:orange",
        lw=2,
        label="episodes fully covered",
    )
    live = col("coverage/live")
    ax_c.plot(
        steps,
        100 * live,
        color="tab:gray",
        lw=1,
        marker="o" if len(steps) < 3 else None,  # one update is one point, still visible
        label="coverage of the running episodes",
    )
    ax_c.set_ylabel("%")
    ax_c.set_ylim(0, 101)
    ax_c.set_xlim(0, 1.02 * max(1.0, float(np.nanmax(steps, initial=0.0))))
    ax_c.set_xlabel("environment steps")
    ax_c.legend(loc="lower right")
    ax_c.grid(alpha=0.3)
    fig.suptitle(f"training curves: {Path(metrics_csv).parent.name}")
    return _save(fig, out_png)


def plot_imitation(imitation_csv: str | Path, out_png: str | Path) -> Path:
    """The DAgger rounds: how often the student's argmax matches the teacher, and the
    cross-entropy, after each round's training on everything gathered so far."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with Path(imitation_csv).open() as fh:
        rows = list(csv.DictReader(fh))
    rounds = np.array([int(r["round"]) + 1 for r in rows])
    samples = [int(r["samples"]) for r in rows]
    accuracy = np.array([100 * float(r["imitation/accuracy"]) for r in rows])
    loss = np.array([float(r["imitation/loss"]) for r in rows])
    fig, (ax_a, ax_l) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax_a.plot(rounds, accuracy, "o-", color="tab:blue")
    for x, y, n in zip(rounds, accuracy, samples, strict=True):
        ax_a.annotate(f"{n / 1000:.0f}k", (x, y), textcoords="offset points", xytext=(0, 6))
    ax_a.set_ylabel("agrees with the teacher (%)")
    ax_a.set_ylim(0, 100)
    ax_a.grid(alpha=0.3)
    ax_l.plot(rounds, loss, "o-", color="tab:red")
    ax_l.set_ylabel("cross-entropy")
    ax_l.set_xlabel("DAgger round (1: the teacher flies; later: the student, teacher labels)")
    ax_l.set_xticks(rounds)
    ax_l.grid(alpha=0.3)
    fig.suptitle(f"imitation: {Path(imitation_csv).parent.name} (labels: samples so far)")
    return _save(fig, out_png)


def _save(fig: Any, out_png: str | Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out_png = Path(out_png)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png
