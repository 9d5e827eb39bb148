"""Benchmarks (commands, not timed tests): ``ma2k bench sequential`` and ``ma2k bench memory``.

Every figure they print is measured by the run that prints it.
"""

from __future__ import annotations

import math
import resource
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ma2k_bus.arm.model import load_arm
from ma2k_bus.planner import HEURISTICS, PlanOptions, plan, speedup, to_units
from ma2k_bus.arm.kinematics import ik_nearest
from ma2k_bus.search import SearchConfig, search
from ma2k_bus.search.astar import GUIDE_SPACING
from ma2k_bus.world.collision import WristCentreModel
from ma2k_bus.world.geometry import World, hollow_box
from ma2k_bus.world.scenario import SHIPPED, WHOLE_ARM_TASKS, load_scenario

#: The original thesis's sequential counts (nodes generated, best heuristic C).
THESIS_SEQUENTIAL_C = {"one-wall": 540, "two-obstacles": 2160, "three-obstacles": 4717}


def _row(scenario: str, label: str, result: Any, **extra: Any) -> dict[str, Any]:
    s = result.stats
    return {"scenario": scenario, "heuristic": label, "status": result.status.value,
            "k1": result.config.k1, "k2": result.config.k2,
            "repeat_tolerance": result.config.tolerance, "distance": result.config.distance,
            "nodes_generated": s.nodes_generated, "nodes_expanded": s.nodes_expanded,
            "path_length": s.path_length, "micro_steps": len(result.micro_steps),
            "penetration": s.penetration, "branching_factor": s.branching_factor,
            "cost": s.cost, "wall_time_s": s.wall_time_s, "nodes_per_second": s.nodes_per_second,
            "nodes_stored": s.nodes_stored,
            "thesis_nodes": THESIS_SEQUENTIAL_C.get(scenario) if label == "C" and "study" not in extra else None,
            **extra}


def sequential(*, scenarios: tuple[str, ...] = SHIPPED, repeats: int = 3,
               tolerance_study: bool = True, max_nodes: int = 300_000) -> list[dict[str, Any]]:
    """Each scenario with heuristics A, B and C (best wall time of ``repeats`` runs), then
    the repeat-tolerance study on ``one-wall`` with heuristic C."""
    arm = load_arm()
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        for label, (k1, k2) in HEURISTICS.items():
            opts = PlanOptions(k1=k1, k2=k2, max_nodes=max_nodes)
            runs = [plan(sc, arm=arm, options=opts) for _ in range(repeats)]
            best = min(runs, key=lambda r: r.stats.wall_time_s)
            search_s, _ = _search_time(sc, arm, opts, repeats)
            rows.append(_row(name, label, best, search_time_s=search_s,
                             search_nodes_per_second=best.stats.nodes_generated / search_s))
    if tolerance_study and "one-wall" in scenarios:
        sc = load_scenario("one-wall")
        k1, k2 = HEURISTICS["C"]
        for tol in range(sc.step - 1, -1, -1):
            r = plan(sc, arm=arm, options=PlanOptions(k1=k1, k2=k2, repeat_tolerance=tol,
                                                      max_nodes=max_nodes))
            rows.append(_row(sc.name, "C", r, study="repeat_tolerance"))
    return rows


#: the guide grid's spacings `ma2k bench guide` compares (units)
GUIDE_SPACINGS = (32, 40, 48, 56, 64)


def guide(*, scenarios: tuple[str, ...] = SHIPPED, spacings: tuple[int, ...] = GUIDE_SPACINGS,
          repeats: int = 5) -> list[dict[str, Any]]:
    """Each scenario's sequential plan (K1 = 1, K2 = 100) with the straight distance and with
    the guide grid at each spacing: nodes, micro-steps, the fastest whole plan of ``repeats``
    and the grid's own time and clearances (docs/SEARCH.md, "The guide grid")."""
    from ma2k_bus.planner import Task, prepare
    from ma2k_bus.search import Tree
    arm = load_arm()
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        for distance, spacing in [("straight", None)] + [("grid", s) for s in spacings]:
            opts = PlanOptions(k1=1.0, k2=100.0, distance=distance, guide_spacing=spacing)
            best = min((plan(sc, arm=arm, options=opts) for _ in range(repeats)),
                       key=lambda r: r.stats.wall_time_s)
            task = prepare(sc, arm=arm, options=opts)
            assert isinstance(task, Task)
            grid_s, calls = float("inf"), 0
            if distance == "grid":
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    tree = Tree(task.start_units[:3], task.goal_units[:3], task.config, task.states)
                    grid_s = min(grid_s, time.perf_counter() - t0)
                    calls = tree.guide_info()["clearances"]  # type: ignore[index]
            rows.append({"scenario": name, "default": distance == sc.distance and spacing in (None, GUIDE_SPACING),
                         "distance": distance, "guide_spacing": spacing, "status": best.status.value,
                         "nodes_generated": best.stats.nodes_generated, "micro_steps": len(best.micro_steps),
                         "wall_time_s": best.stats.wall_time_s,
                         "grid_s": None if distance == "straight" else grid_s,
                         "grid_clearances": None if distance == "straight" else calls})
    return rows


def format_guide(rows: list[dict[str, Any]]) -> str:
    lines = [f"{'scenario':16} {'distance':9} {'spacing':>7} {'status':10} {'T':>7} {'steps':>5} "
             f"{'plan ms':>8} {'grid ms':>8} {'grid clearances':>15}"]
    for r in rows:
        lines.append(f"{r['scenario']:16} {r['distance']:9} {r['guide_spacing'] or '–':>7} {r['status']:10} "
                     f"{r['nodes_generated']:>7} {r['micro_steps']:>5} {r['wall_time_s'] * 1000:>8.1f} "
                     f"{'–' if r['grid_s'] is None else format(r['grid_s'] * 1000, '.1f'):>8} "
                     f"{'–' if r['grid_clearances'] is None else r['grid_clearances']:>15}")
    return "\n".join(lines)


def _search_time(sc: Any, arm: Any, opts: PlanOptions, repeats: int) -> tuple[float, Any]:
    """The search alone (no kinematics, no micro-steps): fastest of ``repeats`` runs, and
    its result."""
    from ma2k_bus.planner import Task, prepare
    task = prepare(sc, arm=arm, options=opts)
    assert isinstance(task, Task)
    best, result = float("inf"), None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        result = search(task.start_units[:3], task.goal_units[:3], config=task.config, model=task.states)
        best = min(best, time.perf_counter() - t0)
    return best, result


