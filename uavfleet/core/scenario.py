"""Scenarios: an obstacle grid, the UAVs' start cells, the base cell and the step budget.

File format (JSON)::

    {"name": "demo", "grid": ["....#", "...?."], "starts": [[0, 0], [1, 0]],
     "base": [0, 0], "max_steps": 500}

``#`` is a declared obstacle, ``?`` a hidden one (an obstacle no UAV knows before sensing it).

A suite file is ``{"scenarios": [scenario, ...]}``. Loading validates everything and raises
:class:`ScenarioError` with a message that names the problem.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from uavfleet.core.atomic import atomic_write_text
from uavfleet.core.errors import UavfleetError
from uavfleet.core.grid import Cell
from uavfleet.core.planning import distance_from

#: Largest grid side in cells, for scenario files, spec strings and area files alike: policies
#: are trained on grids far smaller, and a side of thousands (a typo) would ask for gigabytes.
MAX_GRID_SIDE = 256
#: Longest episode in steps. A 256x256 map has 65,536 cells, so more than a million steps is a
#: typo, and the simulator keeps step counts in fixed-width integers that a larger one overflows.
MAX_EPISODE_STEPS = 1_000_000

OBSTACLE_CHAR = "#"
HIDDEN_CHAR = "?"  # an obstacle that is not declared: found only by sensing
FREE_CHAR = "."
StartMode = Literal["random", "base"]


class ScenarioError(UavfleetError, ValueError):
    """A scenario or suite that cannot be used, with the reason in the message."""


@dataclass(frozen=True, eq=False)
class Scenario:
    """One coverage problem. ``obstacles`` is ``bool [H, W]`` (True = blocked): the truth.

    ``declared`` (``bool [H, W]``, a subset of ``obstacles``; None = all of them) are the
    obstacles known before take-off, like an area file's no-fly zones; the rest are hidden until
    a UAV senses them. ``area`` is the (rows, cols) of the area itself when the grid was padded
    (None = the whole grid): padding is outside the area, always declared, never hidden.
    """

    name: str
    obstacles: npt.NDArray[np.bool_]
    starts: tuple[Cell, ...]
    base: Cell
    max_steps: int
    declared: npt.NDArray[np.bool_] | None = None
    area: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        self._normalize()
        validate(self)

    def _normalize(self, trusted: bool = False) -> None:
        """Arrays read-only, cells as :class:`Cell` of ints; ``trusted`` (code that builds valid
        scenarios from valid parts) skips the subset check and keeps cells that are Cells."""
        obstacles = np.asarray(self.obstacles, dtype=bool)
        obstacles.setflags(write=False)
        object.__setattr__(self, "obstacles", obstacles)
        if self.declared is not None:
            declared = np.asarray(self.declared, dtype=bool)
            if not trusted and (declared.shape != obstacles.shape or (declared & ~obstacles).any()):
                raise ScenarioError(
                    f"scenario {self.name!r}: declared obstacles must be a subset of the "
                    "obstacles, on the same grid"
                )
            declared.setflags(write=False)
            object.__setattr__(self, "declared", declared)
        if not (trusted and type(self.base) is Cell and all(type(s) is Cell for s in self.starts)):
            object.__setattr__(self, "starts", tuple(Cell(int(r), int(c)) for r, c in self.starts))
            object.__setattr__(self, "base", Cell(int(self.base[0]), int(self.base[1])))
        elif type(self.starts) is not tuple:
            object.__setattr__(self, "starts", tuple(self.starts))

    @classmethod
    def _valid_by_construction(
        cls,
        name: str,
        obstacles: npt.NDArray[np.bool_],
        starts: tuple[Cell, ...],
        base: Cell,
        max_steps: int,
        declared: npt.NDArray[np.bool_] | None = None,
        area: tuple[int, int] | None = None,
    ) -> Scenario:
        """A scenario from code that guarantees :func:`validate` would pass (the generator and
        padding), without running its BFS again: the simulator draws a fresh map every reset,
        and that second BFS was a third of the batched env's reset cost. Cells that are Cells
        of ints are kept as they are."""
        scn = cls.__new__(cls)
        put = object.__setattr__
        put(scn, "name", name)
        put(scn, "obstacles", obstacles)
        put(scn, "starts", starts)
        put(scn, "base", base)
        put(scn, "max_steps", max_steps)
        put(scn, "declared", declared)
        put(scn, "area", area)
        scn._normalize(trusted=True)
        return scn

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.obstacles.shape[0]), int(self.obstacles.shape[1]))

    @property
    def num_agents(self) -> int:
        return len(self.starts)

    @property
    def free_cells(self) -> int:
        return int((~self.obstacles).sum())

    @property
    def declared_obstacles(self) -> npt.NDArray[np.bool_]:
        """The obstacles known before take-off (all of them unless some are hidden)."""
        return self.obstacles if self.declared is None else self.declared

    @property
    def hidden_count(self) -> int:
        return 0 if self.declared is None else int((self.obstacles & ~self.declared).sum())

    def with_hidden(self, share: float, rng: np.random.Generator) -> Scenario:
        """This scenario with ``round(share * K)`` of its K area obstacles hidden (drawn from
        ``rng``; padding stays declared). Hiding none or all of them draws nothing."""
        if not 0.0 <= share <= 1.0:
            raise ScenarioError(f"the hidden share of obstacles must be in [0, 1], got {share}")
        if share == 0.0:
            return self
        rows, cols = self.area or self.shape
        inside = np.zeros(self.shape, dtype=bool)
        inside[:rows, :cols] = True
        candidates = np.flatnonzero(self.declared_obstacles & inside)
        count = round(share * len(candidates))
        declared = self.declared_obstacles.copy()
        # hiding every candidate needs no draw
        hide = candidates if count == len(candidates) else rng.choice(candidates, count, False)
        declared.reshape(-1)[hide] = False
        return Scenario._valid_by_construction(
            self.name, self.obstacles, self.starts, self.base, self.max_steps, declared, self.area
        )

    @property
    def lower_bound(self) -> int:
        """Makespan lower bound ``ceil((F - N) / N)``: each UAV adds at most one new cell a step
        and the N start cells are covered at step 0."""
        return lower_bound(self.free_cells, self.num_agents)

    def to_dict(self) -> dict[str, Any]:
        chars = np.array([FREE_CHAR, HIDDEN_CHAR, OBSTACLE_CHAR])
        codes = self.obstacles.astype(np.int8) + self.declared_obstacles
        grid = ["".join(chars[row]) for row in codes]
        return {
            "name": self.name,
            "grid": grid,
            "starts": [list(s) for s in self.starts],
            "base": list(self.base),
            "max_steps": self.max_steps,
        }

    def padded(self, rows: int, cols: int) -> Scenario:
        """This scenario on a larger ``rows x cols`` grid, the extra cells (south and east, so the
        north-west origin stays put) filled with obstacles."""
        h, w = self.shape
        if rows < h or cols < w:
            raise ScenarioError(
                f"scenario {self.name!r} is {h}x{w} and does not fit a {rows}x{cols} grid"
            )
        if (rows, cols) == (h, w):
            return self
        obstacles = np.ones((rows, cols), dtype=bool)
        obstacles[:h, :w] = self.obstacles
        declared = None
        if self.declared is not None:
            declared = obstacles.copy()
            declared[:h, :w] = self.declared
        # Padding adds only obstacles around a valid scenario: still valid.
        return Scenario._valid_by_construction(
            self.name, obstacles, self.starts, self.base, self.max_steps, declared,
            self.area or (h, w),
        )  # fmt: skip


def lower_bound(free_cells: int, num_agents: int) -> int:
    return max(0, math.ceil((free_cells - num_agents) / num_agents))


def validate(scn: Scenario) -> None:
    """Raise :class:`ScenarioError` unless ``scn`` is a usable coverage problem."""
    obstacles = scn.obstacles
    if obstacles.ndim != 2 or obstacles.shape[0] == 0 or obstacles.shape[1] == 0:
        raise ScenarioError(f"scenario {scn.name!r}: the grid must be a non-empty 2-D array")
    shape = scn.shape
    if max(shape) > MAX_GRID_SIDE:
        raise ScenarioError(
            f"scenario {scn.name!r}: a {shape[0]}x{shape[1]} grid is over the "
            f"{MAX_GRID_SIDE}x{MAX_GRID_SIDE} limit"
        )
    if not scn.starts:
        raise ScenarioError(f"scenario {scn.name!r}: at least one start cell is needed")
    if not 1 <= scn.max_steps <= MAX_EPISODE_STEPS:
        raise ScenarioError(
            f"scenario {scn.name!r}: max_steps must be in 1..{MAX_EPISODE_STEPS}, "
            f"got {scn.max_steps}"
        )
    for label, cell in [*((f"start {i}", s) for i, s in enumerate(scn.starts)), ("base", scn.base)]:
        if not (0 <= cell.row < shape[0] and 0 <= cell.col < shape[1]):
            raise ScenarioError(
                f"scenario {scn.name!r}: {label} {list(cell)} is off the {shape[0]}x{shape[1]} grid"
            )
        if obstacles[cell]:
            raise ScenarioError(f"scenario {scn.name!r}: {label} {list(cell)} is on an obstacle")
    if len(set(scn.starts)) != len(scn.starts):
        seen: set[Cell] = set()
        dup = next(s for s in scn.starts if s in seen or seen.add(s))  # type: ignore[func-returns-value]
        raise ScenarioError(f"scenario {scn.name!r}: two agents start on cell {list(dup)}")
    dist = distance_from(obstacles, scn.base)
    unreachable = (~obstacles) & (dist < 0)
    if unreachable.any():
        r, c = np.argwhere(unreachable)[0]
        raise ScenarioError(
            f"scenario {scn.name!r}: {int(unreachable.sum())} free cells cannot be reached from "
            f"the base, e.g. [{r}, {c}]; mark them '#' or connect them"
        )


# --------------------------------------------------------------------------- files


def _cell(value: Any, what: str, name: str) -> Cell:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise ScenarioError(f"scenario {name!r}: {what} must be [row, col] integers, got {value!r}")
    return Cell(value[0], value[1])


def scenario_from_dict(data: Mapping[str, Any], default_name: str = "scenario") -> Scenario:
    """Parse the JSON form of a scenario; raises :class:`ScenarioError` naming the problem."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"a scenario must be a JSON object, got {type(data).__name__}")
    name = data.get("name", default_name)
    if not isinstance(name, str):
        raise ScenarioError(f"scenario name must be a string, got {name!r}")
    unknown = set(data) - {"name", "grid", "starts", "base", "max_steps"}
    if unknown:
        raise ScenarioError(f"scenario {name!r}: unknown keys {sorted(unknown)}")
    for key in ("grid", "starts", "base", "max_steps"):
        if key not in data:
            raise ScenarioError(f"scenario {name!r}: missing key {key!r}")
    grid = data["grid"]
    if not isinstance(grid, list) or not grid or not all(isinstance(r, str) for r in grid):
        raise ScenarioError(f"scenario {name!r}: grid must be a non-empty list of row strings")
    width = len(grid[0])
    for i, row in enumerate(grid):
        if len(row) != width:
            raise ScenarioError(
                f"scenario {name!r}: ragged grid, row {i} has {len(row)} cells, row 0 has {width}"
            )
        bad = set(row) - {OBSTACLE_CHAR, HIDDEN_CHAR, FREE_CHAR}
        if bad:
            raise ScenarioError(
                f"scenario {name!r}: unknown character(s) {sorted(bad)} in row {i}; use "
                f"'{OBSTACLE_CHAR}' for obstacles, '{HIDDEN_CHAR}' for hidden obstacles and "
                f"'{FREE_CHAR}' for free cells"
            )
    if width == 0:
        raise ScenarioError(f"scenario {name!r}: grid rows are empty")
    starts_raw = data["starts"]
    if not isinstance(starts_raw, list):
        raise ScenarioError(f"scenario {name!r}: starts must be a list of [row, col]")
    starts = tuple(_cell(s, f"start {i}", name) for i, s in enumerate(starts_raw))
    base = _cell(data["base"], "base", name)
    max_steps = data["max_steps"]
    if not isinstance(max_steps, int) or isinstance(max_steps, bool):
        raise ScenarioError(f"scenario {name!r}: max_steps must be an integer, got {max_steps!r}")
    obstacles = np.array([[ch != FREE_CHAR for ch in row] for row in grid], dtype=bool)
    declared = None
    if any(HIDDEN_CHAR in row for row in grid):
        declared = np.array([[ch == OBSTACLE_CHAR for ch in row] for row in grid], dtype=bool)
    return Scenario(name, obstacles, starts, base, max_steps, declared)


