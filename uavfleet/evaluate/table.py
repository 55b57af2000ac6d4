"""Summaries of evaluation rows, and ``table.md`` in the form of the paper's Table 1."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Summary:
    """One method under one set of conditions, over all its episodes."""

    method: str
    comm: str
    comm_loss: float
    comm_delay: int
    obs_noise: float
    hidden_share: float
    sense_radius: int
    lose_uavs: int
    episodes: int
    coverage: float
    """Mean coverage, 0..1."""
    overlap: float
    """Mean overlap, 0..1."""
    makespan_median: float | None
    """Median makespan over all episodes, an episode not fully covered counting as a failure
    (worse than any finish); None when the median episode failed."""
    makespan_mean: float | None
    """Mean makespan over the fully covered episodes only (a failure has no makespan to add)."""
    ratio_median: float | None
    """Median makespan / lower bound, failures counted as in ``makespan_median``."""
    ratio_mean: float | None
    """Mean makespan / lower bound over the fully covered episodes only."""
    survivor_ratio_median: float | None
    """Median makespan / the survivors' lower bound (= ratio_median when nobody is lost),
    failures counted as in ``makespan_median``."""
    full: float
    """Share of episodes fully covered."""
    returned: float
    """Share of episodes where every UAV got home."""
    illegal_mean: float
    fallback_share: float | None
    """Fallback decisions / all decisions (wrapped policies only)."""

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _stat(values: Sequence[float], fn: Any) -> float | None:
    return float(fn(values)) if values else None


def median_with_failures(finished: Sequence[float], failures: int) -> float | None:
    """The median over every episode, a failed one ranking behind every finish: a method that
    leaves maps uncovered cannot improve its median by dropping them. None when the median
    itself is a failure (or there are no episodes)."""
    if not finished and not failures:
        return None
    median = float(np.median([*finished, *([math.inf] * failures)]))
    return None if math.isinf(median) else median


Conditions = tuple[str, float, int, float, float, int, int]


def conditions(row: dict[str, Any]) -> Conditions:
    """comm, loss, delay, obs noise, hidden share, sense radius, UAVs lost (rows written before
    the last three existed read as declared terrain, radius 1, nobody lost)."""
    return (
        row["comm"],
        float(row["comm_loss"]),
        int(row["comm_delay"]),
        float(row["obs_noise"]),
        float(row.get("hidden_share", 0.0)),
        int(row.get("sense_radius", 1)),
        int(row.get("lose_uavs", 0)),
    )


def summarize(rows: Iterable[dict[str, Any]]) -> list[Summary]:
    """One :class:`Summary` per (method, conditions), in first-seen order."""
    groups: dict[tuple[str, Conditions], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["method"], conditions(row)), []).append(row)
    out = []
    for (method, cond), items in groups.items():
        done = [r for r in items if r["makespan"] is not None]
        spans = [float(r["makespan"]) for r in done]
        ratios = [float(r["makespan_ratio"]) for r in done if r["makespan_ratio"] is not None]
        survivor = [
            float(r.get("survivor_ratio") or r["makespan_ratio"])
            for r in done
            if r["makespan_ratio"] is not None
        ]
        failed = len(items) - len(done)
        wrapped = [r for r in items if r.get("fallback_decisions") is not None]
        decisions = sum(int(r["decisions"] or 0) for r in wrapped)
        out.append(
            Summary(
                method=method,
                comm=cond[0],
                comm_loss=cond[1],
                comm_delay=cond[2],
                obs_noise=cond[3],
                hidden_share=cond[4],
                sense_radius=cond[5],
                lose_uavs=cond[6],
                episodes=len(items),
                coverage=float(np.mean([r["coverage"] for r in items])),
                overlap=float(np.mean([r["overlap"] for r in items])),
                makespan_median=median_with_failures(spans, failed),
                makespan_mean=_stat(spans, np.mean),
                ratio_median=median_with_failures(ratios, failed),
                ratio_mean=_stat(ratios, np.mean),
                survivor_ratio_median=median_with_failures(survivor, failed),
                full=len(done) / len(items),
                returned=float(np.mean([bool(r["all_returned"]) for r in items])),
                illegal_mean=float(np.mean([r["illegal_moves"] for r in items])),
                fallback_share=(
                    sum(int(r["fallback_decisions"]) for r in wrapped) / decisions
                    if wrapped and decisions
                    else None
                ),
            )
        )
    return out


def _num(value: float | None, fmt: str) -> str:
    return (
        "—"
        if value is None or (isinstance(value, float) and math.isnan(value))
        else fmt.format(value)
    )


def conditions_text(s: Summary) -> str:
    parts = [f"comm {s.comm}"]
    if s.comm == "per-agent":
        parts.append(f"loss {s.comm_loss:g}, delay {s.comm_delay}")
    parts.append(f"obs noise {s.obs_noise:g}")
    if s.hidden_share > 0:
        parts.append(f"{s.hidden_share:.0%} of obstacles hidden, sense radius {s.sense_radius}")
    if s.lose_uavs:
        parts.append(f"{s.lose_uavs} UAV(s) lost")
    return ", ".join(parts)


def markdown_table(summaries: Sequence[Summary]) -> str:
    """Table 1 rows for summaries that share their conditions."""
    with_fb = any(s.fallback_share is not None for s in summaries)
    with_loss = any(s.lose_uavs for s in summaries)
    head = [
        "Method",
        "Coverage %",
        "Overlap %",
        "Makespan median",
        "Makespan mean",
        "Makespan/LB median",
        "Makespan/LB mean",
        *(["Makespan/survivor LB median"] if with_loss else []),
        "Fully covered %",
        "Return success %",
        "Illegal moves",
    ]
    if with_fb:
        head.append("Fallback decisions %")
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for s in summaries:
        cells = [
            s.method,
            f"{100 * s.coverage:.1f}",
            f"{100 * s.overlap:.1f}",
            _num(s.makespan_median, "{:.0f}"),
            _num(s.makespan_mean, "{:.1f}"),
            _num(s.ratio_median, "{:.3f}"),
            _num(s.ratio_mean, "{:.3f}"),
            *([_num(s.survivor_ratio_median, "{:.3f}")] if with_loss else []),
            f"{100 * s.full:.0f}",
            f"{100 * s.returned:.0f}",
            f"{s.illegal_mean:.1f}",
        ]
        if with_fb:
            cells.append(
                _num(None if s.fallback_share is None else 100 * s.fallback_share, "{:.1f}")
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def render_table_md(
    rows: Sequence[dict[str, Any]],
    *,
    suite: str,
    maps: int,
    seeds: int,
    command: str | None = None,
) -> str:
    """The whole ``table.md``: one Table 1 per set of conditions."""
    summaries = summarize(rows)
    by_cond: dict[str, list[Summary]] = {}
    for s in summaries:
        by_cond.setdefault(conditions_text(s), []).append(s)
    out = [
        f"# Evaluation on `{suite}`",
        "",
        f"{maps} maps x {seeds} seed(s) per method; every method ran on the same scenarios "
        "with the same seeds.",
        "",
    ]
    if command:
        out += ["Command:", "", f"    {command}", ""]
    for cond, items in by_cond.items():
        out += [f"## {cond}", "", markdown_table(items), ""]
    out += [
        "Coverage and overlap are means over all episodes. Makespan is the steps until every free"
        " cell is covered, LB = ceil((F - N) / N) for F free cells and N UAVs. Medians are over "
        "all episodes, an episode not fully covered counting as a failure that ranks behind every"
        " finish ('—' when the median episode failed); means are over the fully covered episodes "
        "only, whose share is 'Fully covered %'. Return success: every surviving UAV back at the "
        "base within the budget. Illegal moves: mean per episode, the simulator's own RTL "
        "included. With lost UAVs, the survivor LB is the least makespan given the loss steps "
        "(each UAV adds at most one new cell a step, a lost one only before its loss).",
        "",
    ]
    return "\n".join(out)
