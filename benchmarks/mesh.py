"""Mesh figures: message sizes, publish-to-merged latency between two processes, and the time to
converge after a partition heals.

    .venv/bin/python benchmarks/mesh.py [--messages 2000] [--partition-s 10] [--heals 3]

Latency: this process publishes one-cell deltas (vehicle 0); a child process (vehicle 1) stamps
``time.perf_counter_ns()`` (CLOCK_MONOTONIC, shared by all processes on Linux) the moment each
delta has been merged into its map. Once directly peer to peer, once through a router daemon.
Partition: A and C (in this process) reach each other only through a router daemon R (a child
process, ``uavfleet mesh``); R is killed, A and C go on visiting for ``--partition-s``, R is
restarted on the same port, and we time until both copies are equal.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uavfleet.core.fusion import FusionMap  # noqa: E402
from uavfleet.core.ports import free_port  # noqa: E402
from uavfleet.fusion import codec  # noqa: E402
from uavfleet.fusion.codec import Delta, delta_cells  # noqa: E402
from uavfleet.fusion.config import MeshConfig  # noqa: E402
from uavfleet.fusion.mesh import Mesh  # noqa: E402

KEY = bytes(range(32))
MISSION = "bench"


def ep(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


# ------------------------------------------------------------------------------------- sizes


def covered_map(shape: tuple[int, int], agents: int, fraction: float, seed: int) -> FusionMap:
    """A map as a sweep leaves it: random walks until ``fraction`` of the cells are explored."""
    rng = np.random.default_rng(seed)
    fmap = FusionMap.empty(shape, agents)
    pos = [(int(rng.integers(shape[0])), int(rng.integers(shape[1]))) for _ in range(agents)]
    moves = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)])
    while fmap.explored.mean() < fraction:
        for a in range(agents):
            d = moves[rng.integers(4)]
            pos[a] = (
                int(np.clip(pos[a][0] + d[0], 0, shape[0] - 1)),
                int(np.clip(pos[a][1] + d[1], 0, shape[1] - 1)),
            )
            fmap.visit(a, pos[a])
    return fmap


def sizes() -> None:
    print("## message sizes (bytes, signed with the 16-byte MAC, mission 'bench')")
    one = len(codec.encode(MISSION, 1, 1, Delta((64, 64), 4, delta_cells([(3, 4, 1)])), KEY))
    ten = len(
        codec.encode(
            MISSION, 1, 1, Delta((64, 64), 4, delta_cells([(i, 4, 1) for i in range(10)])), KEY
        )
    )
    per_cell = (ten - one) / 9
    print(f"delta, 1 visited cell: {one} B; 10 cells: {ten} B ({per_cell:.0f} B per extra cell)")
    print(
        f"unsigned envelope overhead: {len(codec.encode(MISSION, 1, 1, codec.Claim(None))) - 8} B"
    )
    for shape in ((20, 20), (64, 64)):
        for frac in (0.0, 0.5, 1.0):
            fmap = covered_map(shape, 4, frac, seed=1)
            n = len(codec.encode(MISSION, 0xFFFF, 1, fmap, KEY))
            print(f"snapshot {shape[0]}x{shape[1]}, 4 agents, {frac:.0%} explored: {n} B")


# ------------------------------------------------------------------------------------- latency

CHILD = "--child"


async def child(where: str, role: str) -> None:
    """Vehicle 1: stamp every map change with its explored count; print them as JSON.
    ``where``: a loopback port, or a whole endpoint (benchmarks/fleets.py, in namespaces)."""
    endpoint = where if "/" in where else ep(int(where))
    if role == "listen":
        cfg = MeshConfig(MISSION, 1, 2, (64, 64), listen=[endpoint], key=KEY)
    else:
        cfg = MeshConfig(MISSION, 1, 2, (64, 64), connect=[endpoint], key=KEY, mode="client")
    stamps: list[tuple[int, int]] = []
    async with Mesh.open(cfg) as mesh:
        mesh.on_map_changed(
            lambda: stamps.append((time.perf_counter_ns(), int(mesh.fusion.explored.sum())))
        )
        print("ready", flush=True)
        await asyncio.to_thread(sys.stdin.readline)
    print(json.dumps(stamps), flush=True)


async def spawn(*argv: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, *argv, cwd=ROOT,
        stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
    )  # fmt: skip


async def expect(proc: asyncio.subprocess.Process, prefix: str, timeout_s: float = 20) -> str:
    assert proc.stdout is not None
    async with asyncio.timeout(timeout_s):
        while True:
            line = (await proc.stdout.readline()).decode()
            if not line:
                raise RuntimeError(f"child exited before {prefix!r}")
            if line.startswith(prefix):
                return line


async def daemon(port: int, store: Path) -> asyncio.subprocess.Process:
    """``uavfleet mesh`` with the benchmark's mission key; returns once it is serving."""
    key_file = store / "mission.key"
    key_file.write_text(KEY.hex())
    proc = await spawn(
        "-m", "uavfleet", "mesh", "--mission", MISSION, "--listen", ep(port),
        "--store", str(store), "--key-file", str(key_file), "--lease-s", "2",
        "--persist-period-s", "0.5", "--snapshot-period-s", "60",
    )  # fmt: skip
    await expect(proc, "mesh daemon ready")
    return proc