def _peak_rss_kib() -> int:
    """This process's peak resident memory, KiB. Linux's VmHWM belongs to the process image
    (getrusage's ru_maxrss survives exec and would report the launching process's peak)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def memory(*, nodes: int = 1_000_000) -> dict[str, Any]:
    """Peak resident memory per generated node on a search driven to ``nodes`` nodes: the
    one-wall start, and a goal sealed inside a hollow box so that it is unreachable.

    Run it in a fresh process (the CLI does): the peak is the process's, and the baseline
    is the peak before the search starts, with the compiled kernel loaded.
    """
    arm = load_arm()
    sc = load_scenario("one-wall")
    start_q = ik_nearest(arm, sc.start, arm.units_to_rad(np.array(arm.park_units))).q
    goal_q = ik_nearest(arm, sc.goal, start_q).q
    start_u, goal_u = to_units(arm, start_q), to_units(arm, goal_q)
    shell = hollow_box("shell", [sc.goal.x, sc.goal.y, sc.goal.z], inner=60.0, thickness=20.0)
    world = World(boxes=shell + sc.world.boxes, floor_clearance=sc.world.floor_clearance)
    states = WristCentreModel(arm, world)
    config = SearchConfig(step=sc.step, k1=1.0, k2=100.0, max_nodes=nodes)
    # the compiled kernel is loaded first (a per-process cost, reported as the baseline):
    # the peak above the baseline is the search's data
    search(start_u[:3], goal_u[:3], config=SearchConfig(step=sc.step, max_nodes=100), model=states)
    baseline_kib = _peak_rss_kib()
    t0 = time.perf_counter()
    result = search(start_u[:3], goal_u[:3], config=config, model=states)
    wall = time.perf_counter() - t0
    peak_kib = _peak_rss_kib()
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
            f"{'steps':>5} {'P':>7} {'B':>7} {'cost':>6} {'time ms':>8} {'nodes/s':>8} {'thesis T':>8} "
            f"{'search ms':>9} {'search nodes/s':>14}")
    lines = [head, "-" * len(head)]
    for r in rows:
        p = f"{r['penetration']:.4f}" if r["penetration"] is not None else "-"
        b = f"{r['branching_factor']:.4f}" if r["branching_factor"] is not None else "-"
        nps = f"{r['nodes_per_second']:.0f}" if r["nodes_per_second"] else "-"
        thesis = str(r["thesis_nodes"]) if r["thesis_nodes"] else "-"
        lines.append(f"{r['scenario']:16} {r['heuristic']:1} {r['repeat_tolerance']:>3} "
                     f"{r['status']:10} {r['nodes_generated']:>8} {r['nodes_expanded']:>7} "
                     f"{r['path_length']:>4} {r['micro_steps']:>5} {p:>7} {b:>7} {r['cost']:>6.0f} "
                     f"{r['wall_time_s'] * 1000:>8.1f} {nps:>8} {thesis:>8} "
                     + (f"{r['search_time_s'] * 1000:>9.2f} {r['search_nodes_per_second']:>14.0f}"
                        if r.get("search_time_s") else ""))
    return "\n".join(lines)


def machine() -> str:
    """One line describing the machine and the software the figures come from."""
    import os
    import platform
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, numpy {np.__version__}")


def report(*, memory_row: dict[str, Any], rows: list[dict[str, Any]], command: str,
           distributed_rows: list[dict[str, Any]] | None = None,
           lag_rows: list[dict[str, Any]] | None = None,
           meeting_rows: list[dict[str, Any]] | None = None,
           pool_rows: list[dict[str, Any]] | None = None,
           controller_rows: list[dict[str, Any]] | None = None,
           bus_rows: list[dict[str, Any]] | None = None,
           kernel_costs: dict[str, Any] | None = None,
           wholearm_costs: dict[str, Any] | None = None,
           hosts_rows: list[dict[str, Any]] | None = None, hosts_problem: str | None = None,
           guide_rows: list[dict[str, Any]] | None = None,
           time_rows: list[dict[str, Any]] | None = None) -> str:
    """docs/BENCHMARKS.md: the tables, the machine, the command that made them."""
    main = [r for r in rows if "study" not in r]
    study = [r for r in rows if r.get("study") == "repeat_tolerance"]
    out = ["# Benchmarks", "",
           f"Generated by `{command}` on {time.strftime('%Y-%m-%d')}; do not edit by hand.", "",
           f"Machine: {machine()}.", "",
           "## Sequential search: scenarios × heuristics", "",
           "Heuristics A (K1 = 1, K2 = 1), B (1, 1.668), C (1, 100); step 7; repeat tolerance 6. "
           "T = nodes generated, L = path length (arcs), P = L/T, B = effective branching factor; "
           "time = the whole plan (kinematics, search, micro-steps), fastest of the runs. "
           "The original thesis's column is its sequential count with heuristic C; its geometry was lost "
           "(docs/ARM.md, docs/SCENARIOS.md), so it is a reference, not a bar.", "",
           "Search: the search alone (no kinematics, no micro-steps) and its nodes generated per second.", "",
           "Distance: the heuristic's distance to the goal, the scenario's own (straight: the original "
           "thesis's; grid: the guide grid's free route, docs/SEARCH.md).", "",
           "| scenario | h | distance | status | T | expanded | L | micro-steps | P | B | cost | time (ms) | nodes/s | thesis T | search (ms) | search nodes/s |",
           "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

    def fmt(v: Any, form: str) -> str:
        return "–" if v is None else format(v, form)
    for r in main:
        out.append(f"| {r['scenario']} | {r['heuristic']} | {r.get('distance', 'straight')} | {r['status']} | "
                   f"{r['nodes_generated']} | {r['nodes_expanded']} | {r['path_length']} | {r['micro_steps']} | "
                   f"{fmt(r['penetration'], '.4f')} | {fmt(r['branching_factor'], '.4f')} | "
                   f"{r['cost']:.0f} | {r['wall_time_s'] * 1000:.1f} | {fmt(r['nodes_per_second'], '.0f')} | "
                   f"{fmt(r['thesis_nodes'], 'd')} | {fmt(r.get('search_time_s', None) and r['search_time_s'] * 1000, '.2f')} | "
                   f"{fmt(r.get('search_nodes_per_second'), '.0f')} |")
    if guide_rows:
        out += ["", "## The heuristic's distance", "",
                "`ma2k bench guide`: each scenario's sequential plan (K1 = 1, K2 = 100) with the straight "
                "distance (the original thesis's) and with the guide grid at each spacing (units; "
                "docs/SEARCH.md, \"The guide grid\"): nodes generated, micro-steps, the whole plan "
                "(fastest of 5, the grid included) and the grid alone with its clearances. **Bold**: the "
                "scenario's own setting (the default spacing is 48).", "",
                "| scenario | distance | spacing | status | T | micro-steps | plan (ms) | grid (ms) | grid clearances |",
                "|---|---|---:|---|---:|---:|---:|---:|---:|"]
        for r in guide_rows:
            b = "**" if r["default"] else ""
            out.append(f"| {r['scenario']} | {b}{r['distance']}{b} | {fmt(r['guide_spacing'], 'd')} | {r['status']} | "
                       f"{b}{r['nodes_generated']}{b} | {r['micro_steps']} | {b}{r['wall_time_s'] * 1000:.1f}{b} | "
                       f"{fmt(r['grid_s'] and r['grid_s'] * 1000, '.1f')} | {fmt(r['grid_clearances'], 'd')} |")
    out += ["", "## Repeat tolerance (one-wall, heuristic C)", "",
            "A successor within this Chebyshev distance (units) of a stored node is a repeat of it. "
            "With exact equality (0) the variable triad's nodes almost never coincide and the search "
            "cannot close off a region.", "",
            "| tolerance | status | T | expanded | stored | L | time (ms) |", "|---:|---|---:|---:|---:|---:|---:|"]
    for r in study:
        out.append(f"| {r['repeat_tolerance']} | {r['status']} | {r['nodes_generated']} | "
                   f"{r['nodes_expanded']} | {r.get('nodes_stored', '–')} | {r['path_length']} | "
                   f"{r['wall_time_s'] * 1000:.1f} |")
    if distributed_rows:
        out += ["", "## Bidirectional search: in one process and as two processes over Zenoh", "",
                "The original thesis's parallel heuristics A (K3 = 1, K4 = 12.92), B (1, 100), C (100, 1), with "
                "K1 = 1, K2 = 100, K5 = 4, lag 1; meet: best (the default: the cheapest meeting of the rounds "
                "after the first) or first (the original thesis's termination, docs/DISTRIBUTED.md). L and "
                "micro-steps: the joined path's arcs and the plan's micro-steps (the sequential plan's: "
                "docs/BENCHMARKS.md's first table, heuristic C). Speedup = sequential T with heuristic C on the same "
                "scenario / max(nodes_x, nodes_y); the original thesis's column is its larger side's nodes. "
                "F_c, F_l: the computational and longitudinal parallelisation factors "
                "(docs/DISTRIBUTED.md). Time: request to micro-steps, searchers already running "
                "(warm); the sequential plan's time beside it. Lockstep runs give the same nodes "
                "in one process and over the bus; free-running ones vary from run to run. Wall speedup = "
                "the sequential plan's time / the plan's time.", "",
                "| scenario | h | meet | mode | placement | status | nodes_x | nodes_y | speedup | thesis | L | micro-steps | F_c | F_l | batches | time (ms) | sequential (ms) | wall speedup |",
                "|---|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in distributed_rows:
            if r.get("lag", 1) != 1 or r.get("k5", 4) != 4:
                continue  # the lag and K5 study below
            out.append(f"| {r['scenario']} | {r['heuristic']} | {r.get('meet', 'first')} | {r['mode']} | "
                       f"{r['placement']} | "
                       f"{r['status']} | {fmt(r['nodes_x'], 'd')} | {fmt(r['nodes_y'], 'd')} | "
                       f"{fmt(r['speedup'], '.2f')} | {fmt(r['thesis_nodes'], 'd')} | {r['path_length']} | "
                       f"{r.get('micro_steps', '–')} | "
                       f"{fmt(r['parallelisation_computational'], '.2f')} | "
                       f"{fmt(r['parallelisation_longitudinal'], '.2f')} | {fmt(r['messages'], 'd')} | "
                       f"{r['wall_time_s'] * 1000:.1f} | {r['sequential_ms']:.1f} | "
                       f"{fmt(r.get('wall_speedup'), '.2f')} |")
    if meeting_rows:
        out += ["", "## Where the trees meet", "",
                "In one process, lockstep, lag 1, K5 = 4: the joined path's arcs (L) and micro-steps "
                "with meeting first (the original thesis's termination) and best with the rounds searched "
                "on after the first meeting (in percent of the rounds before it), beside the sequential "
                "plan's (heuristic C: the same K1 = 1, K2 = 100); micro-steps of the plan (the joined "
                "route polished, docs/DISTRIBUTED.md) and unpolished (`--no-polish`), and the nodes the "
                "polish searched; the speedup is in nodes, the polish's not counted "
                "(`ma2k bench meeting`).", "",
                "| scenario | h | meet | rounds after (%) | status | L | sequential L | L ratio | micro-steps | unpolished | polish nodes | sequential micro-steps | micro-steps ratio | nodes_x | nodes_y | speedup |",
                "|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in meeting_rows:
            out.append(f"| {r['scenario']} | {r['heuristic']} | {r['meet']} | {fmt(r['meeting_rounds'], 'd')} | "
                       f"{r['status']} | {r['path_length']} | {r['sequential_path_length']} | "
                       f"{fmt(r['cost_ratio'], '.2f')} | {r['micro_steps']} | "
                       f"{fmt(r.get('micro_steps_unpolished'), 'd')} | {fmt(r.get('polish_nodes'), 'd')} | "
                       f"{r['sequential_micro_steps']} | {fmt(r.get('micro_steps_ratio'), '.2f')} | "
                       f"{fmt(r['nodes_x'], 'd')} | {fmt(r['nodes_y'], 'd')} | {fmt(r['speedup'], '.2f')} |")
    if pool_rows:
        out += ["", "## A pool of searchers", "",
                "Four searcher processes (warm, an embedded router) serve eight lockstep one-wall plans "
                "(defaults) from 1, 2 and 4 concurrent parents, each with its own bus session "
                "(`ma2k bench distributed --pool`): plans per second, and how many plans equal the "
                "in-process run of the same request.", "",
                "| searchers | parents | plans | solved | equal to the in-process run | time (s) | plans/s |",
                "|---:|---:|---:|---:|---:|---:|---:|"]
        for r in pool_rows:
            out.append(f"| {r['searchers']} | {r['parents']} | {r['plans']} | {r['solved']} | "
                       f"{r['equal_to_reference']} | {r['time_s']:.2f} | {fmt(r['plans_per_s'], '.2f')} |")
    if lag_rows:
        out += ["", "## The lag and K5 in lockstep", "",
                "In round r a side takes in the other side's batch of round r − D (`--lag D`), so it "
                "waits only when the other is more than D rounds behind; K5 is the number of "
                "expansions per round. Heuristic B (K3 = 1, K4 = 100), meeting best, two searcher "
                "processes on loopback through the router, warm; the sequential plan (heuristic C) "
                "beside it. Wall speedup = sequential time / time. Where X's time went, from its half "
                "path: its search (expansions and taking in batches), sending its batches (encode, "
                "tag, publish) and waiting for Y's.", "",
                "| scenario | K5 | lag | status | nodes_x | nodes_y | speedup | L | micro-steps | rounds | time (ms) | sequential (ms) | wall speedup | X search (ms) | X send (ms) | X wait (ms) |",
                "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in lag_rows:
            split = (r.get("time_split") or {}).get("X") or {}
            ms = lambda key: fmt(split[key] * 1000, ".1f") if key in split else "–"  # noqa: E731
            out.append(f"| {r['scenario']} | {r['k5']} | {r['lag']} | {r['status']} | {fmt(r['nodes_x'], 'd')} | "
                       f"{fmt(r['nodes_y'], 'd')} | {fmt(r['speedup'], '.2f')} | {r['path_length']} | "
                       f"{r['micro_steps']} | {fmt(r.get('rounds'), 'd')} | {r['wall_time_s'] * 1000:.1f} | "
                       f"{r['sequential_ms']:.1f} | {fmt(r.get('wall_speedup'), '.2f')} | {ms('search_s')} | "
                       f"{ms('send_s')} | {ms('wait_s')} |")
    if time_rows:
        out += ["", "## Where a distributed plan's time goes", "",
                "Every shipped scenario with the distributed plan's defaults (heuristic B: K3 = 1, K4 = 100; "
                "K5 = 4, lockstep, lag 4, meeting best), in one process and as two searcher processes on "
                "loopback through the router, warm, beside the sequential plan (K1 = 1, K2 = 100, the "
                "scenario's distance), fastest of the runs. The sequential plan's time is its search (its "
                "tree and guide grid included) and its finish (the shortcut route, the micro-steps and "
                "their exact check). Over the bus, from each side's half path: its search (its tree and "
                "guide grid, its rounds, taking in the other's batches), X's sending and waiting; the "
                "parent's finish of the joined route (shortcut, polish, micro-steps, check); the rest "
                "(request, dispatch, collecting the half paths). In one process the search (in the X "
                "column) is both searchers', one after the other. **Floor**: the slower side's search plus the finish, "
                "what the plan would take if the exchange cost nothing; in one process half the search "
                "(the slower side did at least half) plus the finish, what it would take with each "
                "searcher on a core of its own and a free exchange: a lower bound for any placement. "
                "Floor / sequential is the best wall-clock ratio this search could reach on this "
                "machine, against the targets of 0.7 and 1.5.", "",
                "| scenario | placement | time (ms) | sequential (ms) | seq. search (ms) | seq. finish (ms) | wall speedup | X search (ms) | Y search (ms) | X send (ms) | X wait (ms) | finish (ms) | rest (ms) | floor (ms) | floor / sequential |",
                "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        ratios: dict[str, list[float]] = {}
        for r in time_rows:
            t = time_goes(r)
            seq_ms = lambda key: fmt(r[key] * 1000, ".1f") if r.get(key) is not None else "–"  # noqa: E731
            if "floor_ratio" in t:
                ratios.setdefault(r["placement"], []).append(t["floor_ratio"])
            out.append(f"| {r['scenario']} | {r['placement']} | {r['wall_time_s'] * 1000:.1f} | "
                       f"{r['sequential_ms']:.1f} | {seq_ms('sequential_search_s')} | "
                       f"{seq_ms('sequential_finish_s')} | {fmt(r.get('wall_speedup'), '.2f')} | "
                       f"{_split_cells(t, ('search_x', 'search_y', 'send_x', 'wait_x', 'finish', 'rest', 'floor'))} | "
                       f"{fmt(t.get('floor_ratio'), '.2f')} |")
        for placement, values in ratios.items():
            out += ["", f"Floor / sequential, {placement}: {min(values):.2f} to {max(values):.2f} over the "
                        f"{len(values)} scenarios (the wall-clock targets: 0.7 on three-obstacles and shelf-bays, "
                        f"the hardest whole-arm task; 1.5 on every scenario)."]
    if hosts_rows or hosts_problem:
        out += ["", "## Across hosts", "",
                "The same plans in one process, as two searcher processes on loopback, and with the "
                "router, the two searchers and the parent each on a host of its own (four network "
                "namespaces joined by a bridge, 198.18.0.0/24: `ma2k bench distributed --hosts`); "
                "heuristic C (K3 = 100, K4 = 1), meeting best, lag 4, K5 = 4 and 100, warm; "
                "three-obstacles and shelf-bays (the hardest whole-arm task). The "
                "hosts share this machine's cores (the namespaces add no latency of their own). "
                "Where the time went, as in the table above: each side's search (its tree and guide "
                "grid included; in one process, in the X column, both searchers'), X's sending and "
                "waiting, the parent's finish, and the floor (the slower side's search plus the "
                "finish; in one process half the search plus the finish) over the sequential plan's "
                "time.", ""]
        if hosts_problem:
            out += [f"Not measured on this machine: {hosts_problem}."]
        if hosts_rows:
            out += ["| scenario | placement | mode | K5 | status | nodes_x | nodes_y | micro-steps | rounds | time (ms) | sequential (ms) | wall speedup | X search (ms) | Y search (ms) | X send (ms) | X wait (ms) | finish (ms) | floor / sequential |",
                    "|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
            for r in hosts_rows:
                t = time_goes(r)
                out.append(f"| {r['scenario']} | {r['placement']} | {r['mode']} | {r['k5']} | {r['status']} | "
                           f"{fmt(r['nodes_x'], 'd')} | {fmt(r['nodes_y'], 'd')} | {r['micro_steps']} | "
                           f"{fmt(r.get('rounds'), 'd')} | {r['wall_time_s'] * 1000:.1f} | {r['sequential_ms']:.1f} | "
                           f"{fmt(r.get('wall_speedup'), '.2f')} | "
                           f"{_split_cells(t, ('search_x', 'search_y', 'send_x', 'wait_x', 'finish'))} | "
                           f"{fmt(t.get('floor_ratio'), '.2f')} |")
    if bus_rows:
        out += ["", "## One lockstep round over the bus", "",
                "Two probe processes play X and Y of a lockstep session with no search: each waits "
                "for the peer's batch of the round before, then sends its own, on the searchers' own "
                "keys, publishers, messages and inbox (`ma2k bench bus`, src/ma2k_bus/studies/busprobe.py). "
                "A round's time is what waiting for the peer adds to a searcher's round in lockstep "
                "when both sides are equally fast; on this machine the router and both probes share "
                "its cores. CPU per round (µs): on the probe's own thread, building and encoding a "
                "batch, tagging it, publishing it, and the verify and decode its peer's inbox does "
                "with a batch of that size; and the whole process's (Zenoh's threads included). "
                "*direct, no router*: `--direct`, one probe a Zenoh peer listening on an endpoint, "
                "the other a client connected to it.", "",
                "| side | placement | rounds | nodes per batch | bytes | p50 (µs) | p90 (µs) | mean (µs) | max (µs) | encode | tag | put | verify + decode | process CPU |",
                "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in bus_rows:
            out.append(f"| {r['role']} | {r['placement']} | {r['rounds']} | {r['nodes']} | {r['bytes']} | "
                       f"{r['p50_us']:.0f} | {r['p90_us']:.0f} | {r['mean_us']:.0f} | {r['max_us']:.0f} | "
                       f"{fmt(r.get('encode_cpu_us'), '.0f')} | {fmt(r.get('tag_cpu_us'), '.0f')} | "
                       f"{fmt(r.get('put_cpu_us'), '.0f')} | {fmt(r.get('decode_cpu_us'), '.0f')} | "
                       f"{fmt(r.get('process_cpu_us'), '.0f')} |")
    if controller_rows:
        out += ["", "## Controller simulator (virtual clock)", "",
                "Each scenario's sequential plan executed as a continuous-path step (one micro-step "
                "every 60 ms) on the simulated controller: simulated time, ticks, ticks per second of "
                "wall time, the largest |reference − true position| over all joints and ticks, the "
                "final error, and access-protocol violations.", "",
                "| scenario | micro-steps | simulated (s) | ticks | ticks/s | max tracking error (units) | final error (units) | violations |",
                "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for r in controller_rows:
            out.append(f"| {r['scenario']} | {r['micro_steps']} | {r['simulated_s']:.2f} | {r['ticks']} | "
                       f"{fmt(r['ticks_per_second'], '.0f')} | {r['max_tracking_error_units']:.1f} | "
                       f"{r['final_error_units']} | {r['violations']} |")
    if kernel_costs:
        k = kernel_costs
        out += ["", "## The compiled search kernel", "",
                "`ma2k bench kernel`: the first compile (a process with an empty numba cache), a "
                "cached process's import and first plan, the whole `ma2k plan --scenario one-wall "
                "--json` process, warm in-process plans (request to micro-steps); the cost of a "
                "generated node in the sequential search and in the in-process lockstep search "
                "(heuristics C, K5 = 4, the search alone, the straight distance: a node's cost, the guide "
                "grid being a cost per plan), with the collision checks per generated node of "
                "both; then the same trees: the lockstep search with K3 = K4 = 0, whose sides grow, "
                "node for node, the sequential search's trees from the start and from the goal "
                "while the batches, the nearest-opposite queries and OPEN's re-evaluation all run, "
                "against those two sequential searches run to the same expansions (what the "
                "bidirectional bookkeeping costs a node, the trees and their collision work being "
                "the same); encode + decode of one node batch.", "",
                "```", format_kernel(k), "```"]
    if wholearm_costs:
        out += ["", "## The whole-arm model", "",
                "`ma2k bench wholearm`: on each whole-arm scenario, the search alone (K1 = 1, K2 = 100, the "
                "straight distance) "
                "under the whole-arm model and under the wrist-centre model on the same workspace: "
                "nodes generated T, the cost of a generated node (each model's own search tree), one "
                "clearance on the same 100,000 random configurations, and the same work a node costs "
                "in collision checks (a clearance and a certified one-step motion, on the same 20,000 "
                "motions between configurations free under both); ratios: whole arm over wrist "
                "centre. Then each plan run on "
                "the simulated controller: the largest tracking error, how far any point of the arm "
                "gets from where the plan puts it (at the nearest planned configuration), the least "
                "gap between a link's surface and an obstacle or the floor in the plan and in the "
                "executed motion, against the padding. Then our planners beside OMPL's RRTConnect "
                "with path simplification, OMPL given the same state check (the search's whole-arm "
                "model) and its route checked with our exact motion check (`valid`); routes in "
                "micro-steps at the amplitude; times are medians of whole plans.", "",
                "```", format_wholearm(wholearm_costs), "```"]
    m = memory_row
    out += ["", "## Memory", "",
            f"A search driven to a node limit of {m['nodes_generated']} generated nodes "
            f"(the one-wall start; the goal sealed in a hollow box, so unreachable): "
            f"status `{m['status']}`, {m['nodes_stored']} nodes stored, "
            f"peak resident memory {m['peak_rss_mib']:.1f} MiB over a baseline (the process with "
            f"the compiled kernel loaded) of {m['baseline_rss_mib']:.1f} MiB: **{m['bytes_per_generated_node']:.0f} bytes per "
            f"generated node** ({m['bytes_per_stored_node']:.0f} per stored node), "
            f"{m['nodes_per_second']:.0f} nodes/s.", ""]
    return "\n".join(out)


#: The original thesis's parallel results: nodes of the larger side, heuristics A/B/C.
THESIS_PARALLEL = {"one-wall": {"A": 290, "B": 313, "C": 909},
                 "two-obstacles": {"A": 1908, "B": 809, "C": 2677},
                 "three-obstacles": {"A": 2483, "B": 1643, "C": 3489}}


def distributed(*, scenarios: tuple[str, ...] = SHIPPED, heuristics: tuple[str, ...] = ("A", "B", "C"),
                modes: tuple[str, ...] = ("lockstep", "free"), processes: bool = True,
                repeats: int = 1, meetings: tuple[str, ...] = ("best", "first"), lags: tuple[int, ...] = (1,),
                k5s: tuple[int, ...] = (4,), in_process: bool = True, connect: str | None = None,
                prefix: str = "bench") -> list[dict[str, Any]]:
    """The original thesis's parallel experiment: each scenario × parallel heuristic (K1 = 1, K2 = 100)
    × meeting × lag × K5, in-process (lockstep) and as two searcher processes over Zenoh on
    loopback, through the router (lockstep and free-running; the searchers are started once
    and stay warm). With ``connect``, the searchers are not started here: the plans go to
    whatever searchers serve ``prefix`` behind that router. Speedup is against the
    sequential search with heuristic C on the same scenario, in nodes (``speedup``) and in
    wall-clock time (``wall_speedup`` = sequential_time_s / time_s, the sequential plan's
    fastest of three)."""
    from ma2k_bus.parent.run import DistributedOptions, Spawned, plan_distributed
    from ma2k_bus.planner import BI_HEURISTICS, plan_bidirectional
    from ma2k_bus.bus import BusOptions
    arm = load_arm()
    rows: list[dict[str, Any]] = []
    spawned = Spawned(prefix) if processes and connect is None else None
    endpoint = connect if connect is not None else spawned.endpoint if spawned is not None else None
    where = "2 processes, loopback" if connect is None else f"2 searchers via {connect}"
    try:
        if processes and endpoint is not None:  # wait for the searchers and warm them with one
            # unmeasured plan, so that their start-up neither slows the sequential runs below nor
            # counts in the first row
            plan_distributed(load_scenario(scenarios[0]), options=PlanOptions(k1=1.0, k2=100.0),
                             distributed=DistributedOptions(prefix=prefix, bus=BusOptions(connect=(endpoint,)),
                                                            find_timeout_s=60.0))
        for name in scenarios:
            sc = load_scenario(name)
            seq = min((plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0)) for _ in range(3)),
                      key=lambda r: r.stats.wall_time_s)
            seq_s = seq.stats.wall_time_s

            def row(label: str, mode: str, placement: str, r: Any, wall: float, meeting: str, lag: int,
                    k5: int) -> dict[str, Any]:
                e = r.extra
                return {"scenario": name, "heuristic": label, "mode": mode, "placement": placement,
                        "meet": meeting, "lag": lag, "k5": k5,
                        "link": "router" if placement != "in-process" else None,
                        "status": r.status.value, "nodes_x": e.get("nodes_x"), "nodes_y": e.get("nodes_y"),
                        "speedup": speedup(seq.stats.nodes_generated, e.get("nodes_x", 0), e.get("nodes_y", 0)),
                        "path_length": r.stats.path_length, "micro_steps": len(r.micro_steps),
                        "sequential_path_length": seq.stats.path_length,
                        "sequential_micro_steps": len(seq.micro_steps),
                        "parallelisation_computational": e.get("parallelisation_computational"),
                        "parallelisation_longitudinal": e.get("parallelisation_longitudinal"),
                        "messages": e.get("messages"), "bytes": e.get("bytes"), "rounds": e.get("rounds"),
                        "time_split": e.get("time_split"), "search_s": e.get("search_s"),
                        "finish_s": e.get("finish_s"),
                        "sequential_search_s": seq.extra.get("search_s"),
                        "sequential_finish_s": seq.extra.get("finish_s"),
                        "wall_time_s": wall, "time_s": wall, "sequential_time_s": seq_s,
                        "wall_speedup": seq_s / wall if wall > 0 else None,
                        "sequential_nodes": seq.stats.nodes_generated,
                        "sequential_ms": seq_s * 1000, "thesis_nodes": THESIS_PARALLEL.get(name, {}).get(label)}

            def fastest(run: Callable[[], Any]) -> tuple[Any, float]:
                best = None
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    r = run()
                    wall = time.perf_counter() - t0
                    best = (r, wall) if best is None or wall < best[1] else best
                assert best is not None
                return best
            for label in heuristics:
                k3, k4 = BI_HEURISTICS[label]
                opts = PlanOptions(k1=1.0, k2=100.0)
                for meeting in meetings:
                    for k5 in k5s:
                        for lag in lags:
                            settings = dict(meeting=meeting, lag=lag, k5=k5)
                            if in_process:
                                r, wall = fastest(lambda: plan_bidirectional(
                                    sc, arm=arm, options=opts, k3=k3, k4=k4, k5=k5, meeting=meeting, lag=lag))
                                rows.append(row(label, "lockstep", "in-process", r, wall, **settings))
                            if not processes or endpoint is None:
                                continue
                            for mode in modes:
                                if mode == "free" and lag != lags[0]:
                                    continue  # free-running has no lag
                                dist = DistributedOptions(k3=k3, k4=k4, k5=k5, mode=mode, prefix=prefix,
                                                          meeting=meeting, lag=lag,
                                                          bus=BusOptions(connect=(endpoint,)))
                                r, wall = fastest(lambda: plan_distributed(sc, options=opts, distributed=dist))
                                rows.append(row(label, mode, where, r, wall, **settings))
    finally:
        if spawned is not None:
            spawned.close()
    return rows


def distributed_hosts(*, scenarios: tuple[str, ...] = ("three-obstacles",), heuristics: tuple[str, ...] = ("C",),
                      meetings: tuple[str, ...] = ("best",), modes: tuple[str, ...] = ("lockstep", "free"),
                      lags: tuple[int, ...] = (4,), k5s: tuple[int, ...] = (4, 100), repeats: int = 3
                      ) -> list[dict[str, Any]]:
    """:func:`distributed` across hosts: a router, two searchers and the parent each in a
    network namespace of its own (:mod:`ma2k_bus.studies.netns`, needs root), the parent's
    runs being ``ma2k bench distributed --connect`` in its namespace. The rows over the bus,
    placement "4 hosts (network namespaces)"; the sequential plan beside them is the
    parent host's."""
    import json
    import subprocess
    from ma2k_bus.studies.netns import HOSTS, Namespaces
    hosts = Namespaces()
    try:
        endpoint = f"tcp/{HOSTS['r']}:7447"
        hosts.popen("r", "router", "--listen", endpoint, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for host in ("x", "y"):
            hosts.popen(host, "searcher", "--id", f"bench-{host}", "--connect", endpoint, "--prefix", "bench",
                        "--log-level", "WARNING", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        lists = {"--scenario": None, "--heuristic": heuristics, "--meet": meetings, "--mode": modes,
                 "--lag": lags, "--k5": k5s}
        args = ["bench", "distributed", "--json", "--connect", endpoint, "--prefix", "bench",
                "--repeats", str(repeats)]
        for name in scenarios:
            args += ["--scenario", name]
        for flag, values in lists.items():
            if values is not None:
                args += [flag, ",".join(str(v) for v in values)]
        parent = hosts.popen("p", *args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        out, err = parent.communicate(timeout=600)
        if parent.returncode != 0:
            raise ConfigError(f"the parent host's bench failed: {err.strip()[-500:]}")
        rows = [json.loads(line) for line in out.splitlines() if line.strip()]
        return [{**r, "placement": "4 hosts (network namespaces)"} for r in rows if r["placement"] != "in-process"]
    finally:
        hosts.close()


def pool(*, scenario: str = "one-wall", parents: tuple[int, ...] = (1, 2, 4), searchers: int = 4,
         plans: int = 8, meeting: str = "best") -> list[dict[str, Any]]:
    """A pool of ``searchers`` searcher processes (warm, an embedded router) serving
    ``plans`` lockstep plans of ``scenario`` from each number of concurrent parents (threads,
    each with its own bus session): plans per second, and whether every plan equals the
    in-process reference."""
    import threading
    from ma2k_bus.bus import BusOptions
    from ma2k_bus.parent.run import DistributedOptions, Spawned, plan_distributed
    from ma2k_bus.planner import plan_bidirectional
    sc = load_scenario(scenario)
    reference = plan_bidirectional(sc, meeting=meeting)
    rows: list[dict[str, Any]] = []
    spawned = Spawned("pool", searchers=searchers)
    try:
        dist = DistributedOptions(prefix="pool", meeting=meeting, bus=BusOptions(connect=(spawned.endpoint,)),
                                  find_timeout_s=60.0)
        for _ in range(searchers // 2):  # every searcher up and warm
            plan_distributed(sc, distributed=dist)
        for n in parents:
            results: list[Any] = []
            lock = threading.Lock()
            todo = list(range(plans))

            def parent() -> None:
                while True:
                    with lock:
                        if not todo:
                            return
                        todo.pop()
                    r = plan_distributed(sc, distributed=dist)
                    with lock:
                        results.append(r)
            threads = [threading.Thread(target=parent) for _ in range(n)]
            t0 = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.perf_counter() - t0
            same = sum(1 for r in results if r.solved and np.array_equal(r.micro_steps, reference.micro_steps))
            rows.append({"scenario": scenario, "meet": meeting, "searchers": searchers, "parents": n,
                         "plans": len(results), "solved": sum(r.solved for r in results),
                         "equal_to_reference": same, "time_s": wall,
                         "plans_per_s": len(results) / wall if wall > 0 else None})
    finally:
        spawned.close()
    return rows


def format_pool(rows: list[dict[str, Any]]) -> str:
    head = f"{'scenario':16} {'meet':5} {'searchers':>9} {'parents':>7} {'plans':>5} {'solved':>6} {'same':>4} {'s':>7} {'plans/s':>7}"
    return "\n".join([head, "-" * len(head)] + [
        f"{r['scenario']:16} {r['meet']:5} {r['searchers']:>9} {r['parents']:>7} {r['plans']:>5} {r['solved']:>6} "
        f"{r['equal_to_reference']:>4} {r['time_s']:>7.2f} {r['plans_per_s']:>7.2f}" for r in rows])


def meeting(*, scenarios: tuple[str, ...] = SHIPPED, heuristics: tuple[str, ...] = ("B", "A", "C"),
            percents: tuple[int, ...] = (0, 10, 25, 33, 50, 100)) -> list[dict[str, Any]]:
    """The study that chose meeting "best"'s rounds: in one process, lockstep, lag 1, each
    scenario × parallel heuristic, meeting "first" and "best" with each share of rounds
    after the first meeting (percent of the rounds before it): the joined path's arcs (L)
    and micro-steps (polished, and as the trees made it) against the sequential plan's
    (heuristic C, the same K1, K2), and the nodes it costs."""
    from ma2k_bus.planner import BI_HEURISTICS, plan_bidirectional
    arm = load_arm()
    rows: list[dict[str, Any]] = []
    opts = PlanOptions(k1=1.0, k2=100.0)
    for name in scenarios:
        sc = load_scenario(name)
        seq = plan(sc, arm=arm, options=opts)
        for label in heuristics:
            k3, k4 = BI_HEURISTICS[label]
            for meet, pct in [("first", None)] + [("best", p) for p in percents]:
                r = plan_bidirectional(sc, arm=arm, options=opts, k3=k3, k4=k4, k5=4, meeting=meet,
                                       meeting_rounds=pct, lag=1)
                e = r.extra
                rows.append({"scenario": name, "heuristic": label, "meet": meet, "meeting_rounds": pct,
                             "status": r.status.value, "path_length": r.stats.path_length,
                             "micro_steps": len(r.micro_steps),
                             "micro_steps_unpolished": e.get("micro_steps_before_polish"),
                             "polish_nodes": e.get("polish_nodes"), "nodes_x": e.get("nodes_x"),
                             "nodes_y": e.get("nodes_y"), "rounds": e.get("rounds"),
                             "sequential_path_length": seq.stats.path_length,
                             "sequential_micro_steps": len(seq.micro_steps),
                             "cost_ratio": r.stats.path_length / seq.stats.path_length if r.solved else None,
                             "micro_steps_ratio": len(r.micro_steps) / len(seq.micro_steps) if r.solved else None,
                             "speedup": speedup(seq.stats.nodes_generated, e.get("nodes_x", 0), e.get("nodes_y", 0))})
    return rows


def format_meeting(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':16} {'h':1} {'meet':5} {'%':>4} {'L':>4} {'seq L':>5} {'L/seq':>6} {'micro':>5} "
            f"{'seq':>4} {'nodes_x':>7} {'nodes_y':>7} {'speedup':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        f = lambda v, form: "-" if v is None else format(v, form)  # noqa: E731
        lines.append(f"{r['scenario']:16} {r['heuristic']:1} {r['meet']:5} {f(r['meeting_rounds'], 'd'):>4} "
                     f"{r['path_length']:>4} {r['sequential_path_length']:>5} {f(r['cost_ratio'], '.2f'):>6} "
                     f"{r['micro_steps']:>5} {r['sequential_micro_steps']:>4} {f(r['nodes_x'], 'd'):>7} "
                     f"{f(r['nodes_y'], 'd'):>7} {f(r['speedup'], '.2f'):>7}")
    return "\n".join(lines)


def bus(*, rounds: int = 1000, nodes: int = 6, connect: tuple[str, ...] = (), config_file: str | None = None,
        prefix: str = "ma2k", secure: str | None = None, direct: bool = False) -> list[dict[str, Any]]:
    """One lockstep round over the bus without the search (:mod:`ma2k_bus.studies.busprobe`): two
    probe processes, connected to ``connect`` (and/or as ``config_file`` says) or, with
    neither, to a router embedded here on a free loopback port. With ``secure`` (a folder
    of credentials) the probes join as searchers in the secure profile, and an embedded
    router is the secure profile's. One row per side."""
    import json
    import subprocess
    import sys
    import uuid
    from ma2k_bus.bus import open_session
    from ma2k_bus.bus import secure as profile
    from ma2k_bus.errors import ConfigError
    if rounds < 2 or not 0 <= nodes <= 100_000:
        raise ConfigError(f"bench bus needs at least 2 rounds and 0..100000 nodes, not {rounds} and {nodes}")
    router = None
    endpoints = connect
    if direct:  # no router: X listens as a peer, Y connects to it
        from ma2k_bus.bus import free_tcp_endpoint
        if connect or config_file or secure:
            raise ConfigError("bench bus --direct links the two probes on loopback itself: no --connect, "
                              "--config or --secure with it")
        endpoints = (free_tcp_endpoint(),)
    elif secure:
        profile.bus_options(secure, "searcher", prefix=prefix, connect=connect)  # judged before anything starts
    if not endpoints and config_file is None and not direct:
        endpoint, options = profile.embedded_router(secure, prefix=prefix)
        endpoints = (endpoint,)
        router = open_session(options)
    session = f"probe-{uuid.uuid4().hex[:12]}"
    procs: list[subprocess.Popen[str]] = []
    try:
        procs += [subprocess.Popen([sys.executable, "-m", "ma2k_bus.studies.busprobe", role, session, str(rounds),
                                   str(nodes), prefix, config_file or "-", secure or "-",
                                   "direct" if direct else "router", *endpoints],
                                  stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
                 for role in ("X", "Y")]
        rows = []
        for proc in procs:
            try:
                out, err = proc.communicate(timeout=60 + rounds * 0.05)
            except subprocess.TimeoutExpired:
                raise ConfigError(f"the bus probes did not finish {rounds} rounds within "
                                  f"{60 + rounds * 0.05:g} s") from None
            if proc.returncode != 0:
                raise ConfigError(f"bus probe failed: {err.strip().splitlines()[-1] if err.strip() else proc.returncode}")
            where = ("direct, no router" if direct else "embedded router" if router
                     else ", ".join(endpoints) or f"as {config_file} says")
            rows.append({**json.loads(out), "placement": where})
        return rows
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
        if router is not None:
            router.close()


def format_bus(rows: list[dict[str, Any]]) -> str:
    head = (f"{'side':4} {'placement':24} {'rounds':>6} {'nodes':>5} {'bytes':>6} {'p50 us':>8} {'p90 us':>8} "
            f"{'mean us':>8} {'max us':>8} {'enc':>5} {'tag':>5} {'put':>5} {'dec':>5} {'cpu/rnd':>7}")
    return "\n".join([head, "-" * len(head)] + [
        f"{r['role']:4} {r['placement'][:24]:24} {r['rounds']:>6} {r['nodes']:>5} {r['bytes']:>6} "
        f"{r['p50_us']:>8.0f} {r['p90_us']:>8.0f} {r['mean_us']:>8.0f} {r['max_us']:>8.0f} "
        f"{r['encode_cpu_us']:>5.0f} {r['tag_cpu_us']:>5.0f} {r['put_cpu_us']:>5.0f} {r['decode_cpu_us']:>5.0f} "
        f"{r['process_cpu_us']:>7.0f}" for r in rows])


def time_goes(row: dict[str, Any]) -> dict[str, Any]:
    """Where a distributed plan's time went (a row of :func:`distributed`), in seconds: each
    side's search (its tree and guide grid, its rounds, taking in the peer's batches), send
    and wait, from its half path; the parent's finish of the joined route (shortcut, polish,
    micro-steps, their check); the rest (the request, the dispatch to the searchers, the
    collection of their half paths). ``floor``: the slower side's search plus the finish,
    what the plan would take if the exchange cost nothing; ``floor_ratio`` over the
    sequential plan's time. In one process ``search`` is both searchers', one after the
    other, and the floor takes half of it (the slower side did at least half): what the
    plan would take with each searcher on a core of its own and a free exchange, a lower
    bound for any placement. Empty when the row has no split (a failed plan)."""
    finish, seq = row.get("finish_s"), row.get("sequential_time_s")
    if finish is None or not seq:
        return {}
    split = row.get("time_split")
    if split is None:  # in one process
        search = row.get("search_s")
        if search is None:
            return {}
        floor = search / 2 + finish
        return {"search": search, "finish": finish, "rest": row["time_s"] - search - finish,
                "floor": floor, "floor_ratio": floor / seq}
    x, y = split.get("X") or {}, split.get("Y") or {}
    if not x or not y:
        return {}
    floor = max(x["search_s"], y["search_s"]) + finish
    return {"search_x": x["search_s"], "search_y": y["search_s"], "send_x": x["send_s"], "wait_x": x["wait_s"],
            "finish": finish, "rest": row["time_s"] - max(x["wall_s"], y["wall_s"]) - finish,
            "floor": floor, "floor_ratio": floor / seq}


def _split_cells(t: dict[str, Any], keys: tuple[str, ...]) -> str:
    """The table cells (ms) of these parts of :func:`time_goes`; in one process the X search
    column has both searchers' search."""
    cells = []
    for key in keys:
        key = "search" if key == "search_x" and "search" in t else key
        cells.append(format(t[key] * 1000, ".1f") if key in t else "–")
    return " | ".join(cells)


def format_distributed(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':16} {'h':1} {'meet':5} {'lag':>3} {'k5':>3} {'mode':8} {'placement':30} {'status':8} "
            f"{'nodes_x':>7} {'nodes_y':>7} {'speedup':>7} {'L':>4} {'micro':>5} {'msgs':>5} {'ms':>7} "
            f"{'seq ms':>7} {'wall x':>6}")
    lines = [head, "-" * len(head)]
    for r in rows:
        f = lambda v, form: "-" if v is None else format(v, form)  # noqa: E731
        lines.append(f"{r['scenario']:16} {r['heuristic']:1} {r['meet']:5} {r['lag']:>3} {r['k5']:>3} "
                     f"{r['mode']:8} {r['placement']:30} {r['status'][:8]:8} "
                     f"{f(r['nodes_x'], 'd'):>7} {f(r['nodes_y'], 'd'):>7} {f(r['speedup'], '.2f'):>7} "
                     f"{r['path_length']:>4} {r['micro_steps']:>5} {f(r['messages'], 'd'):>5} "
                     f"{r['wall_time_s'] * 1000:>7.1f} {r['sequential_ms']:>7.1f} {f(r['wall_speedup'], '.2f'):>6}")
    return "\n".join(lines)


def controller(*, scenarios: tuple[str, ...] = SHIPPED) -> list[dict[str, Any]]:
    """The controller simulator on its virtual clock: ticks per second of wall time, and
    the tracking error (max |reference − true position| over all joints and ticks) while
    executing each scenario's plan as a continuous-path step."""
    from ma2k_bus.robotd.controller import SimulatedController, VirtualClock
    from ma2k_bus.robotd.host import Robot
    arm = load_arm()
    rows = []
    for name in scenarios:
        result = plan(load_scenario(name), arm=arm)
        if not result.solved:
            continue
        clock = VirtualClock()
        start = tuple(int(v) for v in result.micro_steps[0])
        sim = SimulatedController(arm=arm, clock=clock, start_units=start)
        robot = Robot(sim, clock, park=arm.park_units, max_speed=arm.max_speed_units_per_s().tolist())
        robot.init()
        worst = [0.0]
        tick = sim._tick

        def watched(t: float, tick: Any = tick, sim: Any = sim) -> None:
            tick(t)
            refs = np.frombuffer(bytes(sim.ram[0:12]), dtype="<u2")
            worst[0] = max(worst[0], float(np.abs(refs - sim.true_positions).max()))
        sim._tick = watched  # type: ignore[method-assign]
        t0, ticks0, v0 = time.perf_counter(), sim.ticks, clock.now()
        final = robot.continuous_path(result.micro_steps)
        wall = time.perf_counter() - t0
        rows.append({"scenario": name, "micro_steps": len(result.micro_steps),
                     "simulated_s": clock.now() - v0, "ticks": sim.ticks - ticks0,
                     "ticks_per_second": (sim.ticks - ticks0) / wall if wall else None,
                     "max_tracking_error_units": worst[0],
                     "final_error_units": int(np.abs(np.array(final) - result.micro_steps[-1]).max()),
                     "violations": sim.violations})
    return rows


def vs_ompl(*, scenarios: tuple[str, ...] = SHIPPED, seeds: int = 10, timeout_s: float = 10.0,
            repeats: int = 3) -> list[dict[str, Any]]:
    """Our planners beside OMPL's RRTConnect with path simplification, in one run, on the
    same scenarios and the same collision check.

    OMPL gets our wrist-centre state check (the clearance's sign) and checks motions by
    sampling at 0.5 reference units; its simplified path is then checked again with our
    exact motion check (``valid`` in the rows). A route's length is in micro-steps at the
    scenario's amplitude, for every planner the same way: each segment of the C-space route
    (OMPL's simplified path; our route, shortcut unless the row says otherwise) takes
    ``ceil(Chebyshev / step)``. (The wrist's own change sets a floor on a plan's micro-steps
    that no route changes; it is left out so that the routes are compared.)
    OMPL runs ``seeds`` times from one fixed seed (its generator is seeded once, so the
    whole run repeats); ours are deterministic and timed ``repeats`` times. Needs the ``ompl`` extra.
    """
    import math
    import statistics

    from ma2k_bus.extras import require
    require("ompl", "the comparison with OMPL")
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou
    from ma2k_bus.planner import Task, plan_bidirectional, prepare
    from ma2k_bus.search.compiled import kernel as kernel_module
    from ma2k_bus.search.shortcut import path_cost
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(1)  # once, before OMPL draws anything: the run's seeds follow from it
    arm = load_arm()
    rows: list[dict[str, Any]] = []
    for name in scenarios:
        sc = load_scenario(name)
        task = prepare(sc, arm=arm)
        assert isinstance(task, Task)
        step = task.config.step
        # the model's compiled clearance, called directly: OMPL asks once per state, and a
        # Python wrapper around the call would cost OMPL more than the check itself
        clearance = kernel_module().clearance
        kind, params, boxes = task.states.kernel_model
        space = ob.RealVectorStateSpace(3)
        bounds = ob.RealVectorBounds(3)
        bounds.setLow(0.0)
        bounds.setHigh(float(arm.units_max))
        space.setBounds(bounds)
        times, costs, valid, solved = [], [], 0, 0
        for _ in range(seeds):
            ss = og.SimpleSetup(space)
            ss.setStateValidityChecker(
                lambda s, kind=kind, params=params, boxes=boxes: clearance(kind, params, boxes, s[0], s[1], s[2]) >= 0)
            si = ss.getSpaceInformation()
            si.setStateValidityCheckingResolution(0.5 / space.getMaximumExtent())
            start, goal = space.allocState(), space.allocState()
            for k in range(3):
                start[k] = float(task.start_units[k])
                goal[k] = float(task.goal_units[k])
            ss.setStartAndGoalStates(start, goal, 0.5)
            ss.setPlanner(og.RRTConnect(si))
            t0 = time.perf_counter()
            ok = bool(ss.solve(timeout_s)) and ss.haveExactSolutionPath()
            if ok:
                ss.simplifySolution()
            elapsed = time.perf_counter() - t0
            if not ok:
                continue
            solved += 1
            times.append(elapsed)
            path = ss.getSolutionPath()
            pts = np.array([[path.getState(i)[k] for k in range(3)] for i in range(path.getStateCount())])
            costs.append(sum(math.ceil(float(np.abs(b - a).max()) / step) for a, b in zip(pts[:-1], pts[1:])))
            valid += int(task.motions.free(pts[:-1], pts[1:]).all())
        rows.append({"scenario": name, "planner": "OMPL RRTConnect + simplify", "runs": seeds,
                     "success_rate": solved / seeds, "median_time_ms": statistics.median(times) * 1000 if times else None,
                     "median_route_micro_steps": statistics.median(costs) if costs else None,
                     "valid_exact": valid / seeds})
        ours = [(f"ours, sequential, {sc.distance} distance",
                 lambda: plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0))),
                ("ours, sequential, without the shortcut",
                 lambda: plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0, shortcut=False))),
                ("ours, sequential, polished (--polish)",
                 lambda: plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0, polish_sequential=True))),
                ("ours, bidirectional B, lockstep",
                 lambda: plan_bidirectional(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0),
                                            k3=1.0, k4=100.0, k5=4))]
        if sc.distance != "grid":  # an original workspace: also with the guide grid
            ours.append(("ours, sequential, --distance grid",
                         lambda: plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0, distance="grid"))))
        for label, run in ours:
            results = [run() for _ in range(repeats)]
            r = results[0]
            rows.append({"scenario": name, "planner": label, "runs": repeats,
                         "success_rate": float(r.solved),
                         "median_time_ms": statistics.median(x.stats.wall_time_s for x in results) * 1000,
                         "median_route_micro_steps": path_cost(r.route, step) if r.solved else None,
                         "valid_exact": float(r.solved)})
    return rows