def _read_json(path: str | Path) -> Any:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{path} is not UTF-8 text (byte {exc.start}); a scenario file is JSON"
        ) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None


def load_scenario(path: str | Path) -> Scenario:
    """Load one scenario file."""
    data = _read_json(path)
    try:
        return scenario_from_dict(data, default_name=Path(path).stem)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def load_suite(path: str | Path) -> list[Scenario]:
    """Load a suite file ``{"scenarios": [...]}``; a bare scenario file is a suite of one."""
    data = _read_json(path)
    try:
        if isinstance(data, Mapping) and "scenarios" in data:
            items = data["scenarios"]
            if not isinstance(items, list) or not items:
                raise ScenarioError("'scenarios' must be a non-empty list")
            return [
                scenario_from_dict(item, f"{Path(path).stem}-{i}") for i, item in enumerate(items)
            ]
        return [scenario_from_dict(data, default_name=Path(path).stem)]
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def save_suite(path: str | Path, scenarios: Iterable[Scenario]) -> None:
    """Write a suite file atomically (a crash leaves the old file or the new one)."""
    atomic_write_text(path, json.dumps({"scenarios": [s.to_dict() for s in scenarios]}, indent=1))


# --------------------------------------------------------------------------- generation


def _keep_largest_component(obstacles: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """Obstacles plus every free cell outside the largest free component (so free space is
    connected)."""
    remaining = ~obstacles
    left = int(remaining.sum())
    best: npt.NDArray[np.bool_] | None = None
    best_size = 0
    # Stop once the best component outweighs every cell not yet labelled.
    while left > best_size:
        seed = tuple(np.argwhere(remaining)[0])
        component = distance_from(obstacles, seed) >= 0
        size = int(component.sum())
        if size > best_size:
            best, best_size = component, size
        remaining &= ~component
        left -= size
    if best is None:
        raise ScenarioError("the generated map has no free cell")
    return ~best


def generate_scenario(
    rng: np.random.Generator,
    rows: int,
    cols: int,
    density: float,
    num_agents: int,
    *,
    starts: StartMode = "random",
    max_steps: int = 500,
    name: str = "random",
) -> Scenario:
    """A random map with about ``density`` obstacle cells and connected free space.

    ``starts="random"`` puts the base and the UAVs on distinct random free cells;
    ``starts="base"`` clusters the UAVs on the free cells nearest the base (the base first).
    """
    if not 0.0 <= density < 1.0:
        raise ScenarioError(f"obstacle density must be in [0, 1), got {density}")
    if rows < 1 or cols < 1:
        raise ScenarioError(f"grid size must be positive, got {rows}x{cols}")
    for _ in range(100):
        obstacles = rng.random((rows, cols)) < density
        if obstacles.all():
            continue
        obstacles = _keep_largest_component(obstacles)
        free = np.argwhere(~obstacles)
        if len(free) >= num_agents + 1:
            break
    else:
        raise ScenarioError(
            f"cannot place {num_agents} agents on a {rows}x{cols} map with density {density}"
        )
    if starts == "random":
        picks = rng.choice(len(free), size=num_agents + 1, replace=False)
        base = Cell(*map(int, free[picks[0]]))
        start_cells = tuple(Cell(*map(int, free[i])) for i in picks[1:])
    elif starts == "base":
        base = Cell(*map(int, free[rng.integers(len(free))]))
        dist = distance_from(obstacles, base)
        order = np.lexsort((rng.random(len(free)), dist[free[:, 0], free[:, 1]]))
        start_cells = tuple(Cell(*map(int, free[i])) for i in order[:num_agents])
    else:
        raise ScenarioError(f"unknown start mode {starts!r}; use 'random' or 'base'")
    if not 1 <= max_steps <= MAX_EPISODE_STEPS:
        raise ScenarioError(f"max_steps must be in 1..{MAX_EPISODE_STEPS}, got {max_steps}")
    # One connected free component, distinct free starts and base: valid by construction.
    return Scenario._valid_by_construction(name, obstacles, start_cells, base, max_steps)


# --------------------------------------------------------------------------- spec strings

_SPEC_RE = re.compile(r"^random:(\d+)x(\d+):([0-9.]+):(\d+)((?::[a-z_]+=[^:]+)*)$")
#: Spec keys that set simulator options: key -> (make_env keyword, type).
SPEC_ENV_OPTIONS: dict[str, tuple[str, type]] = {
    "hidden": ("hidden_obstacles", float),
    "sense": ("sense_radius", int),
    "lose": ("lose_uavs", int),
}


@dataclass(frozen=True)
class RandomSpec:
    """``random:HxW:DENSITY:AGENTS[:starts=random|base][:steps=N][:pad=HxW][:min=HxW]``
    ``[:hidden=F][:sense=R][:lose=K]``.

    A fresh random map per episode. ``min`` draws the map size uniformly between ``min`` and
    ``HxW``; ``pad`` pads every map with obstacles to a fixed grid (what a policy is trained on).
    ``hidden``, ``sense`` and ``lose`` are the simulator's ``hidden_obstacles``,
    ``sense_radius`` and ``lose_uavs`` options, carried by the spec (:attr:`env_options`).
    """

    rows: int
    cols: int
    density: float
    num_agents: int
    starts: StartMode = "random"
    max_steps: int = 500
    pad: tuple[int, int] | None = None
    min_size: tuple[int, int] | None = None
    env_options: tuple[tuple[str, float | int], ...] = ()
    """Simulator options named in the spec, as (make_env keyword, value) pairs."""
    text: str = field(default="", compare=False)

    @property
    def grid_shape(self) -> tuple[int, int]:
        return self.pad or (self.rows, self.cols)

    def sample(self, rng: np.random.Generator, name: str = "random") -> Scenario:
        rows, cols = self.rows, self.cols
        if self.min_size is not None:
            rows = int(rng.integers(self.min_size[0], self.rows + 1))
            cols = int(rng.integers(self.min_size[1], self.cols + 1))
        scn = generate_scenario(
            rng,
            rows,
            cols,
            self.density,
            self.num_agents,
            starts=self.starts,
            max_steps=self.max_steps,
            name=name,
        )
        return scn.padded(*self.pad) if self.pad else scn


def _size(text: str, what: str) -> tuple[int, int]:
    match = re.fullmatch(r"(\d+)x(\d+)", text)
    if not match:
        raise ScenarioError(f"{what} must look like 20x20, got {text!r}")
    rows, cols = int(match[1]), int(match[2])
    if not (1 <= rows <= MAX_GRID_SIDE and 1 <= cols <= MAX_GRID_SIDE):
        raise ScenarioError(f"{what} {rows}x{cols}: each side must be in 1..{MAX_GRID_SIDE} cells")
    return rows, cols


def parse_spec(text: str) -> RandomSpec:
    """Parse a spec string such as ``random:20x20:0.1:3``; raises :class:`ScenarioError`."""
    match = _SPEC_RE.match(text.strip())
    if not match:
        raise ScenarioError(
            f"bad env spec {text!r}; expected random:HxW:DENSITY:AGENTS[:key=value...], "
            "e.g. random:20x20:0.1:3"
        )
    rows, cols = _size(f"{match[1]}x{match[2]}", f"spec {text!r}: map size")
    agents = int(match[4])
    try:
        density = float(match[3])
    except ValueError:
        density = math.nan
    if not 0.0 <= density < 1.0:
        raise ScenarioError(f"spec {text!r}: obstacle density must be in [0, 1), got {match[3]}")
    options: dict[str, Any] = {}
    env_options: dict[str, float | int] = {}
    for item in filter(None, match[5].split(":")):
        key, value = item.split("=", 1)
        if key == "starts":
            if value not in ("random", "base"):
                raise ScenarioError(f"spec {text!r}: starts must be random or base")
            options["starts"] = value
        elif key == "steps":
            if not value.isdigit() or not 1 <= int(value) <= MAX_EPISODE_STEPS:
                raise ScenarioError(
                    f"spec {text!r}: steps must be an integer in 1..{MAX_EPISODE_STEPS}"
                )
            options["max_steps"] = int(value)
        elif key == "pad":
            options["pad"] = _size(value, "pad")
        elif key == "min":
            options["min_size"] = _size(value, "min")
            if options["min_size"][0] > rows or options["min_size"][1] > cols:
                raise ScenarioError(f"spec {text!r}: min {value} is larger than the map")
        elif key in SPEC_ENV_OPTIONS:
            keyword, kind = SPEC_ENV_OPTIONS[key]
            try:
                env_options[keyword] = kind(value)
            except ValueError:
                raise ScenarioError(
                    f"spec {text!r}: {key} must be a {kind.__name__}, got {value!r}"
                ) from None
        else:
            raise ScenarioError(f"spec {text!r}: unknown option {key!r}")
    if agents < 1:
        raise ScenarioError(f"spec {text!r}: the agent count must be positive")
    pad = options.get("pad")
    if pad is not None and (pad[0] < rows or pad[1] < cols):
        raise ScenarioError(f"spec {text!r}: pad {pad[0]}x{pad[1]} is smaller than the map")
    return RandomSpec(
        rows, cols, density, agents, env_options=tuple(env_options.items()), text=text, **options
    )
