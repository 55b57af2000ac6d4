"""The fault language of ``uavfleet demo``: parsed here, applied by the fleet's processes.

Faults (``--faults``, repeatable or comma-separated). Times are vehicle seconds: for crash and
mesh-restart since the first vehicle started exploring (take-off done); for the others on the
mock vehicle's own clock since it was powered up, which the demo does once every agent has loaded
its policy (arming and take-off take about 10 s of it):

* ``crash:ID@T``          vehicle ID is lost at T: its mock, agent and daemon are killed
* ``loss:P`` / ``loss:P@ID``  MAVLink packet loss P in both directions (all vehicles, or one)
* ``mesh-restart:ID@T``   vehicle ID's mesh daemon is killed at T and restarted a second later
* ``battery:ID@PCT``      vehicle ID takes off with PCT % charge (its agent returns it early)
* ``battery-failsafe:ID@T``  vehicle ID's autopilot triggers its battery failsafe (RTL) at T
* ``outage:ID@T+D``       vehicle ID's MAVLink link is silent from T for D seconds
* ``cut:LINK@T+D``        with ``--isolate netns``: link LINK (``r0-r1``, or ``vI``, vehicle
                          I's link to its relay) goes down at T and up again D seconds later
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from uavfleet.demo.errors import DemoError


@dataclass(frozen=True)
class Fault:
    """One parsed fault: what, on which vehicle (None: all) or link, when, how much, how long."""

    kind: str
    vehicle: int | None = None
    at_s: float | None = None
    value: float | None = None
    duration_s: float | None = None
    link: str | None = None


_FAULT_RES = {
    "crash": re.compile(r"^crash:(\d+)@([0-9.]+)$"),
    "loss": re.compile(r"^loss:([0-9.]+)(?:@(\d+))?$"),
    "mesh-restart": re.compile(r"^mesh-restart:(\d+)@([0-9.]+)$"),
    "battery": re.compile(r"^battery:(\d+)@([0-9.]+)$"),
    "battery-failsafe": re.compile(r"^battery-failsafe:(\d+)@([0-9.]+)$"),
    "outage": re.compile(r"^outage:(\d+)@([0-9.]+)\+([0-9.]+)$"),
    "cut": re.compile(r"^cut:([a-z0-9-]+)@([0-9.]+)\+([0-9.]+)$"),
}


def parse_faults(items: Sequence[str], num_uavs: int) -> list[Fault]:
    """Parse ``--faults`` values; raises :class:`DemoError` naming a bad one."""
    faults: list[Fault] = []
    for raw in (part.strip() for item in items for part in item.split(",")):
        if not raw:
            continue
        kind = raw.split(":", 1)[0]
        pattern = _FAULT_RES.get(kind)
        match = pattern.match(raw) if pattern else None
        if match is None:
            raise DemoError(
                f"bad fault {raw!r}; use crash:ID@T, loss:P[@ID], mesh-restart:ID@T, "
                "battery:ID@PCT, battery-failsafe:ID@T, outage:ID@T+D or cut:LINK@T+D"
            )
        g = match.groups()
        if kind == "loss":
            fault = Fault(kind, int(g[1]) if g[1] is not None else None, value=float(g[0]))
            if not 0.0 <= float(g[0]) < 1.0:
                raise DemoError(f"fault {raw!r}: loss must be a probability below 1")
        elif kind == "battery":
            fault = Fault(kind, int(g[0]), value=float(g[1]))
            if not 0.0 < float(g[1]) <= 100.0:
                raise DemoError(f"fault {raw!r}: the charge must be in (0, 100]")
        elif kind == "cut":
            fault = Fault(kind, at_s=float(g[1]), duration_s=float(g[2]), link=g[0])
        elif kind == "outage":
            fault = Fault(kind, int(g[0]), at_s=float(g[1]), duration_s=float(g[2]))
        else:
            fault = Fault(kind, int(g[0]), at_s=float(g[1]))
        if fault.vehicle is not None and not 0 <= fault.vehicle < num_uavs:
            raise DemoError(f"fault {raw!r}: vehicle {fault.vehicle} is not in 0..{num_uavs - 1}")
        faults.append(fault)
    return faults
