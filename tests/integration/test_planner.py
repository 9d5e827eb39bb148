"""The real planner on the shipped scenarios, re-checked independently.

The re-check does not use the package's kinematics or collision code: the wrist centre is
computed from SPEC §1 (units → angles with lo + u·(hi − lo)/999; W = (r cos q1, r sin q1,
300 + 250 sin q2 + 250 sin(q2 + q3)), r = 250 cos q2 + 250 cos(q2 + q3)) and the obstacles
are read straight from the scenario TOML files.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from ma2k_bus.arm.model import load_arm
from ma2k_bus.planner import HEURISTICS, PlanOptions, PlanResult, plan
from ma2k_bus.search import Status
from ma2k_bus.world.geometry import Box, World
from ma2k_bus.world.scenario import SHIPPED, Scenario, load_scenario

STEP = 7
SAMPLES = 20  # per micro-step segment
POSE_TOL_MM = 3.0

# SPEC §1 joint ranges (degrees) of waist, shoulder, elbow
RANGES = np.radians(np.array([[-135.0, 135.0], [-45.0, 225.0], [-135.0, 135.0]]))


# --- independent model ---------------------------------------------------------------------

def wrist_centres(units: np.ndarray) -> np.ndarray:
    """(N, >=3) reference units -> (N, 3) wrist centres in mm, SPEC §1 closed form."""
    u = np.asarray(units, dtype=np.float64)[:, :3]
    q = RANGES[:, 0] + u * (RANGES[:, 1] - RANGES[:, 0]) / 999.0
    q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2]
    r = 250.0 * np.cos(q2) + 250.0 * np.cos(q2 + q3)
    z = 300.0 + 250.0 * np.sin(q2) + 250.0 * np.sin(q2 + q3)
    return np.stack([r * np.cos(q1), r * np.sin(q1), z], axis=1)


def scenario_file(name: str) -> dict:
    text = resources.files("ma2k_bus.world").joinpath("data", f"{name}.toml").read_text()
    return tomllib.loads(text)


def forbidden(points: np.ndarray, data: dict) -> np.ndarray:
    """Which points are inside a box of the scenario file (closed) or below the clearance."""
    bad = points[:, 2] < float(data.get("floor_clearance_mm", 50.0))
    for ob in data.get("obstacle", []):
        lo, hi = np.array(ob["min"], dtype=float), np.array(ob["max"], dtype=float)
        bad |= np.all((points >= lo) & (points <= hi), axis=1)
    return bad


def dense(steps: np.ndarray, samples: int = SAMPLES) -> np.ndarray:
    """Every micro-step segment sampled ``samples`` times (end points included), in units."""
    s = steps[:, :3].astype(np.float64)
    t = np.linspace(0.0, 1.0, samples + 1)
    seg = s[:-1, None, :] + (s[1:] - s[:-1])[:, None, :] * t[None, :, None]
    return seg.reshape(-1, 3)


def verify_plan(result: PlanResult, data: dict) -> None:
    """Independent re-check of a solved plan against the scenario file's contents."""
    assert result.status is Status.SOLVED, result.reason
    steps = np.asarray(result.micro_steps)
    assert steps.ndim == 2 and steps.shape[1] == 6 and len(steps) >= 2
    assert np.issubdtype(steps.dtype, np.integer)
    assert steps.min() >= 0 and steps.max() <= 999
    step = int(data.get("step", STEP))
    inc = np.abs(np.diff(steps, axis=0)).max(axis=1)
    assert inc.max() <= step, f"micro-step {int(inc.argmax()) + 1} moves {int(inc.max())} units"
    assert steps[0].tolist() == result.start_units.tolist()
    assert steps[-1].tolist() == result.goal_units.tolist()
    pts = dense(steps)
    w = wrist_centres(pts)
    bad = forbidden(w, data)
    assert not bad.any(), (f"{int(bad.sum())} of {len(w)} samples collide, first at segment "
                           f"{int(np.argmax(bad)) // (SAMPLES + 1) + 1}: wrist {w[np.argmax(bad)]}")
    ends = wrist_centres(steps[[0, -1]])
    for label, got in (("start", ends[0]), ("goal", ends[1])):
        want = np.array([data[label][k] for k in "xyz"], dtype=float)
        assert np.linalg.norm(got - want) <= POSE_TOL_MM, (label, got, want)


# --- fixtures ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def arm():
    return load_arm()


@pytest.fixture(scope="module")
def one_wall() -> Scenario:
    return load_scenario("one-wall")