def format_vs_ompl(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':16} {'planner':40} {'success':>7} {'valid':>5} {'median ms':>10} {'steps':>6} "
            f"{'time/OMPL':>9} {'steps/OMPL':>10}")
    lines = [head, "-" * len(head)]
    base: dict[str, dict[str, Any]] = {}
    for r in rows:
        if r["planner"].startswith("OMPL"):
            base[r["scenario"]] = r
    for r in rows:
        b = base.get(r["scenario"], {})
        tr = (r["median_time_ms"] / b["median_time_ms"]) if r["median_time_ms"] and b.get("median_time_ms") else None
        cr = (r["median_route_micro_steps"] / b["median_route_micro_steps"]) \
            if r["median_route_micro_steps"] and b.get("median_route_micro_steps") else None
        f = lambda v, form: "-" if v is None else format(v, form)  # noqa: E731
        lines.append(f"{r['scenario']:16} {r['planner']:40} {r['success_rate']:>7.2f} "
                     f"{r['valid_exact']:>5.2f} {f(r['median_time_ms'], '.1f'):>10} {f(r['median_route_micro_steps'], '.0f'):>6} "
                     f"{f(tr, '.2f'):>9} {f(cr, '.2f'):>10}")
    return "\n".join(lines)


# --- the compiled kernel's costs -----------------------------------------------------------

