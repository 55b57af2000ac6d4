"""Per-update training metrics: summaries of finished episodes and the DIR/metrics.csv log."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Columns of metrics.csv, in order (namespaced as CleanRL's TensorBoard tags).
COLUMNS: tuple[str, ...] = (
    "update",
    "global_step",
    "agent_steps",
    "time/elapsed_s",
    "charts/SPS",
    "charts/episodes",
    "charts/episodic_return",
    "charts/episodic_length",
    "coverage/mean",
    "coverage/full_rate",
    "coverage/makespan_ratio",
    "coverage/overlap",
    "coverage/live",
    "charts/learning_rate",
    "charts/ent_coef",
    "losses/value_loss",
    "losses/policy_loss",
    "losses/entropy",
    "losses/old_approx_kl",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/explained_variance",
    "charts/kickstart_coef",
    "losses/kickstart",
)


def _get(ep: Any, name: str, default: Any = None) -> Any:
    if isinstance(ep, Mapping):
        return ep.get(name, default)
    return getattr(ep, name, default)


def episode_summary(episodes: Iterable[Any]) -> dict[str, float]:
    """Means over the episodes that finished during one update (NaN when none did).

    ``charts/episodic_return`` is the team return (sum over agents), ``coverage/makespan_ratio``
    the median makespan / lower bound over fully covered episodes."""
    eps = list(episodes)
    out = {
        "charts/episodes": float(len(eps)),
        "charts/episodic_return": math.nan,
        "charts/episodic_length": math.nan,
        "coverage/mean": math.nan,
        "coverage/full_rate": math.nan,
        "coverage/makespan_ratio": math.nan,
        "coverage/overlap": math.nan,
    }
    if not eps:
        return out
    returns = [float(np.sum(_get(ep, "episode_return", _get(ep, "returns", 0.0)))) for ep in eps]
    coverage = [float(_get(ep, "coverage", math.nan)) for ep in eps]
    ratios = [
        float(_get(ep, "makespan")) / max(1, int(_get(ep, "lower_bound", 1) or 1))
        for ep in eps
        if _get(ep, "makespan") is not None
    ]
    overlap = [float(_get(ep, "overlap", math.nan)) for ep in eps]
    out.update(
        {
            "charts/episodic_return": float(np.mean(returns)),
            "charts/episodic_length": float(np.mean([float(_get(ep, "steps", 0)) for ep in eps])),
            "coverage/mean": float(np.mean(coverage)),
            "coverage/full_rate": float(np.mean([c >= 1.0 - 1e-9 for c in coverage])),
            "coverage/makespan_ratio": float(np.median(ratios)) if ratios else math.nan,
            "coverage/overlap": float(np.mean(overlap)),
        }
    )
    return out


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else f"{value:.6g}"
    return str(value)


class MetricsLog:
    """Appends one row per update to a CSV file; on resume, drops rows past the checkpoint."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def start(self) -> None:
        with self.path.open("w", newline="") as fh:
            csv.writer(fh).writerow(COLUMNS)

    def truncate(self, update: int) -> None:
        rows = read_metrics(self.path) if self.path.exists() else []
        self.start()
        for row in rows:
            if row.get("update") is not None and row["update"] <= update:
                self.append(row)

    def append(self, row: Mapping[str, Any]) -> None:
        with self.path.open("a", newline="") as fh:
            csv.writer(fh).writerow([_fmt(row.get(c)) for c in COLUMNS])


def read_metrics(path: str | Path) -> list[dict[str, float]]:
    """Rows of a metrics.csv as floats (NaN for empty cells)."""
    with Path(path).open(newline="") as fh:
        rows = []
        for raw in csv.DictReader(fh):
            rows.append({k: float(v) if v not in ("", None) else math.nan for k, v in raw.items()})
        return rows