@pytest.fixture(scope="module")
def shipped_plans(arm) -> dict[str, PlanResult]:
    """Each shipped scenario planned once with the default options."""
    return {name: plan(load_scenario(name), arm=arm) for name in SHIPPED}


@pytest.fixture(scope="module")
def one_wall_plan(shipped_plans) -> PlanResult:
    return shipped_plans["one-wall"]


def with_box(sc: Scenario, box: Box) -> Scenario:
    return dataclasses.replace(sc, world=World(boxes=sc.world.boxes + (box,),
                                               floor_clearance=sc.world.floor_clearance))


# --- the model itself ----------------------------------------------------------------------

def test_independent_fk_matches_spec_examples():
    # SPEC §1: the seed's start (400, 0, 100) is q ≈ (0°, 0°, −53.1°)
    deg = np.array([[0.0, 0.0, -53.13]])
    u = (np.radians(deg) - RANGES[:, 0]) / (RANGES[:, 1] - RANGES[:, 0]) * 999.0
    assert np.allclose(wrist_centres(u)[0], [400.0, 0.0, 100.0], atol=0.5)
    # park pose is somewhere sensible, above the floor
    assert wrist_centres(np.array([[500, 500, 167]]))[0, 2] > 50


def test_independent_fk_agrees_with_the_package(arm):
    from ma2k_bus.world.collision import WristCentreModel
    rng = np.random.default_rng(7)
    u = rng.integers(0, 1000, size=(200, 3))
    theirs = WristCentreModel(arm, World()).wrist_centres(u.astype(float))
    assert np.allclose(wrist_centres(u), theirs, atol=1e-6)


# --- shipped scenarios ---------------------------------------------------------------------

@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_solved_and_free(name, shipped_plans):
    result = shipped_plans[name]
    assert result.solved, result.reason
    assert result.config.step == STEP
    verify_plan(result, scenario_file(name))
    # the search path itself starts at the start and is made of arcs near the amplitude
    path = np.asarray(result.path)
    assert path[0].tolist() == result.start_units[:3].tolist()
    assert result.stats.path_length == len(path) - 1
    assert result.stats.cost == pytest.approx(STEP * result.stats.path_length)


def test_shipped_scenarios_get_harder(shipped_plans):
    nodes = {n: r.stats.nodes_generated for n, r in shipped_plans.items()}
    assert nodes["one-wall"] < nodes["two-obstacles"] < nodes["three-obstacles"]


def test_straight_line_would_collide(one_wall_plan):
    """SPEC §3: the straight C-space line between start and goal collides (the task is not
    trivial), so the plan must go around."""
    s, g = one_wall_plan.start_units, one_wall_plan.goal_units
    line = dense(np.array([s, g]), samples=200)
    assert forbidden(wrist_centres(line), scenario_file("one-wall")).any()


# --- heuristics ----------------------------------------------------------------------------

def test_seed_heuristics_solve_one_wall(one_wall, arm):
    nodes = {}
    data = scenario_file("one-wall")
    for label, (k1, k2) in HEURISTICS.items():
        r = plan(one_wall, arm=arm, options=PlanOptions(k1=k1, k2=k2))
        assert r.solved, (label, r.reason)
        assert (r.config.k1, r.config.k2) == (k1, k2)
        verify_plan(r, data)
        nodes[label] = r.stats.nodes_generated
    assert set(nodes) == {"A", "B", "C"}
    assert nodes["C"] < nodes["A"]


# --- JSON ----------------------------------------------------------------------------------

STATS_KEYS = {"nodes_generated", "nodes_expanded", "path_length", "cost", "penetration",
              "branching_factor", "wall_time_s"}


def test_to_json(one_wall_plan):
    d = one_wall_plan.to_json()
    assert {"status", "step", "micro_steps", "stats"} <= set(d)
    assert d["status"] == "solved"
    assert d["step"] == STEP
    ms = d["micro_steps"]
    assert isinstance(ms, list) and len(ms) == len(one_wall_plan.micro_steps)
    assert all(isinstance(row, list) and len(row) == 6 and all(type(v) is int for v in row) for row in ms)
    assert STATS_KEYS <= set(d["stats"])
    s = d["stats"]
    assert s["nodes_generated"] == one_wall_plan.stats.nodes_generated > 0
    assert s["path_length"] == one_wall_plan.stats.path_length > 0
    assert s["penetration"] == pytest.approx(s["path_length"] / s["nodes_generated"])
    b, n, L = s["branching_factor"], s["nodes_generated"], s["path_length"]
    assert sum(b ** i for i in range(1, L + 1)) == pytest.approx(n, rel=1e-6)
    assert s["wall_time_s"] > 0
    back = json.loads(json.dumps(d))
    assert back == d