def _plan_process(env: dict[str, str] | None = None) -> tuple[float, str]:
    """Wall time of a whole ``ma2k plan --scenario one-wall --json`` process, and its stderr."""
    import os
    import subprocess
    import sys
    from pathlib import Path
    t0 = time.perf_counter()
    out = subprocess.run([str(Path(sys.executable).parent / "ma2k"), "plan", "--scenario", "one-wall", "--json"],
                         capture_output=True, text=True, env={**os.environ, **(env or {})}, check=True)
    return time.perf_counter() - t0, out.stderr


def _first_plan_in_a_process() -> dict[str, float]:
    """In a fresh process (cache warm): the time to import and plan once, then a warm plan."""
    import json
    import subprocess
    import sys
    code = ("import time, json\nt0 = time.perf_counter()\n"
            "from ma2k_bus.planner import plan, PlanOptions\nfrom ma2k_bus.world import load_scenario\n"
            "sc = load_scenario('one-wall')\nplan(sc, options=PlanOptions(k1=1.0, k2=100.0))\n"
            "t1 = time.perf_counter()\nplan(sc, options=PlanOptions(k1=1.0, k2=100.0))\n"
            "print(json.dumps({'first_s': t1 - t0, 'second_s': time.perf_counter() - t1}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def _codec(batch_nodes: int, rounds: int = 200, chunks: int = 20) -> dict[str, float]:
    """Encode + decode of one node batch of ``batch_nodes`` nodes, as the searchers send it:
    the fastest of ``chunks`` chunks of ``rounds`` (a shared machine's noise only slows)."""
    from ma2k_bus.proto import NodeBatch, decode, encode
    rng = np.random.default_rng(0)
    coords = rng.integers(0, 1000, size=(batch_nodes, 3)).astype(np.int32)
    g = rng.integers(0, 100, size=batch_nodes).astype(np.float64) * 7
    msg = NodeBatch(session="bench", role="X", seq=1, expansions=4, coords=coords, g=g,
                    frontier_lo=(0, 0, 0), frontier_hi=(999, 999, 999))
    data = encode(msg)
    enc = dec = float("inf")
    for _ in range(chunks):
        t0 = time.perf_counter()
        for _ in range(rounds):
            encode(msg)
        t1 = time.perf_counter()
        for _ in range(rounds):
            decode(data)
        t2 = time.perf_counter()
        enc, dec = min(enc, t1 - t0), min(dec, t2 - t1)
    return {"encode_us": enc / rounds * 1e6, "decode_us": dec / rounds * 1e6, "bytes": len(data)}


def _lockstep_sides(sx: Any, sy: Any) -> None:
    """Run two searchers on the lockstep schedule, round by round (their counters are read)."""
    bx = by = None
    while True:
        if bx is not None:
            sx.receive(by)
            sy.receive(bx)
        ox, oy = sx.run_round(), sy.run_round()
        bx, by = sx.take_batch(), sy.take_batch()
        if ox is not None or oy is not None:
            return


def kernel(*, scenarios: tuple[str, ...] = SHIPPED, repeats: int = 5,
           compile_run: bool = True) -> dict[str, Any]:
    """What the compiled kernel costs and gains: the first compile (a process with an empty
    numba cache), a cached process's first and second plan, the whole ``ma2k plan`` process;
    per scenario the cost of a node in the sequential search and in the in-process lockstep
    search (heuristics C; search alone), and the collision checks per generated node
    (successors' clearances and certified motions) of both; the same trees: the lockstep
    search with K3 = K4 = 0 (each side grows the sequential search's tree from its root,
    with the whole exchange running) against the two sequential searches run to the same
    expansions; encode + decode per node batch."""
    import re
    import tempfile

    from ma2k_bus.planner import BI_HEURISTICS, Task, prepare
    from ma2k_bus.search import Tree
    from ma2k_bus.search.bidirectional import BiConfig, Searcher, X, Y, run_lockstep
    out: dict[str, Any] = {}
    if compile_run:
        with tempfile.TemporaryDirectory() as tmp:
            wall, err = _plan_process({"NUMBA_CACHE_DIR": tmp})
        m = re.search(r"compiling the search kernel, once: ([0-9.]+) s", err)
        out["first_compile_s"] = float(m.group(1)) if m else None
        out["first_process_s"] = wall
    out["plan_process_s"] = min(_plan_process()[0] for _ in range(3))
    firsts = [_first_plan_in_a_process() for _ in range(3)]
    out["cached_first_plan_s"] = min(f["first_s"] for f in firsts)
    arm = load_arm()
    warm = []
    for name in ("one-wall", "three-obstacles"):
        sc = load_scenario(name)
        plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0))
        best = min(plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0)).stats.wall_time_s
                   for _ in range(repeats))
        warm.append({"scenario": name, "warm_plan_ms": best * 1000})
    out["warm_plans"] = warm
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        opts = PlanOptions(k1=1.0, k2=100.0, distance="straight")  # a node's cost, not the grid's
        seq_s, seq = _search_time(sc, arm, opts, repeats)
        task = prepare(sc, arm=arm, options=opts)
        assert isinstance(task, Task)
        a, b = task.start_units[:3], task.goal_units[:3]
        k3, k4 = BI_HEURISTICS["C"]
        cfg = BiConfig(search=task.config, k3=k3, k4=k4, k5=4, meeting="first", lag=1)
        bi_s, bi = float("inf"), None
        for _ in range(repeats):
            t0 = time.perf_counter()
            bi = run_lockstep(a, b, config=cfg, model=task.states)
            bi_s = min(bi_s, time.perf_counter() - t0)
        assert bi is not None
        # the collision work per generated node: the sequential tree and the two searchers
        seq_tree = Tree(a, b, task.config, task.states)
        seq_tree.run(1 << 62)
        sides = [Searcher(role, p, q, cfg, task.states) for role, p, q in ((X, a, b), (Y, b, a))]
        _lockstep_sides(*sides)
        # the same trees (the test of that: tests/unit/test_bidirectional.py)
        same_cfg = BiConfig(search=task.config, k3=0.0, k4=0.0, k5=4, meeting="first", lag=1)
        same_s = twin_s = float("inf")
        same_nodes = 0
        for _ in range(repeats):
            t0 = time.perf_counter()
            same = run_lockstep(a, b, config=same_cfg, model=task.states)
            t1 = time.perf_counter()
            forward, backward = Tree(a, b, task.config, task.states), Tree(b, a, task.config, task.states)
            forward.run(same.expanded_x)
            backward.run(same.expanded_y)
            t2 = time.perf_counter()
            assert (forward.generated, backward.generated) == (same.nodes_x, same.nodes_y)
            same_s, twin_s = min(same_s, t1 - t0), min(twin_s, t2 - t1)
            same_nodes = same.nodes_x + same.nodes_y
        seq_us = seq_s / seq.stats.nodes_generated * 1e6
        bi_nodes = bi.nodes_x + bi.nodes_y
        work_seq = (seq_tree.clearances + seq_tree.certified) / seq_tree.generated
        work_bi = sum(s.clearances + s.certified for s in sides) / sum(s.generated for s in sides)
        rows.append({"scenario": name, "sequential_nodes": seq.stats.nodes_generated,
                     "sequential_checks_per_node": work_seq, "lockstep_checks_per_node": work_bi,
                     "sequential_us_per_node": seq_us, "lockstep_nodes": bi_nodes,
                     "lockstep_us_per_node": bi_s / bi_nodes * 1e6,
                     "lockstep_ratio": bi_s / bi_nodes * 1e6 / seq_us,
                     "same_trees_nodes": same_nodes,
                     "same_trees_lockstep_us_per_node": same_s / same_nodes * 1e6,
                     "same_trees_sequential_us_per_node": twin_s / same_nodes * 1e6,
                     "same_trees_ratio": same_s / twin_s,
                     "mean_batch_nodes": bi.batch_nodes / max(1, bi.batches)})
    out["nodes"] = rows
    out["codec"] = [{"batch_nodes": n, **_codec(n)} for n in (6, 24, 96)]
    return out


