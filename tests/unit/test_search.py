"""Tests of the pure search core, ``ma2k_bus.search`` (the definition is the module
docstring of ``search/astar.py``; SPEC §3).

The collision model is an in-memory double (``search_doubles.BoxWorld``): forbidden
axis-aligned boxes directly in reference units, with an exact clearance and an exact
segment test, so that these tests exercise the search alone. Workspaces are small
(``units_max`` 60..150) to keep the whole file fast.
"""

from __future__ import annotations

from collections import deque
from itertools import product

import numpy as np
import pytest

from ma2k_bus.errors import ConfigError
from ma2k_bus.search.astar import CLOSED, OPEN
from ma2k_bus.search import (  
    arc_points,
    RepeatIndex,
    SearchConfig,
    SearchResult,
    Status,
    Tree,
    branching_factor,
    deadline,
    search,
)
from search_doubles import BoxWorld, empty_world, random_box_world, random_free_point, shell

STEP = 7


def cheb(a, b) -> int:
    return int(np.abs(np.asarray(a, dtype=np.int64) - np.asarray(b, dtype=np.int64)).max())


def run(start, goal, world: BoxWorld, should_stop=None, poll_every=1, **cfg) -> SearchResult:
    config = SearchConfig(**cfg)
    return search(start, goal, config=config, model=world.model, should_stop=should_stop,
                  poll_every=poll_every)


def drive(start, goal, world: BoxWorld, **cfg) -> tuple[Tree, int | None]:
    """Run a Tree exactly like ``search()`` does; return it and the final node (or None)."""
    config = SearchConfig(**cfg)
    tree = Tree(start, goal, config, world.model)
    while True:
        node = tree.pop_best()
        if node is None:
            return tree, None
        if tree.reaches_target(node):
            return tree, node
        tree.expand(node)
        assert tree.generated < config.max_nodes, "test workspace too large for its limit"


def children_of(tree: Tree, node: int) -> list[int]:
    out, c = [], tree.first_child[node]
    while c != -1:
        out.append(c)
        c = tree.next_sibling[c]
    return out


def expand_root(root, target, **cfg) -> np.ndarray:
    """The six successors' offsets of a lone root in an empty world (tolerance 0: none of
    them can be a repeat)."""
    world = empty_world()
    tree = Tree(root, target, SearchConfig(repeat_tolerance=0, **cfg), world.model)
    node = tree.pop_best()
    assert node == 0
    tree.expand(node)
    kids = children_of(tree, 0)
    return np.array([tree.coords(c) for c in kids], dtype=np.int64) - np.asarray(root)


# A wall across the straight line between START and GOAL (the seed's task, in miniature).
WALL_U = 150
WALL = [((70, 0, 0), (80, 150, 110))]
WALL_START, WALL_GOAL = (30, 40, 40), (120, 90, 60)


# --- 1. SearchConfig ----------------------------------------------------------------------