def test_to_json_of_a_failure(one_wall, arm):
    r = plan(one_wall, arm=arm, options=PlanOptions(max_nodes=50))
    d = json.loads(json.dumps(r.to_json()))
    assert d["status"] == "node_limit"
    assert d["micro_steps"] == []
    assert STATS_KEYS <= set(d["stats"])


# --- bad inputs give a status --------------------------------------------------------------

def test_goal_inside_obstacle(one_wall, arm):
    g = one_wall.goal
    sc = with_box(one_wall, Box(name="crate", lo=(g.x - 10, g.y - 10, g.z - 10),
                                hi=(g.x + 10, g.y + 10, g.z + 10)))
    r = plan(sc, arm=arm)
    assert r.status is Status.INVALID_GOAL
    assert "crate" in r.reason
    assert len(r.micro_steps) == 0


def test_start_inside_obstacle(one_wall, arm):
    s = one_wall.start
    sc = with_box(one_wall, Box(name="pillar", lo=(s.x - 5, s.y - 5, s.z - 5),
                                hi=(s.x + 5, s.y + 5, s.z + 5)))
    r = plan(sc, arm=arm)
    assert r.status is Status.INVALID_START
    assert "pillar" in r.reason


def test_goal_below_floor_clearance(one_wall, arm):
    sc = dataclasses.replace(one_wall, goal=dataclasses.replace(one_wall.goal, z=20.0))
    r = plan(sc, arm=arm)
    assert r.status is Status.INVALID_GOAL
    assert "floor" in r.reason


def test_unreachable_goal(one_wall, arm):
    sc = dataclasses.replace(one_wall, goal=dataclasses.replace(one_wall.goal, x=2000.0))
    r = plan(sc, arm=arm)
    assert r.status is Status.INVALID_GOAL
    assert "reach" in r.reason


def test_unreachable_start(one_wall, arm):
    sc = dataclasses.replace(one_wall, start=dataclasses.replace(one_wall.start, x=2000.0))
    r = plan(sc, arm=arm)
    assert r.status is Status.INVALID_START
    assert "reach" in r.reason


def test_goal_inside_obstacle_from_a_toml_file(tmp_path: Path, arm):
    text = resources.files("ma2k_bus.world").joinpath("data", "one-wall.toml").read_text()
    text += '\n[[obstacle]]\nname = "bucket"\nmin = [0.0, 100.0, 50.0]\nmax = [60.0, 160.0, 150.0]\n'
    f = tmp_path / "bucket.toml"
    f.write_text(text)
    r = plan(load_scenario(f), arm=arm)
    assert r.status is Status.INVALID_GOAL
    assert "bucket" in r.reason


def test_node_limit(one_wall, arm):
    r = plan(one_wall, arm=arm, options=PlanOptions(max_nodes=50))
    assert r.status is Status.NODE_LIMIT
    assert not r.solved
    assert r.stats.nodes_generated >= 50
    assert len(r.micro_steps) == 0


def test_time_limit(arm):
    r = plan(load_scenario("three-obstacles"), arm=arm, options=PlanOptions(timeout_s=1e-6))
    assert r.status is Status.TIME_LIMIT
    assert len(r.micro_steps) == 0


# --- determinism ---------------------------------------------------------------------------

def test_deterministic(one_wall, arm, one_wall_plan):
    again = plan(one_wall, arm=arm)
    assert np.array_equal(again.micro_steps, one_wall_plan.micro_steps)
    assert np.array_equal(again.path, one_wall_plan.path)
    assert again.stats.nodes_generated == one_wall_plan.stats.nodes_generated


# --- repeat tolerance ---------------------------------------------------------------------

@pytest.mark.parametrize("tol", [4, 2])
def test_smaller_repeat_tolerance_still_gives_a_free_plan(one_wall, arm, tol):
    """Smaller tolerances make the search longer; redirected arcs (up to step + tol long) are
    split by micro_steps() at rounded points, which must still be free."""
    r = plan(one_wall, arm=arm, options=PlanOptions(repeat_tolerance=tol, max_nodes=300_000))
    assert r.config.tolerance == tol
    verify_plan(r, scenario_file("one-wall"))