def format_kernel(k: dict[str, Any]) -> str:
    def ms(v: Any) -> str:
        return "–" if v is None else f"{v * 1000:.0f} ms"
    lines = [f"first compile (empty cache): {('%.1f s' % k['first_compile_s']) if k.get('first_compile_s') else '–'}; "
             f"that whole process {ms(k.get('first_process_s'))}",
             f"cached process, import to first plan (one-wall C): {ms(k['cached_first_plan_s'])}",
             f"whole `ma2k plan --scenario one-wall --json` process (warm cache): {ms(k['plan_process_s'])}"]
    lines += [f"warm in-process plan, {w['scenario']} C: {w['warm_plan_ms']:.1f} ms" for w in k["warm_plans"]]
    lines.append(f"{'scenario':16} {'seq T':>7} {'seq µs/node':>11} {'lockstep T':>10} {'lockstep µs/node':>16} "
                 f"{'ratio':>6} {'nodes/batch':>11} {'checks/node seq':>15} {'checks/node lockstep':>20}")
    for r in k["nodes"]:
        lines.append(f"{r['scenario']:16} {r['sequential_nodes']:>7} {r['sequential_us_per_node']:>11.3f} "
                     f"{r['lockstep_nodes']:>10} {r['lockstep_us_per_node']:>16.3f} {r['lockstep_ratio']:>6.2f} "
                     f"{r['mean_batch_nodes']:>11.1f} {r['sequential_checks_per_node']:>15.2f} "
                     f"{r['lockstep_checks_per_node']:>20.2f}")
    lines.append(f"{'same trees':16} {'T':>7} {'lockstep µs/node':>16} {'sequential µs/node':>18} {'ratio':>6}")
    for r in k["nodes"]:
        lines.append(f"{r['scenario']:16} {r['same_trees_nodes']:>7} {r['same_trees_lockstep_us_per_node']:>16.3f} "
                     f"{r['same_trees_sequential_us_per_node']:>18.3f} {r['same_trees_ratio']:>6.2f}")
    lines += [f"node batch of {c['batch_nodes']:>3} nodes ({c['bytes']} bytes): encode {c['encode_us']:.1f} µs + "
              f"decode {c['decode_us']:.1f} µs" for c in k["codec"]]
    return "\n".join(lines)