async def publish_cells(cfg: MeshConfig, messages: int) -> list[int]:
    """As vehicle 0, once vehicle 1 is a member: ``messages`` one-cell deltas 2 ms apart (cell
    i is the (i + 1)-th distinct cell); their send stamps."""
    sent: list[int] = []
    async with Mesh.open(cfg) as mesh:
        async with asyncio.timeout(30):
            while 1 not in mesh.members:  # noqa: ASYNC110
                await asyncio.sleep(0.01)
        await asyncio.sleep(0.3)
        for i in range(messages):
            sent.append(time.perf_counter_ns())
            mesh.record_visit((i // 64 % 64, i % 64))
            await asyncio.sleep(0.002)  # one message at a time: latency, not throughput
        await asyncio.sleep(0.3)
    return sent


def merge_latencies_us(stamps: list[tuple[int, int]], sent: list[int]) -> np.ndarray | int:
    """Per message, send to merge in us (message i is merged when the child's explored count
    reaches i + 1); or how many cells were merged, when not all were."""
    times = np.array([t for t, _ in stamps], dtype=np.int64)
    counts = np.array([n for _, n in stamps], dtype=np.int64)
    idx = np.searchsorted(counts, np.arange(1, len(sent) + 1))
    if len(stamps) == 0 or idx[-1] >= len(stamps):
        return int(counts.max(initial=0))
    return (times[idx] - np.array(sent, dtype=np.int64)) / 1000


async def latency(messages: int, via_router: bool) -> None:
    port = free_port()
    router = None
    with tempfile.TemporaryDirectory() as tmp:
        if via_router:
            router = await daemon(port, Path(tmp))
        proc = await spawn(__file__, CHILD, str(port), "connect" if via_router else "listen")
        await expect(proc, "ready")
        mode = "client" if via_router else "peer"
        cfg = MeshConfig(MISSION, 0, 2, (64, 64), connect=[ep(port)], key=KEY, mode=mode)
        sent = await publish_cells(cfg, messages)
        assert proc.stdin is not None
        proc.stdin.write(b"\n")
        await proc.stdin.drain()
        stamps = json.loads(await expect(proc, "["))
        await proc.wait()
        if router is not None:
            router.terminate()
            await router.wait()
    # Message i is the (i + 1)-th distinct cell: merged when the explored count reaches i + 1.
    label = "via a router daemon (client - router - client)" if via_router else "peer to peer"
    lat_us = merge_latencies_us(stamps, sent)
    if isinstance(lat_us, int):
        print(f"latency {label}: only {lat_us} of {messages} cells merged")
        return
    print(
        f"publish-to-merged latency {label}, {messages} one-cell deltas: median "
        f"{np.median(lat_us):.0f} us, p99 {np.percentile(lat_us, 99):.0f} us, "
        f"max {lat_us.max():.0f} us"
    )


async def partition(partition_s: float, heals: int) -> None:
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp)
        router = await daemon(port, store)

        def cfg(vid: int) -> MeshConfig:
            return MeshConfig(
                MISSION, vid, 2, (20, 20), connect=[ep(port)], key=KEY, lease_s=2,
                mode="client", snapshot_period_s=60,
            )  # fmt: skip

        async with Mesh.open(cfg(0)) as a, Mesh.open(cfg(1)) as c:
            rng = np.random.default_rng(0)
            for h in range(heals):
                router.kill()
                await router.wait()
                t_end = time.monotonic() + partition_s
                while time.monotonic() < t_end:
                    a.record_visit((int(rng.integers(20)), int(rng.integers(10))))
                    c.record_visit((int(rng.integers(20)), 10 + int(rng.integers(10))))
                    await asyncio.sleep(0.1)
                assert not a.fusion.same_as(c.fusion) and not a.members
                t_spawn = time.monotonic()
                restart = asyncio.create_task(daemon(port, store))
                async with asyncio.timeout(20):
                    while not (1 in a.members and 0 in c.members):  # noqa: ASYNC110
                        await asyncio.sleep(0.0005)
                    t_link = time.monotonic()
                    while not a.fusion.same_as(c.fusion):  # noqa: ASYNC110
                        await asyncio.sleep(0.0005)
                    t_conv = time.monotonic()
                router = await restart
                print(
                    f"partition {h + 1} ({partition_s:.0f} s): converged "
                    f"{(t_conv - t_link) * 1000:.1f} ms after the link was back (both saw "
                    f"the other's token again {(t_link - t_spawn) * 1000:.0f} ms after the "
                    f"router restart began)"
                )
        router.terminate()
        await router.wait()


async def main(args: argparse.Namespace) -> None:
    sizes()
    print("## latency")
    await latency(args.messages, via_router=False)
    await latency(args.messages, via_router=True)
    print("## partition healing")
    await partition(args.partition_s, args.heals)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == CHILD:
        asyncio.run(child(sys.argv[2], sys.argv[3]))
    else:
        p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
        p.add_argument("--messages", type=int, default=2000)
        p.add_argument("--partition-s", type=float, default=10.0)
        p.add_argument("--heals", type=int, default=3)
        asyncio.run(main(p.parse_args()))