def test_shipped_plans_free_when_sampled_very_densely(shipped_plans):
    for name, result in shipped_plans.items():
        w = wrist_centres(dense(result.micro_steps, samples=200))
        bad = forbidden(w, scenario_file(name))
        assert not bad.any(), f"{name}: wrist centre {w[np.argmax(bad)]} is inside an obstacle"


# --- shortcut route -------------------------------------------------------------------------

@pytest.mark.parametrize("name", SHIPPED)
def test_shortcut_route_is_shorter_and_the_seed_route_follows_every_node(name, arm, shipped_plans):
    short = shipped_plans[name]
    seed = plan(load_scenario(name), arm=arm, options=PlanOptions(shortcut=False))
    verify_plan(seed, scenario_file(name))
    assert np.array_equal(seed.path, short.path)  # the same search either way
    assert short.extra["shortcut"] is True and seed.extra["shortcut"] is False
    assert len(short.micro_steps) < len(seed.micro_steps)
    assert short.extra["micro_steps_without_shortcut"] == len(seed.micro_steps)
    assert short.extra["route_vertices"] == len(short.route) < len(short.path)
    # without the shortcut the arm visits every node of the search path, in order
    arm_steps = [tuple(m) for m in seed.micro_steps[:, :3].tolist()]
    i = 0
    for node in map(tuple, seed.path.tolist()):
        while arm_steps[i] != node:
            i += 1
    # with it, the micro-steps go through the route's vertices in order
    i = 0
    for vertex in map(tuple, short.route.tolist()):
        while tuple(short.micro_steps[i, :3].tolist()) != vertex:
            i += 1


def test_a_path_through_the_wall_is_rejected_never_returned_as_solved(one_wall, arm, one_wall_plan):
    # the straight C-space line from start to goal crosses the wall: a path of nodes one
    # amplitude apart along it is what a forged or faulty search would hand over
    from ma2k_bus.planner import finish, prepare, route_problem
    from ma2k_bus.search import SearchStats
    task = prepare(one_wall, arm=arm)
    a, b = task.start_units[:3], task.goal_units[:3]
    n = int(np.ceil(np.abs(b - a).max() / task.config.step))
    straight = np.floor(a + (b - a) * (np.arange(n + 1)[:, None] / n) + 0.5).astype(np.int64)
    assert "collides (inside 'wall')" in route_problem(task, straight)
    stats = SearchStats(nodes_generated=0, nodes_expanded=0, nodes_stored=0, repeats=0, redirects=0,
                        revised_descendants=0, path_length=n, cost=0.0, wall_time_s=0.0)
    for shortcut in (True, False):  # with and without the shortcut route, every fallback checked
        result = finish(dataclasses.replace(task, shortcut=shortcut), straight, stats, origin="a test")
        assert result.status is Status.REJECTED and not result.solved
        assert result.reason.startswith("a test: the micro-steps fail the final check: micro-step")
        assert "wall" in result.reason and len(result.micro_steps) == 0
    # the planner's own path passes the same check
    assert route_problem(task, one_wall_plan.path) is None


@pytest.mark.parametrize("mutate, says", [
    (lambda p: p[1:], "begins at"),
    (lambda p: np.vstack([p[:3], p[3:] + 40]), "longer than any the search makes"),
    (lambda p: np.zeros((0, 3), dtype=np.int64), "non-empty"),
    (lambda p: np.vstack([p[:2], [[2000, 0, 0]]]), "outside"),
])
def test_route_problem_says_what_is_wrong(one_wall, arm, one_wall_plan, mutate, says):
    from ma2k_bus.planner import prepare, route_problem
    task = prepare(one_wall, arm=arm)
    assert says in route_problem(task, mutate(one_wall_plan.path))


@pytest.mark.parametrize("name", ["one-wall", "two-obstacles", "three-obstacles"])
def test_the_default_bidirectional_path_is_within_ten_percent_of_the_sequential_one(name: str) -> None:
    # the same K1, K2 (the sequential plan's heuristic C); the default meeting "best"
    from ma2k_bus.planner import plan_bidirectional
    sc = load_scenario(name)
    seq = plan(sc, options=PlanOptions(k1=1.0, k2=100.0))
    bi = plan_bidirectional(sc, options=PlanOptions(k1=1.0, k2=100.0))
    first = plan_bidirectional(sc, options=PlanOptions(k1=1.0, k2=100.0), meeting="first")
    assert seq.solved and bi.solved and first.solved
    assert bi.stats.cost <= 1.10 * seq.stats.cost, (bi.stats.cost, seq.stats.cost)
    assert len(bi.micro_steps) <= 1.10 * len(seq.micro_steps)
    assert bi.stats.cost <= first.stats.cost  # never dearer than the first meeting it started from