# --- the whole-arm model ---------------------------------------------------------------------

def _executed(arm: Any, steps: np.ndarray) -> tuple[np.ndarray, float]:
    """The arm's true positions (references, one row per tick) while the simulated
    controller runs ``steps`` as a continuous-path step (virtual clock), and the largest
    |reference − true position| over the joints and ticks."""
    from ma2k_bus.robotd.controller import SimulatedController, VirtualClock
    from ma2k_bus.robotd.host import Robot
    clock = VirtualClock()
    sim = SimulatedController(arm=arm, clock=clock, start_units=tuple(int(v) for v in steps[0]))
    robot = Robot(sim, clock, park=arm.park_units, max_speed=arm.max_speed_units_per_s().tolist())
    robot.init()
    seen: list[np.ndarray] = []
    worst = [0.0]
    tick = sim._tick

    def watched(t: float) -> None:
        tick(t)
        true = np.array(sim.true_positions, dtype=np.float64)
        refs = np.frombuffer(bytes(sim.ram[0:12]), dtype="<u2")
        worst[0] = max(worst[0], float(np.abs(refs - true).max()))
        seen.append(true)
    sim._tick = watched  # type: ignore[method-assign]
    robot.continuous_path(steps)
    return np.array(seen), worst[0]


def _surface_gap(arm: Any, scenario: Any, q: np.ndarray) -> float:
    """The least distance (mm) from any link's surface to a box or the floor over the
    configurations ``q`` (N, 6), points sampled every few mm along the links."""
    from ma2k_bus.plot import link_points
    best = math.inf
    for pts, radius in link_points(arm, q, per_link=48).values():
        flat = pts.reshape(-1, 3)
        d = flat[:, 2] - scenario.world.floor_clearance
        for box in scenario.world.boxes:
            gap = np.maximum(np.maximum(np.array(box.lo) - flat, flat - np.array(box.hi)), 0.0)
            d = np.minimum(d, np.sqrt((gap * gap).sum(axis=1)))
        best = min(best, float(d.min()) - radius)
    return best


