"""Fleet figures: vehicles as hosts in network namespaces (root), and the Ray engines.

    .venv/bin/python benchmarks/fleets.py     # every part (as root: three make namespaces)
    .venv/bin/python benchmarks/fleets.py --parts bytes --sizes 2,4,8,16
    .venv/bin/python benchmarks/fleets.py --parts engines           # no root needed

Parts:

* ``bytes``: ``uavfleet demo --isolate netns --topology chain`` (two relays, greedy baseline,
  time scale 20) on an empty 20x20 field for each fleet size; the bytes on the vehicles' links and
  on the relay-to-relay link, as the relays' interfaces counted them (TCP, Zenoh and our messages:
  everything on those links is the mesh), per covered cell and per vehicle.
* ``latency``: publish-to-merged latency of one-cell deltas (``benchmarks/mesh.py``'s child
  stamps merges) from one namespace to another across 0 relays (a direct veth, peer to peer),
  1 relay (a ``uavfleet mesh`` router) and 2 relays in a chain.
* ``heal``: two vehicles behind the two-relay chain visit their own halves while ``r0-r1`` is down
  for ``--cut-s``; then the link comes up and we time until each copy holds the union.
* ``engines``: eval (matlab-12x12, greedy and random) and training (the ``fast`` preset) with the
  default engine and with Ray (a local instance of 2 CPUs) in the same run.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))  # benchmarks/mesh.py's parts

from mesh import merge_latencies_us  # noqa: E402

from uavfleet.demo.netns import RELAY_PORT, Network, Topology  # noqa: E402

PY = sys.executable
MESH_PY = str(ROOT / "benchmarks" / "mesh.py")
PUB = "--pub"


# ------------------------------------------------------------------------------ bytes


def field(path: Path, size: int) -> Path:
    area = {
        "version": 1, "name": f"field-{size}", "cell_size_m": 4, "rows": size, "cols": size,
        "origin": {"lat_deg": -35.3621, "lon_deg": 149.1642}, "heading_deg": 0,
        "base": [size - 1, 0], "obstacles": ["." * size] * size,
    }  # fmt: skip
    path.write_text(json.dumps(area))
    return path


def _wire(link: dict[str, Any], counters: dict[str, Any]) -> int:
    """Bytes both ways on ``link``, as its relay end counted them."""
    row = counters[link["a"]][link["dev_a"]]
    return int(row["rx_bytes"] + row["tx_bytes"])


def bytes_part(sizes: list[int]) -> None:
    from uavfleet.demo.config import DemoConfig
    from uavfleet.demo.mission import run_demo

    print("## mesh bytes, demo --isolate netns --topology chain, empty 20x20 field, greedy")
    print(
        "| vehicles | mission wall s | vehicle links kB | relay link kB | B per cell "
        "| kB per vehicle |"
    )
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        area = field(Path(tmp) / "f.json", 20)
        for n in sizes:
            cfg = DemoConfig(
                uavs=n, area=area, policy="baseline:greedy", time_scale=20.0,
                out=Path(tmp) / f"out{n}", timeout_s=400, progress=False, isolate="netns",
            )  # fmt: skip
            s = run_demo(cfg)
            net, c = s["network"], s["network"]["counters"]
            links = {x["name"]: x for x in net["links"]}

            veh = sum(_wire(links[f"v{i}"], c) for i in range(n))
            trunk = _wire(links["r0-r1"], c)
            cells = int(s["free_cells"])
            print(
                f"| {n} | {s['wall_time_s']:.1f} | {veh / 1e3:.0f} | {trunk / 1e3:.0f} | "
                f"{veh / cells:.0f} | {veh / n / 1e3:.1f} |  (coverage {s['coverage']:.3f})",
                flush=True,
            )


# ------------------------------------------------------------------------------ latency


def _spawn(net: Network, ns: str, *argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        net.exec_argv(ns, [PY, *argv]), cwd=ROOT, text=True,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE,
    )  # fmt: skip


def _line(proc: subprocess.Popen[str], prefix: str) -> str:
    assert proc.stdout is not None
    while True:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError(f"child exited before {prefix!r}")
        if line.startswith(prefix):
            return line


def _relay(net: Network, j: int, tmp: str) -> subprocess.Popen[str]:
    key = Path(tmp) / "mission.key"
    key.write_text(bytes(range(32)).hex())  # benchmarks/mesh.py's KEY: the relays sign too
    argv = ["-m", "uavfleet", "mesh", "--mission", "bench", "--listen",
            f"tcp/0.0.0.0:{RELAY_PORT}", "--store", f"{tmp}/relay{j}", "--lease-s", "2",
            "--key-file", str(key)]  # fmt: skip
    up = net.relay_uplinks(j)
    proc = _spawn(net, net.relays[j], *argv, *(["--connect", *up] if up else []))
    _line(proc, "mesh daemon ready")
    return proc


def publisher(endpoint: str, mode: str, messages: int) -> None:
    """In a namespace: vehicle 0 publishes one-cell deltas; prints the send stamps."""
    import asyncio

    from mesh import KEY, MISSION, publish_cells

    from uavfleet.fusion.config import MeshConfig

    kw = {"connect": [endpoint]}
    cfg = MeshConfig(MISSION, 0, 2, (64, 64), key=KEY, mode=mode, **kw)  # type: ignore[arg-type]
    print(json.dumps(asyncio.run(publish_cells(cfg, messages))), flush=True)


@contextmanager
def namespaces(topology: str, prefix: str) -> Iterator[tuple[Network, list[Any], str]]:
    """Two vehicle hosts in ``topology``, a list for the processes started in them and a
    scratch folder; on exit the processes are stopped and the namespaces deleted."""
    net = Network(Topology.named(topology, 2), 2, prefix=prefix)
    procs: list[subprocess.Popen[str]] = []
    tmp = tempfile.mkdtemp()
    try:
        net.create()
        yield net, procs, tmp
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=10)
        net.remove()
        shutil.rmtree(tmp, ignore_errors=True)


def latency_part(messages: int) -> None:
    print(f"## publish-to-merged latency across namespaces, {messages} one-cell deltas, 2 ms apart")
    print("| path | median | p99 | max |")
    print("|---|---|---|---|")
    cases = [("0 relays (direct veth, peer to peer)", "star", 0),
             ("1 relay (client - router - client)", "star", 1),
             ("2 relays (client - router - router - client)", "chain", 2)]  # fmt: skip
    for label, topo, relays in cases:
        with namespaces(topo, f"ufb{relays}") as (net, procs, tmp):
            if relays == 0:
                # the subscriber listens on its link; the publisher sits in r0 (no router)
                link = net.link("v0")
                ep = f"tcp/{link.addr(link.b)}:{RELAY_PORT}"
                sub = _spawn(net, net.vehicles[0], MESH_PY, "--child", ep, "listen")
                procs.append(sub)
                _line(sub, "ready")
                pub = _spawn(net, net.relays[0], __file__, PUB, ep, "peer", str(messages))
            else:
                procs += [_relay(net, j, tmp) for j in range(net.topology.relays)]
                sub_ep, pub_ep = net.vehicle_uplink(1), net.vehicle_uplink(0)
                sub = _spawn(net, net.vehicles[1], MESH_PY, "--child", sub_ep, "connect")
                procs.append(sub)
                _line(sub, "ready")
                pub = _spawn(net, net.vehicles[0], __file__, PUB, pub_ep, "client", str(messages))
            procs.append(pub)
            sent = json.loads(_line(pub, "["))
            _say(sub, "")
            stamps = json.loads(_line(sub, "["))
        lat = merge_latencies_us(stamps, sent)
        if isinstance(lat, int):
            print(f"| {label} | only {lat} of {messages} merged | | |")
            continue
        lat = lat / 1000
        p99 = np.percentile(lat, 99)
        print(f"| {label} | {np.median(lat):.2f} ms | {p99:.2f} ms | {lat.max():.1f} ms |")


# ------------------------------------------------------------------------------ heal

WALK = "--walk"


def walker(endpoint: str, vid: int) -> None:
    """In a namespace: vehicle ``vid`` of 2 on a 20x20 map; on "go" visits 30 cells of its own
    half (10 Hz), prints "done N"; stamps every change of its explored count; on "quit" prints
    the stamps."""
    import asyncio

    from uavfleet.fusion.config import MeshConfig
    from uavfleet.fusion.mesh import Mesh

    async def go() -> None:
        from mesh import KEY, MISSION

        cfg = MeshConfig(
            MISSION, vid, 2, (20, 20), connect=[endpoint], mode="client", lease_s=2, key=KEY
        )
        stamps: list[tuple[int, int]] = []
        rng = np.random.default_rng(vid)
        async with Mesh.open(cfg) as mesh:
            mesh.on_map_changed(
                lambda: stamps.append((time.perf_counter_ns(), int(mesh.fusion.explored.sum())))
            )
            async with asyncio.timeout(30):
                while 1 - vid not in mesh.members:  # noqa: ASYNC110
                    await asyncio.sleep(0.01)
            print("ready", flush=True)
            await asyncio.to_thread(sys.stdin.readline)
            for _ in range(30):
                mesh.record_visit((int(rng.integers(20)), 10 * vid + int(rng.integers(10))))
                await asyncio.sleep(0.1)
            print(f"done {int(mesh.fusion.explored.sum())}", flush=True)
            await asyncio.to_thread(sys.stdin.readline)
        print(json.dumps(stamps), flush=True)

    asyncio.run(go())


def _say(proc: subprocess.Popen[str], text: str) -> None:
    assert proc.stdin is not None
    proc.stdin.write(text + "\n")
    proc.stdin.flush()


def heal_part(cut_s: float, heals: int) -> None:
    print(f"## convergence after r0-r1 heals (two vehicles behind the chain, {cut_s:g} s cut)")
    for h in range(heals):
        with namespaces("chain", "ufh") as (net, procs, tmp):
            procs += [_relay(net, j, tmp) for j in range(2)]
            walkers = [
                _spawn(net, net.vehicles[v], __file__, WALK, net.vehicle_uplink(v), str(v))
                for v in range(2)
            ]
            procs += walkers
            for w in walkers:
                _line(w, "ready")
            net.set_link("r0-r1", up=False)
            t_cut = time.monotonic()
            for w in walkers:
                _say(w, "go")
            union = sum(int(_line(w, "done").split()[1]) for w in walkers)
            time.sleep(max(0.0, cut_s - (time.monotonic() - t_cut)))
            t_heal = time.perf_counter_ns()
            net.set_link("r0-r1", up=True)
            time.sleep(20.0)
            for w in walkers:
                _say(w, "quit")
            stamps = [json.loads(_line(w, "[")) for w in walkers]
        done = [next((t for t, n in st if n >= union and t > t_heal), None) for st in stamps]
        if None in done:
            print(f"heal {h + 1}: not converged within 20 s of the link coming up")
            continue
        late = max(int(t) for t in done if t is not None)
        took = (late - t_heal) / 1e9
        before = [max((n for t, n in st if t < t_heal), default=0) for st in stamps]
        print(
            f"heal {h + 1}: merged from the far side during the cut: {before[0]} and {before[1]} "
            f"cells; both copies held all {union} {took:.2f} s after link up"
        )


# ------------------------------------------------------------------------------ engines


def engines_part(maps: int, train_steps: int) -> None:
    from uavfleet.evaluate.runner import EvalOptions, MethodSpec, evaluate
    from uavfleet.evaluate.suites import resolve_suite
    from uavfleet.ray_cluster import ray_session
    from uavfleet.train.config import build_config
    from uavfleet.train.pipeline import train
    from uavfleet.train.ray_rollout import train_on_ray

    _, scenarios = resolve_suite("matlab-12x12", maps)
    methods = [MethodSpec.for_baseline(n) for n in ("greedy", "random")]
    opts = EvalOptions(seeds=2, chunk_size=5)
    episodes = len(methods) * len(scenarios) * opts.seeds
    print(
        f"## engines on this machine ({episodes} eval episodes; {train_steps} training env steps)"
    )
    print("| run | wall s | throughput |")
    print("|---|---|---|")

    def timed(label: str, unit: str, work: float, fn) -> None:  # type: ignore[no-untyped-def]
        t0 = time.monotonic()
        fn()
        wall = time.monotonic() - t0
        print(f"| {label} | {wall:.1f} | {work / wall:.1f} {unit}/s |", flush=True)

    timed("eval, default engine, 2 worker processes", "episodes", episodes,
          lambda: evaluate(methods, scenarios, opts, workers=2))  # fmt: skip
    t0 = time.monotonic()
    with ray_session(None, 2):
        print(f"| local Ray start (2 CPUs) | {time.monotonic() - t0:.1f} | |", flush=True)
        timed("eval, Ray tasks (local, 2 CPUs)", "episodes", episodes,
              lambda: evaluate(methods, scenarios, opts, engine="ray"))  # fmt: skip
        cfg = build_config("fast", None, [], total_steps=train_steps, seed=0)
        with tempfile.TemporaryDirectory() as tmp:
            timed("train, Ray rollouts (2 actors)", "env steps", train_steps,
                  lambda: train_on_ray(cfg, f"{tmp}/ray", workers=2, export=False))  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        timed("train, default engine (one process)", "env steps", train_steps,
              lambda: train(cfg, f"{tmp}/local", export=False))  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--parts", default="bytes,latency,heal,engines")
    p.add_argument("--sizes", default="2,4,8,16")
    p.add_argument("--messages", type=int, default=1000)
    p.add_argument("--cut-s", type=float, default=10.0)
    p.add_argument("--heals", type=int, default=3)
    p.add_argument("--maps", type=int, default=20)
    p.add_argument("--train-steps", type=int, default=4096 * 4)
    args = p.parse_args()
    parts = args.parts.split(",")
    if "bytes" in parts:
        bytes_part([int(x) for x in args.sizes.split(",")])
    if "latency" in parts:
        latency_part(args.messages)
    if "heal" in parts:
        heal_part(args.cut_s, args.heals)
    if "engines" in parts:
        engines_part(args.maps, args.train_steps)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == PUB:
        publisher(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    elif len(sys.argv) > 1 and sys.argv[1] == WALK:
        walker(sys.argv[2], int(sys.argv[3]))
    else:
        main()
