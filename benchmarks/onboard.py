"""Onboard agent figures: decision time, and the demo's mission time against the simulator.

    .venv/bin/python benchmarks/onboard.py                 # both parts
    .venv/bin/python benchmarks/onboard.py --skip-demo     # decision time only

1. Decision time on one core (``torch.set_num_threads(1)``): one decision is what the agent does
   per cell: merge a teammate's map into the fused map, build the observation (padded to the
   policy grid), mask, run the policy, pass the planner fallback. Median and p99 for 20x20 and
   64x64, and the policy's forward pass alone. The 20x20 policy is the shipped one when
   ``policies/paper-20x20`` exists; 64x64 (and 20x20 without a shipped policy) is an untrained
   network of the paper's shape exported to TorchScript (same cost as a trained one). The
   size-agnostic field network (``arch = "field"``) gets a row at each size too: the shipped
   ``policies/coverage`` when it exists (one file for both sizes, fed unpadded), else an
   untrained one of the same shape.
2. The demo (mock vehicles, daemons and agents as processes) on a map against the simulator's
   makespan for the same scenario and policy.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402


def random_policy(directory: Path, grid: tuple[int, int], arch: str = "conv") -> Path:
    from uavfleet.train.export import export_untrained_policy

    sizes = {"arch": "field", "hidden": (128, 128)} if arch == "field" else {}
    return export_untrained_policy(
        directory, grid, command="benchmarks/onboard.py: untrained actor", **sizes
    )


def decision_times(policy_dir: Path, grid: tuple[int, int], n: int, rng: np.random.Generator):
    from uavfleet.baselines.fallback import FrontierFallback
    from uavfleet.core import FusionMap, generate_scenario
    from uavfleet.onboard.area_grid import make_grid
    from uavfleet.onboard.decide import Decider
    from uavfleet.onboard.runtime import PolicyRuntime

    runtime = PolicyRuntime.load(policy_dir, num_threads=1)
    scn = generate_scenario(rng, grid[0], grid[1], 0.1, 3, starts="base")
    area = make_grid(scn.obstacles, scn.base, None if runtime.size_agnostic else runtime.grid_shape)
    decider = Decider(area, runtime, FrontierFallback(5), 3)
    decider.reset(scn.starts)
    own = FusionMap.empty(scn.shape, 3)
    peer = FusionMap.empty(scn.shape, 3)
    free = np.argwhere(~scn.obstacles)
    total, policy_only, total_cpu, fell_back = [], [], [], []
    obs1 = decider.observation(own, scn.starts[0], scn.starts[1:], 0)[None]
    mask1 = np.ones((1, 5), bool)
    for k in range(n + 50):
        # A teammate's map grows by a cell per decision, as in flight.
        r, c = free[rng.integers(len(free))]
        peer.visit(1, (int(r), int(c)))
        cell = tuple(int(x) for x in free[k % len(free)])
        c0, t0 = time.thread_time(), time.perf_counter()
        own.merge(peer)
        decision = decider.decide(own, cell, [scn.starts[1], scn.starts[2]], {scn.starts[1]})
        t1, c1 = time.perf_counter(), time.thread_time()
        runtime.act(obs1, mask1)
        t2 = time.perf_counter()
        if k >= 50:  # warm-up
            total.append((t1 - t0) * 1e3)
            policy_only.append((t2 - t1) * 1e3)
            total_cpu.append((c1 - c0) * 1e3)
            fell_back.append(decision.fallback)
    return np.array(total), np.array(policy_only), np.array(total_cpu), np.array(fell_back)


def part_decisions(n: int, policy20: Path | None) -> None:
    rng = np.random.default_rng(0)
    shipped = policy20 or REPO / "policies" / "paper-20x20"
    coverage = REPO / "policies" / "coverage"
    print(f"decision time, one thread, {n} decisions each (ms; wall clock, and this thread's CPU")
    print(
        f"time, which leaves out waiting for a core on a shared box; load {os.getloadavg()[0]:.1f})"
    )
    print(
        f"{'grid':>6} {'policy':<26} {'median':>7} {'p99':>7} {'cpu med':>8} {'cpu p99':>8}"
        f" {'policy med':>10} {'p99':>7}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for grid, arch in (
            ((20, 20), "conv"),
            ((20, 20), "field"),
            ((64, 64), "conv"),
            ((64, 64), "field"),
        ):
            if arch == "conv" and grid == (20, 20) and (shipped / "policy.pt").exists():
                pdir, label = shipped, f"trained {shipped.name}"
            elif arch == "field" and (coverage / "policy.pt").exists():
                pdir, label = coverage, f"trained {coverage.name} (field)"
            else:
                pdir = random_policy(Path(tmp) / f"random-{arch}-{grid[0]}", grid, arch)
                label = f"untrained {arch}"
            total, pol, cpu, fell_back = decision_times(pdir, grid, n, rng)
            print(
                f"{grid[0]}x{grid[1]:<3} {label:<26} {np.median(total):7.3f} "
                f"{np.percentile(total, 99):7.3f} {np.median(cpu):8.3f} "
                f"{np.percentile(cpu, 99):8.3f} {np.median(pol):10.3f} "
                f"{np.percentile(pol, 99):7.3f}"
            )
            # The synthetic decisions jump to explored cells, so the planner fallback (a BFS
            # per decision) runs far more often than in flight: time the two paths apart.
            for name, part in (("policy", total[~fell_back]), ("fallback", total[fell_back])):
                if len(part):
                    print(
                        f"{'':6} {name + ' decisions':<26} {np.median(part):7.3f} "
                        f"{np.percentile(part, 99):7.3f}   ({len(part)} of {len(total)})"
                    )


def part_demo(area: Path, policy: str, time_scale: float) -> None:
    from tests.e2e.sim_side import simulate
    from uavfleet.demo.config import DemoConfig
    from uavfleet.demo.mission import run_demo
    from uavfleet.geo import load_area

    a = load_area(area)
    scenario = a.to_scenario(num_agents=3)
    sim_metrics = simulate(scenario, policy)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        flown = run_demo(
            DemoConfig(
                uavs=3,
                area=area,
                policy=policy,
                time_scale=time_scale,
                out=Path(tmp),
                progress=False,
            )
        )
        wall = time.monotonic() - t0
    cell_s = a.cell_size_m / 5.0  # the mock's cruise speed, 5 m/s
    print(
        f"\ndemo vs simulator on {a.name} ({a.rows}x{a.cols}, {a.free_cells} free cells, "
        f"3 UAVs), policy {policy}"
    )
    print(
        f"  simulator: coverage {sim_metrics['coverage']:.0%}, makespan "
        f"{sim_metrics['makespan']} steps (lower bound {sim_metrics['lower_bound']}), "
        f"{sim_metrics['steps']} steps with the return; at {cell_s:g} s a cell: "
        f"{(sim_metrics['makespan'] or 0) * cell_s:g} s to cover"
    )
    print(
        f"  demo:      coverage {flown['coverage']:.0%} after {flown['coverage_time_s']} s, "
        f"mission (take-off to last landing) {flown['mission_time_s']} s vehicle time, "
        f"{flown['wall_time_s']} s wall at time scale {time_scale:g} ({wall:.1f} s with start-up)"
    )
    print(
        f"  cells per vehicle: simulator {sim_metrics['cells_per_agent']}, "
        f"demo {flown['cells_per_vehicle']}; overlap sim {sim_metrics['overlap']:.2f}, "
        f"demo {flown['overlap']:.2f}; fallback decisions sim {sim_metrics['fallback_decisions']},"
        f" demo {flown['fallback_decisions']}"
    )


def main() -> None:
    import torch

    torch.set_num_threads(1)
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--decisions", type=int, default=2000)
    parser.add_argument("--skip-demo", action="store_true")
    parser.add_argument("--area", type=Path, default=REPO / "examples/areas/demo-field.json")
    parser.add_argument("--policy", default=None)
    parser.add_argument("--time-scale", type=float, default=10.0)
    args = parser.parse_args()
    folder = Path(args.policy) if args.policy and Path(args.policy).is_dir() else None
    part_decisions(args.decisions, folder)
    if not args.skip_demo:
        shipped = REPO / "policies" / "paper-20x20"
        policy = args.policy or (
            str(shipped) if (shipped / "policy.pt").exists() else "baseline:greedy"
        )
        part_demo(args.area, policy, args.time_scale)


if __name__ == "__main__":
    main()
