"""The robustness study of ``uavfleet eval --robustness``: each condition alone and all together,
every method on the same seeds, and a sweep over each factor's levels.

Conditions (on top of the command's own, e.g. ``--sense-radius``):

* ``declared``: every obstacle known before take-off, nobody lost, one shared map (Table 1);
* ``hidden``: every obstacle hidden until sensed;
* ``lost``: one UAV lost per episode;
* ``comm``: per-agent maps, 10 % delta loss, 2 steps of delay;
* ``all``: the three together (the ``robust-20x20`` conditions).

The sweep adds 50 % hidden, two UAVs lost (for fleets of three or more) and 30 % loss, so
each factor is plotted at three levels (``robustness_<factor>.png``: median makespan / lower
bound against the level).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from uavfleet.evaluate.runner import EvalOptions
from uavfleet.evaluate.table import Summary, _num

#: factor -> (levels, EvalOptions fields at a level, axis label)
FACTORS: dict[str, tuple[tuple[float, ...], str]] = {
    "hidden": ((0.0, 0.5, 1.0), "share of obstacles hidden"),
    "lost": ((0, 1, 2), "UAVs lost"),
    "comm": ((0.0, 0.1, 0.3), "map-delta loss rate (2 steps of delay)"),
}


@dataclass(frozen=True)
class Condition:
    label: str
    options: EvalOptions
    factor: str | None = None
    level: float = 0.0


def _at(base: EvalOptions, factor: str, level: float) -> EvalOptions:
    if factor == "hidden":
        return replace(base, hidden_obstacles=float(level))
    if factor == "lost":
        return replace(base, lose_uavs=int(level))
    if level == 0:
        return base
    return replace(base, comm="per-agent", comm_loss=float(level), comm_delay=2)


def robustness_conditions(base: EvalOptions, num_agents: int) -> list[Condition]:
    """The table's five conditions first, then the sweep's extra levels (losing all of a
    ``num_agents`` fleet is not a level)."""
    plain = replace(base, comm="shared", comm_loss=0.0, comm_delay=0, hidden_obstacles=0.0)
    plain = replace(plain, lose_uavs=0)
    table = [
        Condition("declared", plain),
        Condition("hidden", _at(plain, "hidden", 1.0), "hidden", 1.0),
        Condition("lost", _at(plain, "lost", 1), "lost", 1),
        Condition("comm", _at(plain, "comm", 0.1), "comm", 0.1),
        Condition("all", _at(_at(_at(plain, "hidden", 1.0), "lost", 1), "comm", 0.1)),
    ]
    extra = [
        Condition(f"{factor} {level:g}", _at(plain, factor, level), factor, level)
        for factor, (levels, _) in FACTORS.items()
        for level in levels
        if level not in (0, 0.0)
        and not any(c.factor == factor and c.level == level for c in table)
        and not (factor == "lost" and level >= num_agents)
    ]
    return table + extra


def conditions_of(item: EvalOptions | Summary) -> tuple[Any, ...]:
    """The conditions of a run's options or of a summary, as one comparable tuple."""
    if isinstance(item, Summary):
        return _summary_key(item)
    return _key(item)


def _key(options: EvalOptions) -> tuple[Any, ...]:
    return (
        options.comm,
        float(options.comm_loss),
        int(options.comm_delay),
        float(options.obs_noise),
        float(options.hidden_obstacles),
        int(options.sense_radius),
        int(options.lose_uavs),
    )


def _summary_key(s: Summary) -> tuple[Any, ...]:
    return (
        s.comm,
        s.comm_loss,
        s.comm_delay,
        s.obs_noise,
        s.hidden_share,
        s.sense_radius,
        s.lose_uavs,
    )


def _lookup(
    summaries: list[Summary], conditions: list[Condition]
) -> dict[tuple[str, str], Summary]:
    by_key = {(s.method, _summary_key(s)): s for s in summaries}
    return {
        (method, c.label): by_key[(method, _key(c.options))]
        for c in conditions
        for method in dict.fromkeys(s.method for s in summaries)
        if (method, _key(c.options)) in by_key
    }


def robustness_md(summaries: list[Summary], conditions: list[Condition]) -> str:
    """The robustness table: per method and condition, median makespan / LB, the share of
    episodes fully covered, and (with losses) median makespan / the survivors' LB."""
    table = conditions[:5]
    cells = _lookup(summaries, table)
    methods = list(dict.fromkeys(s.method for s in summaries))
    head = ["Method", *(c.label for c in table)]
    lines = [
        "| " + " | ".join(head) + " |",
        "|" + "|".join("---" for _ in head) + "|",
    ]
    for method in methods:
        row = [method]
        for c in table:
            s = cells.get((method, c.label))
            if s is None:
                row.append("—")
                continue
            text = f"{_num(s.ratio_median, '{:.2f}')} ({100 * s.full:.0f} %)"
            if s.lose_uavs:
                text += f", surv. {_num(s.survivor_ratio_median, '{:.2f}')}"
            row.append(text)
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(
        [
            "## Robustness",
            "",
            "Median makespan / lower bound over all episodes, one not fully covered counting as "
            "a failure behind every finish ('—' when the median episode failed; share of "
            "episodes fully covered in brackets; with a lost UAV also the median over the "
            "survivors' bound). "
            "declared: every obstacle known, nobody lost, one shared map; hidden: every "
            "obstacle hidden until sensed; lost: one UAV lost at a seeded step in 10-60 % of "
            "the lower bound; comm: per-agent maps, 10 % delta loss, 2 steps of delay; all: "
            "the three together.",
            "",
            *lines,
            "",
        ]
    )


def robustness_plots(
    summaries: list[Summary], conditions: list[Condition], out_dir: Path, title: str
) -> list[Path]:
    """``robustness_<factor>.png``: median makespan / LB per method against each factor."""
    from uavfleet.evaluate.plots import line_plot

    cells = _lookup(summaries, conditions)
    methods = list(dict.fromkeys(s.method for s in summaries))
    paths = []
    for factor, (levels, label) in FACTORS.items():
        at = {0.0: conditions[0].label}
        at.update({float(c.level): c.label for c in conditions if c.factor == factor})
        series = {}
        for method in methods:
            ys = []
            for level in levels:
                s = cells.get((method, at.get(float(level), "")))
                ys.append(np.nan if s is None or s.ratio_median is None else s.ratio_median)
            series[method] = (list(levels), ys)
        path = out_dir / f"robustness_{factor}.png"
        paths.append(
            line_plot(
                path,
                series,
                label,
                "Makespan / lower bound, median",
                f"{title}: makespan / LB vs {factor}",
            )
        )
    return paths