@pytest.mark.parametrize("kwargs", [
    {"step": 0}, {"step": 100}, {"step": 7.5}, {"step": True}, {"step": -7},
    {"k1": -1}, {"k2": -0.5}, {"k1": float("nan")}, {"k2": float("inf")}, {"k1": True},
    {"repeat_tolerance": STEP}, {"repeat_tolerance": -1}, {"repeat_tolerance": 2.0},
    {"repeat_tolerance": True},
    {"triad": "foo"},
    {"max_nodes": 0}, {"max_nodes": -5}, {"max_nodes": 10.0},
    {"goal_radius": 0}, {"goal_radius": -1.0}, {"goal_radius": float("inf")},
    {"goal_radius": float("nan")},
], ids=lambda kw: ",".join(f"{k}={v!r}" for k, v in kw.items()))
def test_config_rejects_bad_values(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        SearchConfig(**kwargs)


def test_config_error_names_the_parameter() -> None:
    with pytest.raises(ConfigError, match="repeat_tolerance"):
        SearchConfig(step=5, repeat_tolerance=5)


@pytest.mark.parametrize("units_max", [-1, 10.5, True, "999"])
def test_config_rejects_bad_units_max(units_max) -> None:
    with pytest.raises(ConfigError, match="units_max"):
        SearchConfig(units_max=units_max)


@pytest.mark.parametrize("radius", ["abc", "5", True])
def test_config_rejects_non_numeric_goal_radius(radius) -> None:
    with pytest.raises(ConfigError, match="goal_radius"):
        SearchConfig(goal_radius=radius)


@pytest.mark.parametrize("step", [1, 2, 7, 99])
def test_config_defaults_follow_the_step(step: int) -> None:
    cfg = SearchConfig(step=step)
    assert cfg.tolerance == step - 1
    assert cfg.radius == 2.0 * step


def test_config_explicit_values_are_kept() -> None:
    cfg = SearchConfig(step=7, repeat_tolerance=0, goal_radius=3.5)
    assert (cfg.tolerance, cfg.radius) == (0, 3.5)
    assert SearchConfig().step == 7 and SearchConfig().triad == "variable"


# --- 2. branching factor ------------------------------------------------------------------

@pytest.mark.parametrize("length", [1, 2, 5, 40])
def test_branching_factor_is_one_when_nodes_equal_length(length: int) -> None:
    assert branching_factor(length, length) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("nodes,length,expected", [
    (6, 2, 2.0),      # 2 + 4
    (14, 3, 2.0),     # 2 + 4 + 8
    (30, 4, 2.0),     # 2 + 4 + 8 + 16
    (12, 2, 3.0),     # 3 + 9
    (39, 3, 3.0),     # 3 + 9 + 27
    (7, 1, 7.0),      # L = 1: B = T
])
def test_branching_factor_known_values(nodes: int, length: int, expected: float) -> None:
    assert branching_factor(nodes, length) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("nodes,length", [(120, 3), (10_000, 7), (1_000_000, 150), (5, 9)])
def test_branching_factor_solves_its_equation(nodes: int, length: int) -> None:
    b = branching_factor(nodes, length)
    assert b is not None and b > 0
    assert sum(b ** i for i in range(1, length + 1)) == pytest.approx(nodes, rel=1e-8)


def test_branching_factor_below_one() -> None:
    b = branching_factor(3, 4)  # B + B² + B³ + B⁴ = 3 → B < 1
    assert b is not None and 0 < b < 1
    assert sum(b ** i for i in range(1, 5)) == pytest.approx(3, rel=1e-9)


@pytest.mark.parametrize("nodes,length", [(10, 0), (0, 5), (0, 0)])
def test_branching_factor_undefined(nodes: int, length: int) -> None:
    assert branching_factor(nodes, length) is None


def test_branching_factor_monotone_in_nodes() -> None:
    values = [branching_factor(t, 12) for t in range(1, 5000, 7)]
    assert all(v is not None for v in values)
    assert all(a < b for a, b in zip(values, values[1:]))


def test_stats_measures_match_definitions() -> None:
    res = run(WALL_START, WALL_GOAL, BoxWorld(WALL), units_max=WALL_U)
    s = res.stats
    assert s.penetration == pytest.approx(s.path_length / s.nodes_generated)
    assert s.branching_factor == branching_factor(s.nodes_generated, s.path_length)
    d = s.to_dict()
    assert d["penetration"] == s.penetration and d["branching_factor"] == s.branching_factor


# --- 3. production rules ------------------------------------------------------------------

def _random_pairs(n: int, seed: int, units_max: int = 999, min_dist: int = 4 * STEP):
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < n:
        q, t = rng.integers(100, units_max - 99, size=(2, 3))  # every successor in range
        if np.linalg.norm(t - q) >= min_dist:
            pairs.append((q, t))
    # special directions: along each axis (E1 along e included), and diagonals
    c = np.array([500, 500, 500])
    for d in [(0, 0, 1), (0, 0, -1), (1, 0, 0), (0, -1, 0), (1, 1, 1), (-3, 2, 0), (1, 0, -1)]:
        pairs.append((c, c + 100 * np.array(d)))
    return pairs


@pytest.mark.parametrize("step", [1, 3, 7, 12])
def test_variable_rules_have_chebyshev_norm_step(step: int) -> None:
    for q, t in _random_pairs(40, seed=step):
        offs = expand_root(q, t, step=step)
        assert offs.shape == (6, 3)
        assert (np.abs(offs).max(axis=1) == step).all(), (q, t, offs)


def test_variable_rules_come_in_opposite_pairs() -> None:
    for q, t in _random_pairs(40, seed=1):
        offs = {tuple(v) for v in expand_root(q, t).tolist()}
        assert len(offs) == 6
        assert all((-a, -b, -c) in offs for a, b, c in offs), (q, t, offs)


def test_variable_rules_e1_points_to_the_target() -> None:
    for q, t in _random_pairs(60, seed=2):
        offs = expand_root(q, t).astype(np.float64)
        to_t = (t - q) / np.linalg.norm(t - q)
        cos = offs @ to_t / np.linalg.norm(offs, axis=1)
        best = int(np.argmax(cos))
        assert cos[best] > 0.98, (q, t, offs)  # rounding to units bends V1 by a few degrees
        assert np.linalg.norm(q + offs[best] - t) < np.linalg.norm(q - t)
        # the others are (nearly) perpendicular to E1
        others = np.delete(cos, [best, int(np.argmin(cos))])
        assert np.abs(others).max() < 0.2, (q, t, offs)


def test_variable_rules_e2_is_horizontal() -> None:
    """E2 = (−sin θ, cos θ, 0): one pair of successors leaves the elbow unchanged."""
    for q, t in _random_pairs(40, seed=3):
        offs = expand_root(q, t)
        assert (offs[:, 2] == 0).sum() >= 2, (q, t, offs)


def test_variable_rules_follow_the_node_and_fixed_rules_do_not() -> None:
    """Expanding many nodes: with the fixed triad every arc is one of the six root
    vectors; with the variable triad the vectors change from node to node."""
    start, goal = (20, 20, 20), (120, 70, 40)
    offsets = {}
    for triad in ("fixed", "variable"):
        world = empty_world()
        cfg = SearchConfig(triad=triad, repeat_tolerance=0, k1=0, k2=1, units_max=150)
        tree = Tree(start, goal, cfg, world.model)
        for _ in range(30):
            node = tree.pop_best()
            assert node is not None
            tree.expand(node)
        seen = set()
        for n in range(1, len(tree)):
            seen.add(tuple(np.subtract(tree.coords(n), tree.coords(tree.parent[n])).tolist()))
        offsets[triad] = seen
    root_rules = {tuple(v) for v in expand_root(start, goal, triad="fixed", units_max=150).tolist()}
    assert offsets["fixed"] <= root_rules
    assert len(offsets["fixed"]) >= 4
    assert len(offsets["variable"]) > 6


def test_variable_rules_at_inner_nodes_are_those_of_a_lone_root_there() -> None:
    """Inside a search each node's arcs are its own six rule vectors (aimed from that node
    at the target), not the root's."""
    start, goal = (20, 20, 20), (120, 70, 40)
    world = empty_world()
    tree = Tree(start, goal, SearchConfig(repeat_tolerance=0, k1=1, k2=1, units_max=150),
                world.model)
    for _ in range(40):
        node = tree.pop_best()
        assert node is not None
        tree.expand(node)
    checked = 0
    for v in range(len(tree)):
        kids = children_of(tree, v)
        if not kids:
            continue
        q = np.array(tree.coords(v))
        own = {tuple(r) for r in expand_root(q, goal, units_max=150).tolist()}
        offs = {tuple((np.array(tree.coords(c)) - q).tolist()) for c in kids}
        assert offs <= own, v
        checked += 1
    assert checked >= 30


def test_heuristic_definition() -> None:
    world = empty_world()
    tree = Tree((10, 10, 10), (70, 10, 10), SearchConfig(k1=2, k2=3, units_max=100),
                world.model)  # radius 14
    assert tree.heuristic((10, 10, 10)) == pytest.approx(3 * (60 - 14))   # α undefined: 0
    assert tree.heuristic((40, 10, 10)) == pytest.approx(3 * (30 - 14))   # on the line
    assert tree.heuristic((10, 40, 10)) == pytest.approx(2 * 90 + 3 * (60 - 14))
    assert tree.heuristic((0, 10, 10)) == pytest.approx(2 * 180 + 3 * (70 - 14))
    assert tree.heuristic((65, 10, 10)) == pytest.approx(0.0)             # in the goal region
    assert tree.heuristic((70, 25, 10)) == pytest.approx(
        2 * np.degrees(np.arctan2(15, 60)) + 3 * (15 - 14))
    assert tree.h[0] == tree.heuristic((10, 10, 10))
    same = Tree((10, 10, 10), (10, 10, 10), SearchConfig(k1=2, k2=3, units_max=100),
                world.model)
    assert same.heuristic((40, 10, 10)) == pytest.approx(3 * (30 - 14))  # no axis: no α


def test_successors_respect_the_range() -> None:
    """At a corner of the range the out-of-range successors are dropped."""
    world = empty_world()
    tree = Tree((0, 0, 0), (50, 50, 50), SearchConfig(units_max=60, repeat_tolerance=0),
                world.model)
    tree.expand(tree.pop_best())
    kids = [tree.coords(c) for c in children_of(tree, 0)]
    assert 0 < len(kids) < 6
    assert all(0 <= min(k) and max(k) <= 60 for k in kids)


# --- 4. outcomes --------------------------------------------------------------------------

def assert_valid_path(res: SearchResult, start, goal, cfg: SearchConfig) -> None:
    assert res.status is Status.SOLVED and res.solved
    path = res.path
    assert path.ndim == 2 and path.shape[1] == 3
    assert tuple(path[0]) == tuple(start)
    assert cheb(path[-1], goal) < cfg.radius
    for a, b in zip(path, path[1:]):
        assert 1 <= cheb(a, b) <= cfg.step + cfg.tolerance
    assert res.stats.path_length == len(path) - 1
    assert res.stats.cost == cfg.step * res.stats.path_length
    assert (path >= 0).all() and (path <= cfg.units_max).all()


def test_solved_in_an_empty_world() -> None:
    start, goal = (10, 10, 10), (140, 90, 30)
    cfg = SearchConfig(units_max=150)
    res = search(start, goal, config=cfg, model=empty_world().model)
    assert_valid_path(res, start, goal, cfg)
    # in free space the greedy search heads straight for the goal
    assert res.stats.path_length <= -(-(cheb(start, goal) - 2 * STEP) // STEP) + 2
    assert res.reason == ""


@pytest.mark.parametrize("offset", [(0, 0, 0), (5, -3, 13), (-13, 13, -13)])
def test_goal_within_radius_is_solved_at_the_root(offset) -> None:
    start = (50, 50, 50)
    goal = tuple(np.add(start, offset).tolist())
    res = run(start, goal, empty_world(), units_max=100)
    assert res.status is Status.SOLVED
    assert res.path.tolist() == [list(start)]
    assert res.stats.nodes_expanded == 0 and res.stats.nodes_generated == 0
    assert res.stats.path_length == 0 and res.stats.cost == 0.0


def test_goal_at_exactly_the_radius_is_not_reached() -> None:
    """The test is 'below goal_radius': at distance exactly 2·step the root is expanded."""
    res = run((50, 50, 50), (64, 50, 50), empty_world(), units_max=100)
    assert res.status is Status.SOLVED
    assert res.stats.nodes_expanded >= 1 and len(res.path) >= 2


def test_goal_within_radius_but_blocked_is_not_reached() -> None:
    """The termination test also needs a free motion to the target."""
    world = BoxWorld([((54, 40, 40), (55, 60, 60))])  # a thin plate between them
    start, goal = (50, 50, 50), (59, 50, 50)
    assert not world.motion_free(np.array([start], float), np.array([goal], float))[0]
    res = run(start, goal, world, units_max=100)
    assert res.status is Status.SOLVED
    assert res.stats.nodes_expanded >= 1
    final = res.path[-1]
    assert world.motion_free(final[None].astype(float), np.array([goal], float))[0]


BAD_POINTS = {
    "in_box": (35, 35, 35),
    "on_box_face": (30, 35, 35),
    "negative": (-1, 10, 10),
    "above_range": (10, 101, 10),
    "non_integer": (10.5, 10, 10),
    "nan": (float("nan"), 10, 10),
    "two_values": (10, 10),
    "four_values": (10, 10, 10, 10),
}


@pytest.mark.parametrize("which", sorted(BAD_POINTS))
def test_invalid_start(which: str) -> None:
    world = BoxWorld([((30, 30, 30), (40, 40, 40))])
    res = run(BAD_POINTS[which], (80, 80, 80), world, units_max=100)
    assert res.status is Status.INVALID_START
    assert len(res.path) == 0 and res.path.shape == (0, 3)
    assert res.stats.nodes_generated == 0 and res.reason


@pytest.mark.parametrize("which", sorted(BAD_POINTS))
def test_invalid_goal(which: str) -> None:
    world = BoxWorld([((30, 30, 30), (40, 40, 40))])
    res = run((80, 80, 80), BAD_POINTS[which], world, units_max=100)
    assert res.status is Status.INVALID_GOAL
    assert len(res.path) == 0 and res.reason


def test_range_edges_are_valid() -> None:
    res = run((0, 0, 0), (100, 100, 100), empty_world(), units_max=100)
    assert res.status is Status.SOLVED


@pytest.mark.parametrize("tol,triad", [(6, "variable"), (3, "variable"), (0, "fixed")])
def test_no_path_when_the_goal_is_sealed(tol: int, triad: str) -> None:
    goal = (30, 30, 30)
    world = BoxWorld(shell(goal, inner=5, thickness=2))
    assert world.clearance(np.array([goal], float))[0] > 4
    res = run((5, 5, 5), goal, world, units_max=60, repeat_tolerance=tol, triad=triad)
    assert res.status is Status.NO_PATH
    assert len(res.path) == 0 and res.stats.path_length == 0
    assert res.stats.nodes_expanded == res.stats.nodes_stored  # OPEN was exhausted


def test_node_limit() -> None:
    res = run(WALL_START, WALL_GOAL, BoxWorld(WALL), units_max=WALL_U, max_nodes=25)
    assert res.status is Status.NODE_LIMIT
    assert 25 <= res.stats.nodes_generated < 25 + 6  # stops after the expansion that reached it
    assert len(res.path) == 0 and res.reason


class StopAfter:
    def __init__(self, calls: int, status: Status) -> None:
        self.calls, self.status, self.seen = calls, status, 0

    def __call__(self) -> Status | None:
        self.seen += 1
        return self.status if self.seen >= self.calls else None


@pytest.mark.parametrize("status", [Status.ABORTED, Status.TIME_LIMIT])
def test_stop_condition_ends_the_search_with_its_status(status: Status) -> None:
    stop = StopAfter(5, status)
    res = run(WALL_START, WALL_GOAL, BoxWorld(WALL), should_stop=stop, units_max=WALL_U)
    assert res.status is status
    assert stop.seen == 5
    assert res.stats.nodes_expanded == 5  # polled once after every expansion
    assert len(res.path) == 0 and res.reason


@pytest.mark.parametrize("every", [3, 10])
def test_stop_condition_is_polled_every_so_many_expansions(every: int) -> None:
    stop = StopAfter(2, Status.ABORTED)
    res = run(WALL_START, WALL_GOAL, BoxWorld(WALL), should_stop=stop, poll_every=every,
              units_max=WALL_U)
    assert res.status is Status.ABORTED and stop.seen == 2
    assert res.stats.nodes_expanded == 2 * every  # the compiled loop ran in between


@pytest.mark.parametrize("every", [0, -1, 2.5, True])
def test_poll_interval_must_be_a_positive_integer(every) -> None:
    with pytest.raises(ConfigError, match="poll_every"):
        run(WALL_START, WALL_GOAL, BoxWorld(WALL), should_stop=lambda: None, poll_every=every,
            units_max=WALL_U)


def test_stop_condition_returning_none_changes_nothing() -> None:
    calls = []
    a = run(WALL_START, WALL_GOAL, BoxWorld(WALL), units_max=WALL_U)
    b = run(WALL_START, WALL_GOAL, BoxWorld(WALL), should_stop=lambda: calls.append(1),
            units_max=WALL_U)
    assert b.status is Status.SOLVED
    assert np.array_equal(a.path, b.path)
    assert len(calls) == b.stats.nodes_expanded


def test_deadline() -> None:
    assert deadline(None) is None
    for bad in (0, -1.0):
        with pytest.raises(ConfigError):
            deadline(bad)
    res = run(WALL_START, WALL_GOAL, BoxWorld(WALL), should_stop=deadline(1e-9), units_max=WALL_U)
    assert res.status is Status.TIME_LIMIT and res.stats.nodes_expanded == 1
    res = run(WALL_START, WALL_GOAL, BoxWorld(WALL), should_stop=deadline(600), units_max=WALL_U)
    assert res.status is Status.SOLVED


# --- 5. collision -------------------------------------------------------------------------

@pytest.mark.parametrize("cfg", [
    {}, {"k1": 1, "k2": 1}, {"triad": "fixed"}, {"repeat_tolerance": 0, "k1": 1, "k2": 100},
    {"step": 3, "k2": 100},
], ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()) or "defaults")
def test_path_avoids_the_boxes(cfg: dict) -> None:
    world = BoxWorld(WALL + [((95, 60, 30), (105, 120, 90))])
    assert world.segment_hits_by_sampling(WALL_START, WALL_GOAL)  # the straight line is blocked
    config = SearchConfig(units_max=WALL_U, **cfg)
    res = search(WALL_START, WALL_GOAL, config=config, model=world.model)
    assert_valid_path(res, WALL_START, WALL_GOAL, config)
    assert not world.in_any_box(res.path).any()
    for a, b in zip(res.path, res.path[1:]):
        assert not world.segment_hits_by_sampling(a, b), (a, b)
    assert not world.segment_hits_by_sampling(res.path[-1], WALL_GOAL)  # the last leg


# --- 6. optimality ------------------------------------------------------------------------

def reference_bfs(start, goal, world: BoxWorld, rules: list[tuple[int, int, int]],
                  units_max: int, step: int) -> int | None:
    """Fewest arcs from start to a node passing the termination test, over the lattice
    start + integer combinations of ``rules``; None when there is none."""
    goal = tuple(goal)

    def done(q):  # the last gap is travelled through the points the micro-steps will take
        if cheb(q, goal) >= 2 * step:
            return False
        points = np.array([q] + arc_points(q, goal, step), float)
        return q == goal or bool(world.motion_free(points[:-1], points[1:]).all())

    start = tuple(int(v) for v in start)
    seen = {start: 0}
    queue = deque([start])
    while queue:
        q = queue.popleft()
        if done(q):
            return seen[q]
        succ = [tuple(a + b for a, b in zip(q, r)) for r in rules]
        succ = [s for s in succ if s not in seen and 0 <= min(s) and max(s) <= units_max]
        if not succ:
            continue
        ok = world.motion_free(np.broadcast_to(np.array(q, float), (len(succ), 3)),
                               np.array(succ, float))
        for s, good in zip(succ, ok.tolist()):
            if good and s not in seen:
                seen[s] = seen[q] + 1
                queue.append(s)
    return None


def blocked_task(seed: int, units_max: int):
    """A random box world with a free start and goal far apart whose straight line is
    blocked."""
    rng = np.random.default_rng(1000 + seed)
    while True:
        world = random_box_world(rng, units_max, n_boxes=int(rng.integers(4, 11)), size=(5, 50))
        start = random_free_point(rng, world, units_max)
        goal = random_free_point(rng, world, units_max)
        if cheb(start, goal) >= 40 and world.segment_hits_by_sampling(start, goal, 0.25):
            return world, start, goal


@pytest.mark.parametrize("seed", range(20))
def test_fixed_triad_uniform_cost_is_optimal(seed: int) -> None:
    units_max = 90
    world, start, goal = blocked_task(seed, units_max)
    # the fixed rules depend on goal − start only: read them off a shifted lone root
    shift = np.array([100, 100, 100])
    rules = [tuple(int(x) for x in v)
             for v in expand_root(start + shift, goal + shift, triad="fixed")]
    assert len(rules) == 6
    expected = reference_bfs(start, goal, world, rules, units_max, STEP)
    cfg = SearchConfig(k1=0, k2=1, triad="fixed", repeat_tolerance=0, units_max=units_max)
    res = search(start, goal, config=cfg, model=world.model)
    if expected is None:
        assert res.status is Status.NO_PATH
        return
    assert res.status is Status.SOLVED
    assert res.stats.path_length == expected
    assert res.stats.cost == STEP * expected
    arcs = {tuple(int(x) for x in d) for d in np.diff(res.path, axis=0)}
    assert arcs <= set(rules)


# --- 7. repeat detection ------------------------------------------------------------------

def brute_nearest(stored: np.ndarray, q, tol: int) -> tuple[int, int]:
    if len(stored) == 0:
        return (-1, tol + 1)
    d = np.abs(stored - np.asarray(q)).max(axis=1)
    i = int(np.argmin(d))  # first minimum: the lowest id
    return (i, int(d[i])) if d[i] <= tol else (-1, tol + 1)


def spread_points(rng, n: int, tol: int, lo: int, hi: int) -> np.ndarray:
    """Up to n random integer points in lo..hi pairwise more than tol apart (the index's
    invariant), plus the range's corners."""
    pts = np.empty((n, 3), dtype=np.int64)
    k = 0
    cands = np.concatenate([np.array(list(product((lo, hi), repeat=3))),
                            rng.integers(lo, hi + 1, size=(20 * n, 3))])
    for c in cands:
        if k == 0 or np.abs(pts[:k] - c).max(axis=1).min() > tol:
            pts[k] = c
            k += 1
            if k >= n:
                break
    return pts[:k]


@pytest.mark.parametrize("tol,units_max,dense", [
    (0, 999, True), (1, 999, True), (3, 999, True), (6, 999, True),
    (0, 100, True), (1, 100, True), (6, 60, True), (0, 65535, False), (6, 65535, False),
])
def test_repeat_index_matches_brute_force(tol: int, units_max: int, dense: bool) -> None:
    rng = np.random.default_rng(tol * 1000 + units_max)
    index = RepeatIndex(tol, units_max)
    assert (index._dense is not None) == dense  # both code paths are exercised
    side = min(units_max, 12 * (tol + 1) + 10)  # crowded enough for many hits and ties
    stored = np.concatenate([spread_points(rng, 1500, tol, 0, side),
                             spread_points(rng, 30, tol, units_max - side, units_max)])
    keep = [0]
    for i in range(1, len(stored)):
        if np.abs(stored[keep] - stored[i]).max(axis=1).min() > tol:
            keep.append(i)
    stored = stored[keep]
    if units_max > 60:
        assert len(stored) > 1100  # past the coordinate table's first growth (1024 rows)
    queries = np.concatenate([rng.integers(0, side + 1, size=(3000, 3)),
                              rng.integers(units_max - side, units_max + 1, size=(300, 3)),
                              stored[:200],
                              np.array(list(product((0, units_max), repeat=3)))])
    qs = [tuple(int(v) for v in q) for q in queries]
    # before any insertion every query misses
    assert index.nearest(qs[:10]) == [(-1, tol + 1)] * 10
    half = len(stored) // 2
    for i, p in enumerate(stored[:half]):
        index.insert(tuple(int(v) for v in p), i)
    got = index.nearest(qs)
    want = [brute_nearest(stored[:half], q, tol) for q in qs]
    assert got == want
    for i, p in enumerate(stored[half:], start=half):
        index.insert(tuple(int(v) for v in p), i)
    got = index.nearest(qs)
    want = [brute_nearest(stored, q, tol) for q in qs]
    assert got == want
    hits = sum(g[0] >= 0 for g in got)
    assert hits > 300 and sum(g[1] == 0 for g in got) >= 200


def test_repeat_index_answers_an_empty_query_on_the_dense_table() -> None:
    index = RepeatIndex(3, 60)
    assert index._dense is not None
    index.insert((10, 10, 10), 0)
    assert index.nearest([]) == []


def test_repeat_index_answers_an_empty_query_on_the_block_hash() -> None:
    index = RepeatIndex(0, 65535)
    assert index._dense is None
    index.insert((10, 10, 10), 0)
    assert index.nearest([]) == []


@pytest.mark.parametrize("tol", [1, 3])
def test_repeat_index_ties_go_to_the_older_node(tol: int) -> None:
    for units_max in (999, 60, 65535):
        index = RepeatIndex(tol, units_max)
        a, b = (10, 10, 10), (10 + tol + 1, 10, 10)
        index.insert(b, 0)  # the older node is the one further along the axis
        index.insert(a, 1)
        # a point at distance <= tol from both, equally far
        mid = (10 + (tol + 1) // 2, 10, 10)
        if (tol + 1) % 2 == 0:
            assert index.nearest([mid]) == [(0, (tol + 1) // 2)]


def pairwise_min_chebyshev(pts: np.ndarray) -> int:
    best = np.iinfo(np.int64).max
    for i in range(0, len(pts), 256):
        block = pts[i:i + 256]
        d = np.abs(block[:, None, :] - pts[None, :, :]).max(axis=2)
        for j in range(len(block)):
            d[j, i + j] = best
        best = min(best, int(d.min()))
    return best


@pytest.mark.parametrize("tol,triad,k2", [(6, "variable", 1), (3, "variable", 1),
                                          (1, "variable", 10), (6, "fixed", 1)])
def test_stored_nodes_are_more_than_the_tolerance_apart(tol: int, triad: str, k2: float) -> None:
    world = BoxWorld(WALL)
    tree, final = drive(WALL_START, WALL_GOAL, world, units_max=WALL_U, repeat_tolerance=tol,
                        triad=triad, k1=1, k2=k2, max_nodes=100_000)
    assert final is not None
    assert len(tree) > 200 and tree.repeats > 0
    pts = tree.coords_array().astype(np.int64)
    assert pairwise_min_chebyshev(pts) > tol


# --- 8. pointer redirection and descendant revision -----------------------------------

def check_tree_invariants(tree: Tree) -> None:
    n = len(tree)
    step, tol = tree.config.step, tree.config.tolerance
    assert tree.parent[0] == -1 and tree.depth[0] == 0
    assert tree.coords(0) == tuple(int(v) for v in tree.root)
    for v in range(1, n):
        p = tree.parent[v]
        assert 0 <= p < n, v
        assert tree.depth[v] == tree.depth[p] + 1, (v, p)
        # an arc is one step to a successor, which is within tol of the node it repeats
        assert step - tol <= cheb(tree.coords(v), tree.coords(p)) <= step + tol, v
    # child lists agree with the parent pointers, each node listed exactly once
    listed = []
    for v in range(n):
        kids = children_of(tree, v)
        assert len(kids) <= n
        assert all(tree.parent[c] == v for c in kids), v
        listed.extend(kids)
    assert sorted(listed) == list(range(1, n))
    # no cycles: every node reaches the root within depth steps
    for v in range(n):
        u, hops = v, 0
        while u != 0:
            u = tree.parent[u]
            hops += 1
            assert hops <= n, f"cycle through {v}"
        assert hops == tree.depth[v]
    # every OPEN node has a live heap entry with its current f
    live = {(node) for f, h, node in tree.open
            if f == step * tree.depth[node] + tree.h[node]}
    for v in range(n):
        if tree.status[v] == OPEN:
            assert v in live, v


REDIRECT_CASES = {
    "greedy_tol0": dict(repeat_tolerance=0, k1=1, k2=100),
    "greedy_fixed": dict(triad="fixed", k1=1, k2=100),
    "balanced_tol3": dict(repeat_tolerance=3, k1=1, k2=1),
}


@pytest.mark.parametrize("case", sorted(REDIRECT_CASES))
def test_redirects_keep_the_tree_consistent(case: str) -> None:
    world = BoxWorld(WALL)
    tree, final = drive(WALL_START, WALL_GOAL, world, units_max=WALL_U,
                        max_nodes=100_000, **REDIRECT_CASES[case])
    assert final is not None
    assert tree.redirects > 0 and tree.revised > 0
    check_tree_invariants(tree)
    # the path's length is the final node's depth
    path = tree.path_to_root(final)
    assert len(path) == tree.depth[final] + 1


def test_search_reports_the_tree_counters() -> None:
    world = BoxWorld(WALL)
    cfg = dict(repeat_tolerance=0, k1=1, k2=100, units_max=WALL_U)
    tree, final = drive(WALL_START, WALL_GOAL, world, **cfg)
    res = run(WALL_START, WALL_GOAL, world, **cfg)
    s = res.stats
    assert (s.redirects, s.revised_descendants, s.repeats) == (tree.redirects, tree.revised,
                                                               tree.repeats)
    assert (s.nodes_generated, s.nodes_expanded, s.nodes_stored) == (tree.generated,
                                                                     tree.expanded, len(tree))
    assert s.redirects > 0 and s.revised_descendants > 0
    assert np.array_equal(res.path, tree.path_to_root(final)[::-1])


def test_redirect_of_a_closed_node_revises_its_subtree() -> None:
    """A hand-made case on the fixed lattice (tolerance 0, empty world): X = R + a + b + c is
    first reached by a detour of five arcs and expanded, then reached in three; X is
    redirected and its children's depth drops by two."""
    world = empty_world()
    cfg = SearchConfig(repeat_tolerance=0, k1=0, k2=1, triad="fixed", units_max=120)
    root = np.array([60, 60, 60])
    tree = Tree(root, (100, 80, 90), cfg, world.model)
    offs = expand_root(root, (100, 80, 90), triad="fixed", units_max=120)
    a = offs[0]
    b = next(v for v in offs if min(cheb(v, a), cheb(v, -a)) > 0)
    c = next(v for v in offs if min(cheb(v, w) for w in (a, -a, b, -b)) > 0)
    assert round(abs(np.linalg.det(np.array([a, b, c], dtype=float)))) > 0

    def node_at(q) -> int:
        q = tuple(int(v) for v in q)
        hits = [v for v in range(len(tree)) if tree.coords(v) == q]
        assert len(hits) == 1, q
        return hits[0]

    def close_and_expand(v: int) -> None:
        tree.status[v] = CLOSED  # as pop_best would
        tree.expand(v)

    assert tree.pop_best() == 0
    tree.expand(0)
    close_and_expand(node_at(root + a))                  # depth 2: R+2a, R+a+b, ...
    close_and_expand(node_at(root + 2 * a))              # depth 3: R+2a+b
    close_and_expand(node_at(root + 2 * a + b))          # depth 4: R+2a+b+c
    close_and_expand(node_at(root + 2 * a + b + c))      # depth 5: X = R+a+b+c
    x = node_at(root + a + b + c)
    assert tree.depth[x] == 5
    close_and_expand(x)
    kids = children_of(tree, x)
    assert kids and all(tree.depth[k] == 6 for k in kids)
    assert tree.redirects == 0 and tree.revised == 0
    shortcut = node_at(root + a + b)
    assert tree.depth[shortcut] == 2
    close_and_expand(shortcut)                           # + c reaches X at depth 3
    assert tree.redirects == 1
    assert tree.parent[x] == shortcut and tree.depth[x] == 3
    assert x in children_of(tree, shortcut)
    assert x not in children_of(tree, node_at(root + 2 * a + b + c))
    assert tree.revised == len(kids)
    assert all(tree.depth[k] == 4 for k in kids)
    check_tree_invariants(tree)
    # X is CLOSED and stays so: it never comes off OPEN again
    popped = []
    while (v := tree.pop_best()) is not None:
        popped.append(v)
    assert x not in popped and set(kids) <= set(popped)


# --- 9. determinism -----------------------------------------------------------------------

def _comparable(res: SearchResult) -> dict:
    d = res.stats.to_dict()
    for k in ("wall_time_s", "nodes_per_second"):
        d.pop(k)
    return d


@pytest.mark.parametrize("cfg", [{}, {"k1": 1, "k2": 1, "repeat_tolerance": 3},
                                 {"triad": "fixed", "repeat_tolerance": 0}])
def test_search_is_deterministic(cfg: dict) -> None:
    world = BoxWorld(WALL + [((95, 60, 30), (105, 120, 90))])
    a = run(WALL_START, WALL_GOAL, world, units_max=WALL_U, **cfg)
    b = run(WALL_START, WALL_GOAL, BoxWorld(WALL + [((95, 60, 30), (105, 120, 90))]),
            units_max=WALL_U, **cfg)
    assert a.status is b.status is Status.SOLVED
    assert np.array_equal(a.path, b.path)
    assert _comparable(a) == _comparable(b)


# --- 10. the tolerance -------------------------------------------------------------------

def test_default_tolerance_needs_far_fewer_nodes_than_exact_repeats() -> None:
    world = BoxWorld(WALL)
    coarse = run(WALL_START, WALL_GOAL, world, units_max=WALL_U)  # tolerance step − 1
    exact = run(WALL_START, WALL_GOAL, world, units_max=WALL_U, repeat_tolerance=0,
                max_nodes=50_000)
    assert coarse.status is Status.SOLVED
    assert exact.status in (Status.SOLVED, Status.NODE_LIMIT)
    assert 2 * coarse.stats.nodes_generated < exact.stats.nodes_generated
    assert coarse.stats.nodes_stored < exact.stats.nodes_stored


# --- 11. the compiled C-space model against the independent double ----------------------

@pytest.mark.parametrize("seed", range(3))
def test_cspace_kernel_model_agrees_with_the_independent_double(seed: int) -> None:
    from ma2k_bus.world.collision import CertifiedMotionValidator
    rng = np.random.default_rng(seed)
    world = random_box_world(rng, 120, n_boxes=30, size=(5, 30))
    q = rng.uniform(-5, 125, size=(2000, 3))
    np.testing.assert_allclose(world.model.clearance(q), world.clearance(q), rtol=0, atol=1e-12)
    a = rng.integers(0, 121, size=(600, 3)).astype(float)
    b = np.clip(a + rng.integers(-25, 26, size=(600, 3)), 0, 120)
    exact = world.motion_free(a, b)
    certified = CertifiedMotionValidator(world.model).free(a, b)
    assert not (certified & ~exact).any()  # certification never passes a colliding motion
    # and passes all but motions that graze a box closer than the certification's piece
    assert (certified == exact).mean() > 0.99
    assert exact.sum() > 100 and (~exact).sum() > 100


def test_stop_condition_is_polled_on_time_across_the_trees_growth() -> None:
    """The compiled loop stops before an expansion that might not fit, the tree grows, and
    the loop goes on with what was left of its budget, not with a new one."""
    stop = StopAfter(3, Status.ABORTED)
    res = run(WALL_START, WALL_GOAL, BoxWorld(WALL), should_stop=stop, poll_every=400,
              units_max=WALL_U, k1=0, k2=0)  # breadth first: thousands of nodes
    assert res.status is Status.ABORTED and stop.seen == 3
    assert res.stats.nodes_stored > 1024  # the tree grew past its first room on the way
    assert res.stats.nodes_expanded == 3 * 400