def tracking(*, scenarios: tuple[str, ...] = WHOLE_ARM_TASKS) -> list[dict[str, Any]]:
    """What the servo's tracking error takes of the padding: each whole-arm plan run on the
    simulated controller; the largest |reference − true position|, how far (mm) any point of
    the arm gets from where the plan puts it at the nearest planned configuration (the
    micro-steps cut in ten: an upper bound of its distance off the plan's swept volume), and
    the least surface gap of the plan and of the executed arm."""
    from ma2k_bus.world.collision import WholeArmModel
    arm = load_arm()
    rows = []
    for name in scenarios:
        sc = load_scenario(name)
        result = plan(sc, arm=arm)
        if not result.solved:
            continue
        steps = result.micro_steps
        true, worst = _executed(arm, steps)
        model = WholeArmModel(arm, sc.world, padding_mm=sc.padding_mm)
        t = np.arange(10) / 10
        s = steps.astype(np.float64)
        dense = np.vstack([(s[:-1, None] + (s[1:] - s[:-1])[:, None] * t[None, :, None]).reshape(-1, 6), s[-1:]])
        planned = model.chains(dense)                     # (M, 7, 3): every vertex of every link
        executed = model.chains(true)
        off = 0.0
        for pts in executed:  # a point of a link moves no farther than the farthest of its vertices
            off = max(off, float(np.linalg.norm(planned - pts[None], axis=2).max(axis=1).min()))
        rows.append({"scenario": name, "micro_steps": len(steps), "ticks": len(true),
                     "max_tracking_error_units": worst,
                     "max_off_plan_mm": off, "plan_gap_mm": _surface_gap(arm, sc, s),
                     "executed_gap_mm": _surface_gap(arm, sc, true), "padding_mm": sc.padding_mm})
    return rows


