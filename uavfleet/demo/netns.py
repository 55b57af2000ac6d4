"""Vehicles as separate hosts: Linux network namespaces joined through relay routers.

Every vehicle gets a namespace of its own (its mock vehicle, agent and mesh daemon talk over
that namespace's loopback) with one point-to-point veth link to a relay; every relay is a
namespace running ``uavfleet mesh`` as a Zenoh router, linked to other relays. Namespaces do not
forward IP (``net.ipv4.ip_forward`` is 0 in a fresh one), so a vehicle's packets end at its
relay's router, and the map gets to another vehicle only by being routed by the relays.

Topologies: ``chain`` (two relays in a line, vehicles alternate between them), ``star`` (one
relay), or a JSON file ``{"relays": R, "vehicles": [relay of vehicle 0, ...], "links": [[a, b],
...]}`` (relay-to-relay links). Link ``k`` is the subnet ``10.213.k.0/24``: ``.1`` on the
relay (or the first relay of a relay link), ``.2`` on the other end. Partitions take a link
down and up (``ip link set``); there is no netem in this kernel, so lossy links are not modelled
here (the demo's ``loss:`` fault drops MAVLink at the mock vehicle).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavfleet.core import UavfleetError

RELAY_PORT = 7447
TOPOLOGIES = ("chain", "star")


class NetnsError(UavfleetError):
    """Namespaces that cannot be made here (no root, no ``ip``), or a bad topology."""


@dataclass(frozen=True)
class Link:
    """A veth pair: ``a`` (a relay) gets ``.1``, ``b`` (a vehicle or relay) ``.2``."""

    index: int
    a: str
    b: str

    @property
    def name(self) -> str:
        return f"{self.a}-{self.b}"

    def addr(self, end: str) -> str:
        return f"10.213.{self.index}.{1 if end == self.a else 2}"

    def dev(self, end: str) -> str:
        """The interface name inside ``end``'s namespace (15 characters at most)."""
        return f"l{self.index}{'a' if end == self.a else 'b'}"


@dataclass(frozen=True)
class Topology:
    relays: int
    attach: tuple[int, ...]
    """The relay of each vehicle."""
    relay_links: tuple[tuple[int, int], ...]

    @classmethod
    def named(cls, spec: str, uavs: int) -> Topology:
        if spec == "chain":
            return cls(2, tuple(i % 2 for i in range(uavs)), ((0, 1),))
        if spec == "star":
            return cls(1, (0,) * uavs, ())
        path = Path(spec)
        if not path.is_file():
            raise NetnsError(f"--topology must be chain, star or a JSON file, got {spec!r}")
        try:
            data = json.loads(path.read_text())
            topo = cls(
                int(data["relays"]),
                tuple(int(v) for v in data["vehicles"]),
                tuple((int(a), int(b)) for a, b in data.get("links", [])),
            )
        except (ValueError, KeyError, TypeError) as exc:
            raise NetnsError(f"topology {spec}: {exc}") from None
        if len(topo.attach) != uavs:
            raise NetnsError(f"topology {spec} places {len(topo.attach)} vehicles, not {uavs}")
        ok = range(topo.relays)
        if not all(r in ok for r in topo.attach) or not all(
            a in ok and b in ok and a != b for a, b in topo.relay_links
        ):
            raise NetnsError(f"topology {spec} names a relay outside 0..{topo.relays - 1}")
        return topo

    def links(self, prefix: str) -> list[Link]:
        out = [
            Link(k, f"{prefix}r{a}", f"{prefix}r{b}") for k, (a, b) in enumerate(self.relay_links)
        ]
        base = len(out)
        out += [Link(base + i, f"{prefix}r{r}", f"{prefix}v{i}") for i, r in enumerate(self.attach)]
        return out


def _ip(*args: str) -> str:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if done.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {done.stderr.strip() or done.returncode}")
    return done.stdout


def check_namespaces_available() -> None:
    """One line saying why not, where namespaces cannot be made."""
    if os.geteuid() != 0:
        raise NetnsError("--isolate netns needs root (it creates network namespaces)")
    if shutil.which("ip") is None:
        raise NetnsError("--isolate netns needs the 'ip' tool (iproute2)")