@pytest.mark.parametrize("name", SHIPPED)
def test_every_polished_joined_path_is_within_ten_percent_of_the_sequential_plan(name: str) -> None:
    # each parallel heuristic, the default meeting; micro-steps, what the arm runs
    from ma2k_bus.planner import BI_HEURISTICS, plan_bidirectional
    sc = load_scenario(name)
    seq = plan(sc, options=PlanOptions(k1=1.0, k2=100.0))
    assert seq.solved
    for label, (k3, k4) in BI_HEURISTICS.items():
        bi = plan_bidirectional(sc, options=PlanOptions(k1=1.0, k2=100.0), k3=k3, k4=k4)
        assert bi.solved and bi.extra["polish"], (label, bi.reason)
        assert len(bi.micro_steps) <= 1.10 * len(seq.micro_steps), (label, len(bi.micro_steps), len(seq.micro_steps))
        assert bi.extra["micro_steps_before_polish"] >= len(bi.micro_steps), label
        if label == "B":  # the default: the same plan unpolished (a search of its own, the slow part)
            raw = plan_bidirectional(sc, options=PlanOptions(k1=1.0, k2=100.0, polish=False), k3=k3, k4=k4)
            assert raw.solved and not raw.extra["polish"]
            assert bi.extra["micro_steps_before_polish"] == len(raw.micro_steps)
            # the polish changes the route, never the search
            assert np.array_equal(bi.path, raw.path) and bi.extra["nodes_x"] == raw.extra["nodes_x"]


def test_the_polish_keeps_the_ends_checks_every_arc_and_stays_in_its_budget() -> None:
    from ma2k_bus.planner import plan_bidirectional, prepare, route_problem
    from ma2k_bus.search.polish import polish
    from ma2k_bus.search.shortcut import path_cost
    sc = load_scenario("pillar-tables")
    task = prepare(sc)
    raw = plan_bidirectional(sc, options=PlanOptions(polish=False))  # K3 = 1, K4 = 100: the detour
    runs = [polish(raw.route, config=task.config, model=task.states, motions=task.motions,
                   window_nodes=500, total_nodes=4000) for _ in range(2)]
    (route, done), (again, _) = runs
    assert np.array_equal(route, again)  # deterministic
    assert np.array_equal(route[0], raw.route[0]) and np.array_equal(route[-1], raw.route[-1])
    assert route_problem(task, route, max_arc=10**6) is None  # every arc free, checked exactly
    assert done.cost_after == path_cost(route, task.config.step) < done.cost_before == path_cost(raw.route, task.config.step)
    assert done.splices >= 1 and done.nodes <= 4000 + 64  # a search stops within one expansion of its limit
    # no budget: nothing searched, the route unchanged
    same, none = polish(raw.route, config=task.config, model=task.states, motions=task.motions,
                        total_nodes=0)
    assert np.array_equal(same, raw.route) and none.searches == 0 and none.cost_after == none.cost_before


def test_the_polish_runs_no_search_twice_and_answers_as_if_it_had() -> None:
    import ma2k_bus.search.polish as polish_module
    from ma2k_bus.planner import plan_bidirectional, prepare
    sc = load_scenario("pillar-tables")  # after its splice the polish asks pairs again
    task = prepare(sc)
    raw = plan_bidirectional(sc, options=PlanOptions(polish=False), k3=1.0, k4=1.0)
    runs: list[tuple] = []

    def search(a, b, *, config, model):
        runs.append((tuple(a.tolist()), tuple(b.tolist()), config.max_nodes))
        return real(a, b, config=config, model=model)

    real = polish_module.search
    polish_module.search = search
    try:
        route, done = polish_module.polish(raw.route, config=task.config, model=task.states,
                                           motions=task.motions)
    finally:
        polish_module.search = real
    assert len(set(runs)) == len(runs)  # no pair searched twice with one budget
    assert done.splices >= 1 and done.searches > len(runs)  # some were asked again, and counted
    # the answers are the ones the searches gave: the shipped plan, as the goldens hold it
    full = plan_bidirectional(sc, k3=1.0, k4=1.0)
    assert np.array_equal(full.route, route) and full.extra["polish_searches"] == done.searches
