"""Benchmarks (commands, not timed tests): ``ma2k bench sequential`` and ``ma2k bench memory``.

Every figure they print is measured by the run that prints it.
"""

from __future__ import annotations

import resource
import time
from typing import Any

import numpy as np

from ma2k_bus.arm.model import load_arm
from ma2k_bus.planner import HEURISTICS, PlanOptions, plan, speedup, to_units
from ma2k_bus.arm.kinematics import ik_nearest
from ma2k_bus.search import SearchConfig, search
from ma2k_bus.world.collision import CertifiedMotionValidator, WristCentreModel
from ma2k_bus.world.geometry import World, hollow_box
from ma2k_bus.world.scenario import SHIPPED, load_scenario

#: The original thesis's sequential counts (nodes generated, best heuristic C).
THESIS_SEQUENTIAL_C = {"one-wall": 540, "two-obstacles": 2160, "three-obstacles": 4717}


def _row(scenario: str, label: str, result: Any, **extra: Any) -> dict[str, Any]:
    s = result.stats
    return {"scenario": scenario, "heuristic": label, "status": result.status.value,
            "k1": result.config.k1, "k2": result.config.k2,
            "repeat_tolerance": result.config.tolerance,
            "nodes_generated": s.nodes_generated, "nodes_expanded": s.nodes_expanded,
            "path_length": s.path_length, "micro_steps": len(result.micro_steps),
            "penetration": s.penetration, "branching_factor": s.branching_factor,
            "cost": s.cost, "wall_time_s": s.wall_time_s, "nodes_per_second": s.nodes_per_second,
            "nodes_stored": s.nodes_stored,
            "thesis_nodes": THESIS_SEQUENTIAL_C.get(scenario) if label == "C" and not extra else None,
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
    is the peak before the search starts.
    """
    arm = load_arm()
    sc = load_scenario("one-wall")
    start_q = ik_nearest(arm, sc.start, arm.units_to_rad(np.array(arm.park_units))).q
    goal_q = ik_nearest(arm, sc.goal, start_q).q
    start_u, goal_u = to_units(arm, start_q), to_units(arm, goal_q)
    shell = hollow_box("shell", [sc.goal.x, sc.goal.y, sc.goal.z], inner=60.0, thickness=20.0)
    world = World(boxes=shell + sc.world.boxes, floor_clearance=sc.world.floor_clearance)
    states = WristCentreModel(arm, world)
    motions = CertifiedMotionValidator(states)
    config = SearchConfig(step=sc.step, k1=1.0, k2=100.0, max_nodes=nodes)
    baseline_kib = _peak_rss_kib()
    t0 = time.perf_counter()
    result = search(start_u[:3], goal_u[:3], config=config, clearance=states.clearance,
                    motion_free=motions.free)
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
            f"{'steps':>5} {'P':>7} {'B':>7} {'cost':>6} {'time ms':>8} {'nodes/s':>8} {'thesis T':>8}")
    lines = [head, "-" * len(head)]
    for r in rows:
        p = f"{r['penetration']:.4f}" if r["penetration"] is not None else "-"
        b = f"{r['branching_factor']:.4f}" if r["branching_factor"] is not None else "-"
        nps = f"{r['nodes_per_second']:.0f}" if r["nodes_per_second"] else "-"
        thesis = str(r["thesis_nodes"]) if r["thesis_nodes"] else "-"
        lines.append(f"{r['scenario']:16} {r['heuristic']:1} {r['repeat_tolerance']:>3} "
                     f"{r['status']:10} {r['nodes_generated']:>8} {r['nodes_expanded']:>7} "
                     f"{r['path_length']:>4} {r['micro_steps']:>5} {p:>7} {b:>7} {r['cost']:>6.0f} "
                     f"{r['wall_time_s'] * 1000:>8.1f} {nps:>8} {thesis:>8}")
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
           controller_rows: list[dict[str, Any]] | None = None,
           bus_rows: list[dict[str, Any]] | None = None) -> str:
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
           "| scenario | h | status | T | expanded | L | micro-steps | P | B | cost | time (ms) | nodes/s | thesis T |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

    def fmt(v: Any, form: str) -> str:
        return "–" if v is None else format(v, form)
    for r in main:
        out.append(f"| {r['scenario']} | {r['heuristic']} | {r['status']} | {r['nodes_generated']} | "
                   f"{r['nodes_expanded']} | {r['path_length']} | {r['micro_steps']} | "
                   f"{fmt(r['penetration'], '.4f')} | {fmt(r['branching_factor'], '.4f')} | "
                   f"{r['cost']:.0f} | {r['wall_time_s'] * 1000:.1f} | {fmt(r['nodes_per_second'], '.0f')} | "
                   f"{fmt(r['thesis_nodes'], 'd')} |")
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
                "K1 = 1, K2 = 100, K5 = 4. Speedup = sequential T with heuristic C on the same "
                "scenario / max(nodes_x, nodes_y); the original thesis's column is its larger side's nodes. "
                "F_c, F_l: the computational and longitudinal parallelisation factors "
                "(docs/DISTRIBUTED.md). Time: request to micro-steps, searchers already running "
                "(warm); the sequential plan's time beside it. Lockstep runs give the same nodes "
                "in one process and over the bus; free-running ones vary from run to run.", "",
                "| scenario | h | mode | placement | status | nodes_x | nodes_y | speedup | thesis | L | F_c | F_l | batches | time (ms) | sequential (ms) |",
                "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in distributed_rows:
            out.append(f"| {r['scenario']} | {r['heuristic']} | {r['mode']} | {r['placement']} | "
                       f"{r['status']} | {fmt(r['nodes_x'], 'd')} | {fmt(r['nodes_y'], 'd')} | "
                       f"{fmt(r['speedup'], '.2f')} | {fmt(r['thesis_nodes'], 'd')} | {r['path_length']} | "
                       f"{fmt(r['parallelisation_computational'], '.2f')} | "
                       f"{fmt(r['parallelisation_longitudinal'], '.2f')} | {fmt(r['messages'], 'd')} | "
                       f"{r['wall_time_s'] * 1000:.1f} | {r['sequential_ms']:.1f} |")
    if bus_rows:
        out += ["", "## One lockstep round over the bus", "",
                "Two probe processes play X and Y of a lockstep session with no search: each waits "
                "for the peer's batch of the round before, then sends its own, on the searchers' own "
                "keys, publishers, messages and inbox (`ma2k bench bus`, src/ma2k_bus/studies/busprobe.py). "
                "A round's time is what waiting for the peer adds to a searcher's round in lockstep "
                "when both sides are equally fast; on this machine the router and both probes share "
                "its cores.", "",
                "| side | placement | rounds | nodes per batch | bytes | p50 (µs) | p90 (µs) | mean (µs) | max (µs) |",
                "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
        for r in bus_rows:
            out.append(f"| {r['role']} | {r['placement']} | {r['rounds']} | {r['nodes']} | {r['bytes']} | "
                       f"{r['p50_us']:.0f} | {r['p90_us']:.0f} | {r['mean_us']:.0f} | {r['max_us']:.0f} |")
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
    m = memory_row
    out += ["", "## Memory", "",
            f"A search driven to a node limit of {m['nodes_generated']} generated nodes "
            f"(the one-wall start; the goal sealed in a hollow box, so unreachable): "
            f"status `{m['status']}`, {m['nodes_stored']} nodes stored, "
            f"peak resident memory {m['peak_rss_mib']:.1f} MiB over a baseline of "
            f"{m['baseline_rss_mib']:.1f} MiB: **{m['bytes_per_generated_node']:.0f} bytes per "
            f"generated node** ({m['bytes_per_stored_node']:.0f} per stored node), "
            f"{m['nodes_per_second']:.0f} nodes/s.", ""]
    return "\n".join(out)


#: The original thesis's parallel results: nodes of the larger side, heuristics A/B/C.
THESIS_PARALLEL = {"one-wall": {"A": 290, "B": 313, "C": 909},
                 "two-obstacles": {"A": 1908, "B": 809, "C": 2677},
                 "three-obstacles": {"A": 2483, "B": 1643, "C": 3489}}


def distributed(*, scenarios: tuple[str, ...] = SHIPPED, heuristics: tuple[str, ...] = ("A", "B", "C"),
                modes: tuple[str, ...] = ("lockstep", "free"), processes: bool = True,
                repeats: int = 1) -> list[dict[str, Any]]:
    """The original thesis's parallel experiment: each scenario × parallel heuristic (K1 = 1, K2 = 100,
    K5 = 4) in-process (lockstep) and as two searcher processes over Zenoh on loopback
    (lockstep and free-running; the searchers are started once and stay warm). Speedup is
    against the sequential search with heuristic C on the same scenario."""
    from ma2k_bus.parent.run import DistributedOptions, Spawned, plan_distributed
    from ma2k_bus.planner import BI_HEURISTICS, plan_bidirectional
    from ma2k_bus.bus import BusOptions
    arm = load_arm()
    rows: list[dict[str, Any]] = []
    spawned = Spawned("bench") if processes else None
    try:
        if spawned is not None:  # wait for the searchers and warm them with one unmeasured plan, so
            # that their start-up neither slows the sequential runs below nor counts in the first row
            plan_distributed(load_scenario(scenarios[0]), options=PlanOptions(k1=1.0, k2=100.0),
                             distributed=DistributedOptions(prefix="bench", bus=BusOptions(connect=(spawned.endpoint,))))
        for name in scenarios:
            sc = load_scenario(name)
            seq = min((plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0)) for _ in range(3)),
                      key=lambda r: r.stats.wall_time_s)
            seq_ms = seq.stats.wall_time_s * 1000

            def row(label: str, mode: str, placement: str, r: Any, wall: float) -> dict[str, Any]:
                e = r.extra
                return {"scenario": name, "heuristic": label, "mode": mode, "placement": placement,
                        "status": r.status.value, "nodes_x": e.get("nodes_x"), "nodes_y": e.get("nodes_y"),
                        "speedup": speedup(seq.stats.nodes_generated, e.get("nodes_x", 0), e.get("nodes_y", 0)),
                        "path_length": r.stats.path_length, "micro_steps": len(r.micro_steps),
                        "parallelisation_computational": e.get("parallelisation_computational"),
                        "parallelisation_longitudinal": e.get("parallelisation_longitudinal"),
                        "messages": e.get("messages"), "bytes": e.get("bytes"),
                        "wall_time_s": wall, "sequential_nodes": seq.stats.nodes_generated,
                        "sequential_ms": seq_ms, "thesis_nodes": THESIS_PARALLEL.get(name, {}).get(label)}
            for label in heuristics:
                k3, k4 = BI_HEURISTICS[label]
                opts = PlanOptions(k1=1.0, k2=100.0)
                best = None
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    r = plan_bidirectional(sc, arm=arm, options=opts, k3=k3, k4=k4, k5=4)
                    wall = time.perf_counter() - t0
                    best = (r, wall) if best is None or wall < best[1] else best
                assert best is not None
                rows.append(row(label, "lockstep", "in-process", *best))
                if spawned is None:
                    continue
                for mode in modes:
                    dist = DistributedOptions(k3=k3, k4=k4, k5=4, mode=mode, prefix="bench",
                                              bus=BusOptions(connect=(spawned.endpoint,)))
                    best = None
                    for _ in range(repeats):
                        t0 = time.perf_counter()
                        r = plan_distributed(sc, options=opts, distributed=dist)
                        wall = time.perf_counter() - t0
                        best = (r, wall) if best is None or wall < best[1] else best
                    assert best is not None
                    rows.append(row(label, mode, "2 processes, loopback", *best))
    finally:
        if spawned is not None:
            spawned.close()
    return rows


def bus(*, rounds: int = 1000, nodes: int = 6, connect: tuple[str, ...] = (), config_file: str | None = None,
        prefix: str = "ma2k", secure: str | None = None) -> list[dict[str, Any]]:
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
    if secure:
        profile.bus_options(secure, "searcher", prefix=prefix, connect=connect)  # judged before anything starts
    if not endpoints and config_file is None:
        endpoint, options = profile.embedded_router(secure, prefix=prefix)
        endpoints = (endpoint,)
        router = open_session(options)
    session = f"probe-{uuid.uuid4().hex[:12]}"
    procs: list[subprocess.Popen[str]] = []
    try:
        procs += [subprocess.Popen([sys.executable, "-m", "ma2k_bus.studies.busprobe", role, session, str(rounds),
                                   str(nodes), prefix, config_file or "-", secure or "-", *endpoints],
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
            where = "embedded router" if router else ", ".join(endpoints) or f"as {config_file} says"
            rows.append({**json.loads(out), "placement": where})
        return rows
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
        if router is not None:
            router.close()


def format_bus(rows: list[dict[str, Any]]) -> str:
    head = f"{'side':4} {'placement':24} {'rounds':>6} {'nodes':>5} {'bytes':>6} {'p50 us':>8} {'p90 us':>8} {'mean us':>8} {'max us':>8}"
    return "\n".join([head, "-" * len(head)] + [
        f"{r['role']:4} {r['placement'][:24]:24} {r['rounds']:>6} {r['nodes']:>5} {r['bytes']:>6} "
        f"{r['p50_us']:>8.0f} {r['p90_us']:>8.0f} {r['mean_us']:>8.0f} {r['max_us']:>8.0f}" for r in rows])


def format_distributed(rows: list[dict[str, Any]]) -> str:
    head = (f"{'scenario':16} {'h':1} {'mode':8} {'placement':22} {'status':8} {'nodes_x':>7} {'nodes_y':>7} "
            f"{'speedup':>7} {'thesis':>6} {'L':>4} {'F_c':>5} {'F_l':>5} {'msgs':>5} {'ms':>7} {'seq ms':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        f = lambda v, form: "-" if v is None else format(v, form)  # noqa: E731
        lines.append(f"{r['scenario']:16} {r['heuristic']:1} {r['mode']:8} {r['placement']:22} {r['status'][:8]:8} "
                     f"{f(r['nodes_x'], 'd'):>7} {f(r['nodes_y'], 'd'):>7} {f(r['speedup'], '.2f'):>7} "
                     f"{f(r['thesis_nodes'], 'd'):>6} {r['path_length']:>4} "
                     f"{f(r['parallelisation_computational'], '.2f'):>5} "
                     f"{f(r['parallelisation_longitudinal'], '.2f'):>5} {f(r['messages'], 'd'):>5} "
                     f"{r['wall_time_s'] * 1000:>7.1f} {r['sequential_ms']:>7.1f}")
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
        check = task.states.clearance_point
        space = ob.RealVectorStateSpace(3)
        bounds = ob.RealVectorBounds(3)
        bounds.setLow(0.0)
        bounds.setHigh(float(arm.units_max))
        space.setBounds(bounds)
        times, costs, valid, solved = [], [], 0, 0
        for _ in range(seeds):
            ss = og.SimpleSetup(space)
            ss.setStateValidityChecker(lambda s: check([s[0], s[1], s[2]]) >= 0)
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
        ours = [("ours, sequential (K1 = 1, K2 = 100)",
                 lambda: plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0))),
                ("ours, sequential, without the shortcut",
                 lambda: plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0, shortcut=False))),
                ("ours, bidirectional B, lockstep",
                 lambda: plan_bidirectional(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0),
                                            k3=1.0, k4=100.0, k5=4))]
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
