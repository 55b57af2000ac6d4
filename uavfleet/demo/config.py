"""What one ``uavfleet demo`` run is asked to do: fleet, area, policy, faults, speed, outputs."""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from uavfleet import policies
from uavfleet.demo.faults import Fault

#: Package data (a link to examples/areas/ in the repository), so an installed wheel finds it.
DEFAULT_AREA = Path(str(resources.files("uavfleet.demo") / "areas" / "demo-field.json"))
MAX_UAVS = 16


@dataclass
class DemoConfig:
    """One demo run (the ``uavfleet demo`` options, and a few that tests and benchmarks set)."""

    uavs: int = 3
    area: Path = DEFAULT_AREA
    #: Cell size of a drawn area (GeoJSON, KML), over the file's own or the KML default.
    cell_size_m: float | None = None
    policy: str = policies.DEFAULT
    faults: list[Fault] = field(default_factory=list)
    time_scale: float = 3.0
    out: Path = Path("out/demo")
    mission: str = ""
    timeout_s: float = 600.0
    """Wall-clock bound on the whole mission."""
    base_alt_m: float = 20.0
    alt_sep_m: float = 3.0
    progress: bool = True
    patience: int = 5
    lease_s: float = 2.0
    extra_fly_args: list[str] = field(default_factory=list)
    extra_vehicle_args: list[str] = field(default_factory=list)
    """Appended to every mock vehicle's command line (e.g. a slower battery drain)."""
    isolate: str = "none"
    """``netns``: every vehicle a host of its own behind relays (:mod:`uavfleet.demo.netns`)"""
    topology: str = "chain"
    hidden_obstacles: Path | None = None
    """GeoJSON polygons the vehicles' proximity sensors see and the agents are not given."""
    gcs: str | None = None
    """Also start the ground station, serving on this HOST:PORT."""
