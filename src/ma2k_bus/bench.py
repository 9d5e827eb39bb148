"""Benchmarks (commands, not timed tests): ``ma2k bench sequential`` and ``ma2k bench memory``.

Every figure they print is measured by the run that prints it.
"""

from __future__ import annotations

import resource
import time
from typing import Any

import numpy as np

from ma2k_bus.arm.model import load_arm
from ma2k_bus.planner import HEURISTICS, PlanOptions, plan, to_units
from ma2k_bus.arm.kinematics import Pose, ik_nearest
from ma2k_bus.search import SearchConfig, search
from ma2k_bus.world.collision import SampledMotionValidator, WristCentreModel
from ma2k_bus.world.geometry import Box, World
from ma2k_bus.world.scenario import SHIPPED, load_scenario

#: The seed's sequential counts (nodes generated, best heuristic C; thesis §6.4.3, §9.4).
SEED_SEQUENTIAL_C = {"one-wall": 540, "two-obstacles": 2160, "three-obstacles": 4717}


def _row(scenario: str, label: str, result: Any, **extra: Any) -> dict[str, Any]:
    s = result.stats
    return {"scenario": scenario, "heuristic": label, "status": result.status.value,
            "k1": result.config.k1, "k2": result.config.k2,
            "repeat_tolerance": result.config.tolerance,
            "nodes_generated": s.nodes_generated, "nodes_expanded": s.nodes_expanded,
            "path_length": s.path_length, "micro_steps": len(result.micro_steps),
            "penetration": s.penetration, "branching_factor": s.branching_factor,
            "cost": s.cost, "wall_time_s": s.wall_time_s, "nodes_per_second": s.nodes_per_second,
            "seed_nodes": SEED_SEQUENTIAL_C.get(scenario) if label == "C" else None, **extra}


def sequential(*, scenarios: tuple[str, ...] = SHIPPED, repeats: int = 3,
               tolerance_study: bool = True, max_nodes: int = 300_000) -> list[dict[str, Any]]:
    """Each scenario with heuristics A, B and C (best wall time of ``repeats`` runs), then
    the repeat-tolerance study on ``one-wall`` with heuristic C."""
    arm = load_arm()
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        for label, (k1, k2) in HEURISTICS.items():
            runs = [plan(sc, arm=arm, options=PlanOptions(k1=k1, k2=k2, max_nodes=max_nodes))
                    for _ in range(repeats)]
            best = min(runs, key=lambda r: r.stats.wall_time_s)
            rows.append(_row(name, label, best))
    if tolerance_study and "one-wall" in scenarios:
        sc = load_scenario("one-wall")
        k1, k2 = HEURISTICS["C"]
        for tol in range(sc.step - 1, -1, -1):
            r = plan(sc, arm=arm, options=PlanOptions(k1=k1, k2=k2, repeat_tolerance=tol,
                                                      max_nodes=max_nodes))
            rows.append(_row(sc.name, "C", r, study="repeat_tolerance"))
    return rows


def memory(*, nodes: int = 1_000_000) -> dict[str, Any]:
    """Peak resident memory per generated node on a search driven to ``nodes`` nodes: the
    one-wall start, and a goal sealed inside a hollow box so that it is unreachable.

    Run it in a fresh process (the CLI does): the peak is the process's, and the baseline
    is the peak before the search starts.
    """
    arm = load_arm()
    sc = load_scenario("one-wall")
    start_q = ik_nearest(arm, sc.start, arm.units_to_rad(np.array(arm.park_units))).q
    goal_q = ik_nearest(arm, sc.goal, start_q).q
    start_u, goal_u = to_units(arm, start_q), to_units(arm, goal_q)
    g = np.array([sc.goal.x, sc.goal.y, sc.goal.z])
    inner, wall = 60.0, 20.0
    shell = []
    for axis in range(3):
        for side in (-1, 1):
            lo = g - inner - wall
            hi = g + inner + wall
            if side < 0:
                hi = hi.copy()
                hi[axis] = g[axis] - inner
            else:
                lo = lo.copy()
                lo[axis] = g[axis] + inner
            shell.append(Box(name=f"shell{axis}{side:+d}", lo=tuple(lo), hi=tuple(hi)))
    world = World(boxes=tuple(shell) + sc.world.boxes, floor_clearance=sc.world.floor_clearance)
    states = WristCentreModel(arm, world)
    motions = SampledMotionValidator(states)
    config = SearchConfig(step=sc.step, k1=1.0, k2=100.0, max_nodes=nodes)
    baseline_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    result = search(start_u[:3], goal_u[:3], config=config, clearance=states.clearance,
                    motion_free=motions.free)
    wall = time.perf_counter() - t0
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    s = result.stats
    return {"status": result.status.value, "nodes_generated": s.nodes_generated,
            "nodes_stored": s.nodes_stored, "nodes_expanded": s.nodes_expanded,
            "baseline_rss_mib": baseline_kib / 1024, "peak_rss_mib": peak_kib / 1024,
            "bytes_per_generated_node": (peak_kib - baseline_kib) * 1024 / max(1, s.nodes_generated),
            "bytes_per_stored_node": (peak_kib - baseline_kib) * 1024 / max(1, s.nodes_stored),
            "wall_time_s": wall, "nodes_per_second": s.nodes_generated / wall if wall else None}


def format_sequential(rows: list[dict[str, Any]]) -> str:
    """The rows as a fixed-width table."""
    head = (f"{'scenario':16} {'h':1} {'tol':>3} {'status':10} {'T':>8} {'exp':>7} {'L':>4} "
            f"{'steps':>5} {'P':>7} {'B':>7} {'cost':>6} {'time ms':>8} {'nodes/s':>8} {'seed T':>6}")
    lines = [head, "-" * len(head)]
    for r in rows:
        p = f"{r['penetration']:.4f}" if r["penetration"] is not None else "-"
        b = f"{r['branching_factor']:.4f}" if r["branching_factor"] is not None else "-"
        nps = f"{r['nodes_per_second']:.0f}" if r["nodes_per_second"] else "-"
        seed = str(r["seed_nodes"]) if r["seed_nodes"] else "-"
        lines.append(f"{r['scenario']:16} {r['heuristic']:1} {r['repeat_tolerance']:>3} "
                     f"{r['status']:10} {r['nodes_generated']:>8} {r['nodes_expanded']:>7} "
                     f"{r['path_length']:>4} {r['micro_steps']:>5} {p:>7} {b:>7} {r['cost']:>6.0f} "
                     f"{r['wall_time_s'] * 1000:>8.1f} {nps:>8} {seed:>6}")
    return "\n".join(lines)
