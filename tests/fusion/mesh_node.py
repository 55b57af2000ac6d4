"""A mesh vehicle in its own process, driven line by line on stdin (for the loopback tests).

Commands: ``visit R C [R C ...]``, ``claim R C [PRIORITY]`` (answers ``claimed 0|1``),
``dump PATH`` (writes the fused map, answers ``dumped N``), ``info`` (answers ``info {json}``),
``quit``. It prints ``ready NODE`` once the mesh is open, and exits by itself after
``--max-runtime-s`` so a broken test cannot leave it behind.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path

from uavfleet.fusion.config import MeshConfig
from uavfleet.fusion.mesh import Mesh


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--mission", required=True)
    p.add_argument("--vid", type=int, required=True)
    p.add_argument("--agents", type=int, default=3)
    p.add_argument("--rows", type=int, default=6)
    p.add_argument("--cols", type=int, default=9)
    p.add_argument("--listen", nargs="*", default=[])
    p.add_argument("--connect", nargs="*", default=[])
    p.add_argument("--key-hex", default=None)
    p.add_argument("--mode", default="peer")
    p.add_argument("--lease-s", type=float, default=2.0)
    p.add_argument("--snapshot-period-s", type=float, default=2.0)
    p.add_argument("--max-runtime-s", type=float, default=60.0)
    return p.parse_args(argv)


async def _main(args: argparse.Namespace) -> None:
    config = MeshConfig(
        mission=args.mission,
        vehicle_id=args.vid,
        num_agents=args.agents,
        shape=(args.rows, args.cols),
        listen=args.listen,
        connect=args.connect,
        key=bytes.fromhex(args.key_hex) if args.key_hex else None,
        lease_s=args.lease_s,
        mode=args.mode,
        snapshot_period_s=args.snapshot_period_s,
    )
    async with Mesh.open(config) as mesh:
        print(f"ready {mesh.node}", flush=True)
        async with asyncio.timeout(args.max_runtime_s):
            await _serve(mesh)


async def _serve(mesh: Mesh) -> None:
    while True:
        line = await asyncio.to_thread(sys.stdin.readline)
        if not line:
            return
        cmd, *rest = line.split() or [""]
        if cmd == "visit":
            nums = [int(x) for x in rest]
            mesh.record_visits(list(zip(nums[0::2], nums[1::2], strict=True)))
            print("visited", flush=True)
        elif cmd == "claim":
            won = mesh.claim((int(rest[0]), int(rest[1])), priority=int(rest[2]) if rest[2:] else 0)
            print(f"claimed {int(won)}", flush=True)
        elif cmd == "dump":
            await asyncio.to_thread(Path(rest[0]).write_bytes, mesh.fusion.encode())
            print(f"dumped {int(mesh.fusion.explored.sum())}", flush=True)
        elif cmd == "info":
            print(f"info {json.dumps(mesh.info())}", flush=True)
        elif cmd == "quit":
            return


def main(argv: list[str] | None = None) -> None:
    asyncio.run(_main(_parse(argv)))


if __name__ == "__main__":
    main()