class Network:
    """The namespaces and links of one fleet, named with a unique prefix; :meth:`remove`
    deletes every namespace of that prefix (veth pairs go with them)."""

    def __init__(self, topology: Topology, uavs: int, prefix: str | None = None) -> None:
        self.topology = topology
        self.prefix = prefix or f"uf{os.getpid() % 100000}"
        self.vehicles = [f"{self.prefix}v{i}" for i in range(uavs)]
        self.relays = [f"{self.prefix}r{j}" for j in range(topology.relays)]
        self.links = topology.links(self.prefix)

    def create(self) -> None:
        check_namespaces_available()
        try:
            for ns in (*self.relays, *self.vehicles):
                _ip("netns", "add", ns)
                _ip("-n", ns, "link", "set", "lo", "up")
            for link in self.links:
                _ip("link", "add", "uftmp0", "type", "veth", "peer", "name", "uftmp1")
                for tmp, end in (("uftmp0", link.a), ("uftmp1", link.b)):
                    _ip("link", "set", tmp, "netns", end)
                    _ip("-n", end, "link", "set", tmp, "name", link.dev(end))
                    _ip("-n", end, "addr", "add", f"{link.addr(end)}/24", "dev", link.dev(end))
                    _ip("-n", end, "link", "set", link.dev(end), "up")
        except BaseException:
            self.remove()
            raise

    def remove(self) -> None:
        for ns in (*self.vehicles, *self.relays):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=20)
        subprocess.run(["ip", "link", "del", "uftmp0"], capture_output=True, timeout=20)

    def exec_argv(self, ns: str, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", ns, *argv]

    def link(self, name: str) -> Link:
        """A link by ``rA-rB`` or ``vI`` (a vehicle's link to its relay)."""
        for link in self.links:
            short = (link.a.removeprefix(self.prefix), link.b.removeprefix(self.prefix))
            if name in ("-".join(short), short[1] if short[1].startswith("v") else ""):
                return link
        raise NetnsError(f"no link {name!r}; links: {', '.join(self.link_names())}")

    def link_names(self) -> list[str]:
        names = []
        for link in self.links:
            a, b = (x.removeprefix(self.prefix) for x in (link.a, link.b))
            names.append(b if b.startswith("v") else f"{a}-{b}")
        return names

    def set_link(self, name: str, up: bool) -> None:
        link = self.link(name)
        for end in (link.a, link.b):
            _ip("-n", end, "link", "set", link.dev(end), "up" if up else "down")

    def relay_endpoint(self, relay: int, via: Link) -> str:
        return f"tcp/{via.addr(f'{self.prefix}r{relay}')}:{RELAY_PORT}"

    def vehicle_uplink(self, i: int) -> str:
        """The endpoint vehicle ``i``'s daemon connects to: its relay, across its own link."""
        link = next(x for x in self.links if x.b == self.vehicles[i])
        return f"tcp/{link.addr(link.a)}:{RELAY_PORT}"

    def relay_uplinks(self, j: int) -> list[str]:
        """Relay ``j`` connects to every relay it links to with a lower number."""
        me = self.relays[j]
        return [f"tcp/{x.addr(x.a)}:{RELAY_PORT}" for x in self.links if x.b == me]

    def counters(self) -> dict[str, dict[str, dict[str, int]]]:
        """Bytes and packets of every interface, per namespace (``ip -s -j link``)."""
        out: dict[str, dict[str, dict[str, int]]] = {}
        for ns in (*self.relays, *self.vehicles):
            rows: list[dict[str, Any]] = json.loads(_ip("-n", ns, "-s", "-j", "link", "show"))
            out[ns] = {
                r["ifname"]: {
                    "rx_bytes": int(r["stats64"]["rx"]["bytes"]),
                    "tx_bytes": int(r["stats64"]["tx"]["bytes"]),
                }
                for r in rows
            }
        return out

    def forwarding(self, ns: str) -> bool:
        out = subprocess.run(
            ["ip", "netns", "exec", ns, "sysctl", "-n", "net.ipv4.ip_forward"],
            capture_output=True,
            text=True,
            timeout=20,
        )
        return out.stdout.strip() != "0"
