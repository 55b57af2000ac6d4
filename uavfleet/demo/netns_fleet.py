"""The demo's fleet with every vehicle on a host of its own (``uavfleet demo --isolate netns``).

The same processes as :class:`~uavfleet.demo.fleet.Fleet`, each vehicle's three in its own
namespace; each vehicle's daemon connects only to its relay, and the relays (``uavfleet mesh``
routers in namespaces of their own) connect to each other (:mod:`uavfleet.demo.netns`).
The summary gets the links' byte counters as the relays' interfaces counted them, the cuts, and
whether any namespace forwarded IP.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

from uavfleet.demo.config import DemoConfig
from uavfleet.demo.faults import Fault
from uavfleet.demo.fleet import Fleet
from uavfleet.demo.netns import RELAY_PORT, Network, Topology
from uavfleet.demo.procs import Proc, wait_for_line


class NetnsFleet(Fleet):
    def __init__(self, cfg: DemoConfig, area: Any, starts: Sequence[tuple[int, int]]) -> None:
        self.network = Network(Topology.named(cfg.topology, cfg.uavs), cfg.uavs)
        super().__init__(cfg, area, starts)
        self.relays = [self._relay(j) for j in range(self.network.topology.relays)]
        self.cuts: list[dict[str, Any]] = []
        self._timers: list[threading.Timer] = []
        self._t0 = time.monotonic()
        self._counters: dict[str, Any] = {}
        self._forwarding: dict[str, bool] = {}

    def daemon_connect(self, i: int) -> list[str]:
        return [self.network.vehicle_uplink(i)]

    def host(self, i: int, argv: list[str]) -> list[str]:
        return self.network.exec_argv(self.network.vehicles[i], argv)

    def _relay(self, j: int) -> Proc:
        cfg = self.cfg
        connect = self.network.relay_uplinks(j)
        argv = self.command(
            "mesh",
            "--mission",
            cfg.mission,
            "--listen",
            f"tcp/0.0.0.0:{RELAY_PORT}",
            "--store",
            str(self.out / "mesh" / f"relay_{j}"),
            "--lease-s",
            str(cfg.lease_s),
            *(["--connect", *connect] if connect else []),
        )
        ns = self.network.relays[j]
        return Proc(
            f"relay {j}",
            self.network.exec_argv(ns, argv),
            self.procs_dir / f"relay_{j}.log",
            self.env,
        )

    def start(self) -> None:
        self.network.create()
        self._t0 = time.monotonic()
        self._forwarding = {
            ns: self.network.forwarding(ns) for ns in (*self.network.relays, *self.network.vehicles)
        }
        for r in self.relays:
            r.start()
        for r in self.relays:
            wait_for_line(r, "mesh daemon ready", 30.0)
        super().start()

    def cut(self, fault: Fault) -> None:
        """Link ``fault.link`` down now, up again after ``fault.duration_s`` vehicle seconds."""
        assert fault.link is not None
        self.network.set_link(fault.link, up=False)
        entry: dict[str, Any] = {"link": fault.link, "down_s": self._since(), "up_s": None}
        self.cuts.append(entry)

        def heal() -> None:
            self.network.set_link(str(fault.link), up=True)
            entry["up_s"] = self._since()

        timer = threading.Timer(float(fault.duration_s or 0.0) / self.cfg.time_scale, heal)
        timer.daemon = True
        timer.start()
        self._timers.append(timer)

    def _since(self) -> float:
        return round(time.monotonic() - self._t0, 2)

    def stop(self) -> None:
        for t in self._timers:
            t.cancel()
        try:
            super().stop()
            for r in self.relays:
                r.stop()
            self._counters = self.network.counters()
        finally:
            self.network.remove()

    def report(self) -> dict[str, Any]:
        net = self.network
        return {
            "network": {
                "prefix": net.prefix,
                "vehicles": net.vehicles,
                "relays": net.relays,
                "attach": list(net.topology.attach),
                "links": [
                    {"name": n, "a": x.a, "b": x.b, "dev_a": x.dev(x.a), "dev_b": x.dev(x.b)}
                    for n, x in zip(net.link_names(), net.links, strict=True)
                ],
                "cuts": self.cuts,
                "forwarding": self._forwarding,
                "counters": self._counters,
            }
        }
