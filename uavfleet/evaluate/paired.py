"""Paired comparison of two methods on the same maps: the per-map makespan ratio.

A median over 100 maps moves by a few hundredths between two nearby policies, because each
method has its easy and its hard maps; the ratio map by map cancels the map's own difficulty. The
figure is the geometric mean of ``makespan(method) / makespan(reference)`` over every (map, seed,
conditions) both ran, with a bootstrap 90 % interval over the maps (fixed seed, so a rerun prints
the same interval). An episode that did not cover its map counts as its whole step budget: a
failure is never left out.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavfleet.evaluate.robustness import conditions_of
from uavfleet.evaluate.table import Summary, conditions, conditions_text

#: Bootstrap resamples, and the interval's tails (5 % each side).
RESAMPLES = 4000
TAIL = 0.05


@dataclass(frozen=True)
class Paired:
    """``method`` against ``reference`` under one set of conditions."""

    method: str
    reference: str
    conditions: tuple[Any, ...]
    pairs: int
    ratio: float  # geometric mean of the per-map makespan ratio
    low: float
    high: float
    better: float  # share of the pairs where ``method`` finished sooner
    worse: float


def _key(row: dict[str, Any]) -> tuple[Any, ...]:
    return (conditions(row), row["scenario_index"], row["repeat"])


def _span(row: dict[str, Any]) -> float:
    """The makespan, or the steps the episode ran (its budget) when it did not cover the map."""
    return float(row["makespan"] if row["makespan"] is not None else row["steps"])


def paired(rows: Iterable[dict[str, Any]], reference: str) -> list[Paired]:
    """Every other method of ``rows`` against ``reference``, per set of conditions, in
    first-seen order; methods that share no (map, seed, conditions) with it are left out."""
    rows = list(rows)
    ref = {_key(r): _span(r) for r in rows if r["method"] == reference}
    groups: dict[tuple[str, tuple[Any, ...]], list[float]] = {}
    for row in rows:
        key = _key(row)
        if row["method"] == reference or key not in ref:
            continue
        logs = groups.setdefault((row["method"], key[0]), [])
        logs.append(float(np.log(_span(row) / ref[key])))
    rng = np.random.default_rng(0)
    out = []
    for (method, cond), logs in groups.items():
        r = np.array(logs)
        boot = rng.choice(r, (RESAMPLES, len(r))).mean(axis=1)
        out.append(
            Paired(
                method=method,
                reference=reference,
                conditions=cond,
                pairs=len(r),
                ratio=float(np.exp(r.mean())),
                low=float(np.exp(np.quantile(boot, TAIL))),
                high=float(np.exp(np.quantile(boot, 1 - TAIL))),
                better=float((r < 0).mean()),
                worse=float((r > 0).mean()),
            )
        )
    return out


def paired_md(results: Sequence[Paired], summaries: Sequence[Summary]) -> str:
    """The ``table.md`` section of :func:`paired`'s results (``summaries`` name the
    conditions)."""
    if not results:
        return ""
    names = {conditions_of(s): conditions_text(s) for s in summaries}
    reference = results[0].reference
    out = [
        f"## Paired against {reference}",
        "",
        f"Per map: makespan / {reference}'s makespan on the same map, seed and conditions (a map "
        "not fully covered counts as its step budget); the geometric mean over the maps with a "
        "bootstrap 90 % interval, and the share of maps where each finished sooner or later.",
        "",
        "| Method | Conditions | Maps | Makespan ratio | 90 % interval | Sooner % | Later % |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in results:
        out.append(
            f"| {p.method} | {names.get(p.conditions, '')} | {p.pairs} | "
            f"{p.ratio:.3f} | [{p.low:.3f}, {p.high:.3f}] | {100 * p.better:.0f} | "
            f"{100 * p.worse:.0f} |"
        )
    return "\n".join(out) + "\n"
