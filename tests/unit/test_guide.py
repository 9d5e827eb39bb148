"""The guide grid (distance "grid"): its field against an independent Dijkstra, its bound,
and the search it guides."""

from __future__ import annotations

import heapq
from itertools import product

import numpy as np
import pytest

from ma2k_bus.errors import ConfigError
from ma2k_bus.search import SearchConfig, Tree, search
from ma2k_bus.search.compiled import kernel
from search_doubles import BoxWorld, shell

UMAX = 200
# a wall across the first joint with a window at the top of the second: from one side to
# the other the straight line is blocked, and the way round goes through the window
WALL = BoxWorld([((90.5, -1.0, -1.0), (110.5, 150.5, 201.0))])
START, GOAL = (40, 40, 100), (160, 40, 100)


def reference_field(world: BoxWorld, s: int, n: int, target: tuple[int, int, int]) -> np.ndarray:
    """The field computed here from the world's own exact checks (not the kernel's): grid
    points i·s, 26 neighbours, an edge where both ends are free and the motion is free,
    seeded at the nearest grid points the target sees (its cell's corners, or wider)."""
    pts = np.array(list(product(range(n), repeat=3)), dtype=np.float64) * s
    free = world.clearance(pts) >= 0
    field = np.full(n ** 3, np.inf)
    heap: list[tuple[float, int]] = []
    c = [min(v // s, n - 1) for v in target]
    for w in range(1, 4):
        for i, j, k in product(*(range(max(0, c[a] - w + 1), min(n, c[a] + w + 1)) for a in range(3))):
            m = (i * n + j) * n + k
            if field[m] < np.inf or not free[m]:
                continue
            if world.motion_free(pts[m], np.array(target, dtype=np.float64))[0]:
                field[m] = float(max(abs(target[0] - i * s), abs(target[1] - j * s), abs(target[2] - k * s)))
                heapq.heappush(heap, (field[m], m))
        if heap:
            break
    done = np.zeros(n ** 3, dtype=bool)
    while heap:
        d, m = heapq.heappop(heap)
        if done[m]:
            continue
        done[m] = True
        i, j, k = m // (n * n), (m // n) % n, m % n
        for di, dj, dk in product((-1, 0, 1), repeat=3):
            a, b, e = i + di, j + dj, k + dk
            if (di, dj, dk) == (0, 0, 0) or not (0 <= a < n and 0 <= b < n and 0 <= e < n):
                continue
            o = (a * n + b) * n + e
            if done[o] or not free[o] or d + s >= field[o]:
                continue
            if world.motion_free(pts[m], pts[o])[0]:
                field[o] = d + s
                heapq.heappush(heap, (d + s, o))
    return field


@pytest.mark.parametrize("s, target, walled", [(20, GOAL, True), (25, START, True), (40, (199, 0, 7), False)])
def test_the_field_is_the_shortest_free_route_of_the_grid(s: int, target: tuple[int, int, int],
                                                         walled: bool) -> None:
    k = kernel()
    n = UMAX // s + 1
    field, calls = k.guide_field(*WALL.model.kernel_model, s, n, *target, *target, 10 ** 9)
    expected = reference_field(WALL, s, n, target)
    assert np.array_equal(np.isfinite(field), np.isfinite(expected))
    assert np.array_equal(field[np.isfinite(field)], expected[np.isfinite(expected)])
    assert 0 < calls <= n ** 3 + 1
    assert np.isinf(field).any() == walled  # grid points inside the wall (none at spacing 40)


def test_routes_beyond_the_root_and_a_margin_get_that_bound() -> None:
    k = kernel()
    s, n = 20, UMAX // 20 + 1
    full, all_calls = k.guide_field(*WALL.model.kernel_model, s, n, *GOAL, *GOAL, 10 ** 9)
    bounded, calls = k.guide_field(*WALL.model.kernel_model, s, n, *GOAL, *GOAL, 2 * s)
    limit = bounded.max()
    assert np.isfinite(limit) and limit < full[np.isfinite(full)].max()
    near = full <= limit  # worked out: the same lengths; the rest: the bound, below their own
    assert np.array_equal(bounded[near & (bounded < limit)], full[near & (bounded < limit)])
    assert np.all(bounded[~near] == limit) and np.all(full[~near] > limit)
    assert calls < all_calls


def straight_and_grid(start, goal, world, **cfg):
    return [search(start, goal, config=SearchConfig(units_max=UMAX, distance=d, guide_spacing=20, **cfg),
                   model=world.model) for d in ("straight", "grid")]


@pytest.mark.parametrize("k1, k2", [(1.0, 100.0), (1.0, 1.668), (0.0, 1.0)])
def test_the_grid_takes_the_search_round_the_wall_with_fewer_nodes(k1: float, k2: float) -> None:
    straight, grid = straight_and_grid(START, GOAL, WALL, k1=k1, k2=k2)
    assert straight.solved and grid.solved
    assert grid.stats.nodes_generated < straight.stats.nodes_generated
    path = grid.path.astype(np.float64)
    assert np.all(WALL.clearance(path) >= 0)
    assert np.all(WALL.motion_free(path[:-1], path[1:]))
    assert path[:, 1].max() > 150.5  # through the window


def test_the_grid_heuristic_is_near_the_straight_one_in_open_space_and_more_behind_the_wall() -> None:
    cfg = dict(k1=0.0, k2=1.0, units_max=UMAX, guide_spacing=20)
    straight = Tree(START, GOAL, SearchConfig(**cfg), WALL.model)
    grid = Tree(START, GOAL, SearchConfig(distance="grid", **cfg), WALL.model)
    assert grid.heuristic(GOAL) == straight.heuristic(GOAL) == 0.0
    for q in [(150, 40, 100), (140, 60, 90), (170, 10, 130)]:  # the goal's side: nothing in between
        # never below the straight distance, above it by at most the grid's detour
        assert straight.heuristic(q) <= grid.heuristic(q) <= straight.heuristic(q) + 20
    # the start's side: the route through the window is longer than the straight line
    assert grid.heuristic(START) > straight.heuristic(START) + 100


def test_a_target_no_grid_point_sees_leaves_the_straight_distance() -> None:
    cfg = dict(units_max=UMAX, guide_spacing=20, k1=0.0, k2=1.0)
    inside = BoxWorld([((130.5, 10.5, 70.5), (190.5, 70.5, 130.5))])  # GOAL inside the box
    grid = Tree(START, GOAL, SearchConfig(distance="grid", **cfg), inside.model)
    straight = Tree(START, GOAL, SearchConfig(**cfg), inside.model)
    for q in [START, (60, 100, 50), (125, 40, 100)]:
        assert grid.heuristic(q) == pytest.approx(straight.heuristic(q))
    info = grid.guide_info()
    assert info == {"spacing": 20, "clearances": info["clearances"], "sees_target": False}
    assert info["clearances"] > 0
    assert straight.guide_info() is None
    assert Tree(START, GOAL, SearchConfig(distance="grid", **cfg), WALL.model).guide_info()["sees_target"]


def test_outside_a_sealed_target_the_grid_adds_one_constant_to_the_straight_distance() -> None:
    cfg = dict(units_max=UMAX, guide_spacing=20, k1=0.0, k2=1.0)
    sealed = BoxWorld(shell(GOAL, 25.0, 10.0))  # the goal's grid points are inside the cavity
    grid = Tree(START, GOAL, SearchConfig(distance="grid", **cfg), sealed.model)
    straight = Tree(START, GOAL, SearchConfig(**cfg), sealed.model)
    extra = {round(grid.heuristic(q) - straight.heuristic(q), 9)
             for q in [START, (60, 100, 50), (20, 180, 190), (100, 100, 100)]}
    assert len(extra) == 1 and extra.pop() > 0  # the same order as the straight distance's
    assert search(START, GOAL, config=SearchConfig(distance="grid", max_nodes=200_000, **cfg),
                  model=sealed.model).status.value == "no_path"


@pytest.mark.parametrize("kwargs", [{"distance": "manhattan"}, {"distance": None}, {"guide_spacing": 7},
                                    {"guide_spacing": 1000}, {"guide_spacing": 48.0},
                                    {"guide_spacing": True}])
def test_config_rejects_a_bad_distance_or_spacing(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        SearchConfig(**kwargs)