def wholearm(*, repeats: int = 3, seeds: int = 10) -> dict[str, Any]:
    """The whole-arm model's costs: per whole-arm scenario the search alone (heuristic C)
    under the whole-arm and under the wrist-centre model (T, µs per generated node, their
    ratio) and one clearance on the same 100,000 random configurations under each; our
    plans beside OMPL's RRTConnect with the same state check (:func:`vs_ompl`); and what the
    tracking error takes of the padding (:func:`tracking`)."""
    from dataclasses import replace
    from ma2k_bus.planner import collision_model
    arm = load_arm()
    rows = []
    rng = np.random.default_rng(5)
    q = rng.uniform(0, arm.units_max, (100_000, 3))
    for name in WHOLE_ARM_TASKS:
        sc = load_scenario(name)
        row: dict[str, Any] = {"scenario": name}
        # the same work for both models: what a node costs in collision checks, its
        # clearance and the certified motion from its parent, on 20,000 one-step motions
        # between configurations free under both
        both = [collision_model(m, arm) for m in (sc, replace(sc, collision="wrist-centre"))]
        free = q[both[0][0].free(q) & both[1][0].free(q)][:20_000]
        step = rng.choice([-sc.step, 0, sc.step], size=free.shape)
        ends = np.clip(free + step, 0, arm.units_max)
        labels = ("whole_arm", "wrist_centre")
        for _, motions in both:
            motions.free(free[:10], ends[:10])
        best = dict.fromkeys(labels, math.inf)
        for _ in range(max(5, repeats)):  # the two models in turn: a ratio of one stretch
            for label, (states, motions) in zip(labels, both):
                t0 = time.perf_counter()
                states.clearance(ends)
                motions.free(free, ends)
                best[label] = min(best[label], time.perf_counter() - t0)
        for label in labels:
            row[f"{label}_same_work_us"] = best[label] / len(free) * 1e6
        row["same_work_ratio"] = row["whole_arm_same_work_us"] / row["wrist_centre_same_work_us"]
        for label, model_sc in (("whole_arm", sc), ("wrist_centre", replace(sc, collision="wrist-centre"))):
            opts = PlanOptions(k1=1.0, k2=100.0, distance="straight")  # a node's cost, not the grid's
            secs, result = _search_time(model_sc, arm, opts, repeats)
            states, _ = collision_model(model_sc, arm)
            states.clearance(q[:10])
            best = math.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                states.clearance(q)
                best = min(best, time.perf_counter() - t0)
            row.update({f"{label}_status": result.status.value, f"{label}_nodes": result.stats.nodes_generated,
                        f"{label}_us_per_node": secs / max(1, result.stats.nodes_generated) * 1e6,
                        f"{label}_clearance_us": best / len(q) * 1e6})
        row["node_ratio"] = row["whole_arm_us_per_node"] / row["wrist_centre_us_per_node"]
        row["clearance_ratio"] = row["whole_arm_clearance_us"] / row["wrist_centre_clearance_us"]
        rows.append(row)
    out: dict[str, Any] = {"nodes": rows, "tracking": tracking()}
    try:
        out["vs_ompl"] = vs_ompl(scenarios=WHOLE_ARM_TASKS, seeds=seeds, repeats=repeats)
    except Exception as exc:  # the ompl extra missing: the rest stands
        out["vs_ompl"] = []
        out["vs_ompl_missing"] = str(exc)
    return out


def format_wholearm(w: dict[str, Any]) -> str:
    lines = [f"{'scenario':16} {'model':13} {'status':10} {'T':>8} {'µs/node':>8} {'clearance µs':>12} "
             f"{'same work µs':>12}"]
    for r in w["nodes"]:
        for label, key in (("whole arm", "whole_arm"), ("wrist centre", "wrist_centre")):
            lines.append(f"{r['scenario']:16} {label:13} {r[key + '_status']:10} {r[key + '_nodes']:>8} "
                         f"{r[key + '_us_per_node']:>8.3f} {r[key + '_clearance_us']:>12.3f} "
                         f"{r[key + '_same_work_us']:>12.3f}")
        lines.append(f"{'':16} {'ratio':13} {'':10} {'':>8} {r['node_ratio']:>8.2f} {r['clearance_ratio']:>12.2f} "
                     f"{r['same_work_ratio']:>12.2f}")
    lines += ["", f"{'scenario':16} {'ticks':>6} {'tracking err':>12} {'off plan mm':>11} {'plan gap mm':>11} "
                  f"{'executed gap mm':>15} {'padding':>7}"]
    for r in w["tracking"]:
        lines.append(f"{r['scenario']:16} {r['ticks']:>6} {r['max_tracking_error_units']:>12.1f} "
                     f"{r['max_off_plan_mm']:>11.1f} {r['plan_gap_mm']:>11.1f} {r['executed_gap_mm']:>15.1f} "
                     f"{r['padding_mm']:>7.0f}")
    if w.get("vs_ompl"):
        lines += ["", format_vs_ompl(w["vs_ompl"])]
    elif w.get("vs_ompl_missing"):
        lines += ["", f"OMPL: {w['vs_ompl_missing']}"]
    return "\n".join(lines)
