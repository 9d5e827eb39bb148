"""Path shortcutting (``ma2k_bus.search.shortcut``) against the C-space box doubles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ma2k_bus.search import SearchConfig, search
from ma2k_bus.search.astar import arc_points
from ma2k_bus.search.shortcut import path_cost, shortcut

from ma2k_bus.world.collision import CertifiedMotionValidator

from search_doubles import BoxWorld, empty_world, random_box_world, random_free_point

STEP = 7


def staircase(a: tuple[int, int, int], n: int) -> np.ndarray:
    """n arcs of one step alternating along w and s: free, but twice as long as need be."""
    pts = [a]
    for k in range(n):
        w, s, e = pts[-1]
        pts.append((w + STEP, s, e) if k % 2 == 0 else (w, s + STEP, e))
    return np.array(pts, dtype=np.int64)


def checker(world: BoxWorld) -> CertifiedMotionValidator:
    """The shortcut's arc check under the world's compiled model (the double's own
    analytic motion test and dense sampling check its results, independently)."""
    return CertifiedMotionValidator(world.model)


def audit(world: BoxWorld, route: np.ndarray) -> None:
    """Every micro-step the route will make avoids every box (naive dense sampling)."""
    for a, b in zip(route[:-1].tolist(), route[1:].tolist()):
        pts = [tuple(a)] + arc_points(tuple(a), tuple(b), STEP)
        for p, q in zip(pts[:-1], pts[1:]):
            assert not world.segment_hits_by_sampling(p, q), f"micro-step {p} -> {q} hits a box"


def test_path_cost_counts_micro_steps() -> None:
    assert path_cost([[0, 0, 0]], STEP) == 0
    assert path_cost([[0, 0, 0], [7, 0, 0]], STEP) == 1
    assert path_cost([[0, 0, 0], [8, 3, 0]], STEP) == 2
    assert path_cost([[0, 0, 0], [0, 0, 70], [0, 0, 70], [1, 1, 71]], STEP) == 10 + 0 + 1


def test_free_space_staircase_becomes_one_arc() -> None:
    world = empty_world()
    path = staircase((100, 100, 100), 20)
    route = shortcut(path, step=STEP, motions=checker(world))
    assert route.tolist() == [path[0].tolist(), path[-1].tolist()]
    assert path_cost(route, STEP) == 10 < path_cost(path, STEP) == 20


def test_the_route_goes_round_a_box_and_never_through_it() -> None:
    # an L-shaped path round the corner of a box: the straight line from end to end is blocked
    world = BoxWorld([((120, 120, 0), (300, 300, 999))])
    path = np.array([(100, 100 + STEP * k, 100) for k in range(40)]
                    + [(100 + STEP * k, 100 + STEP * 39, 100) for k in range(1, 40)], dtype=np.int64)
    assert not world.motion_free(path[:1], path[-1:])[0]
    route = shortcut(path, step=STEP, motions=checker(world))
    assert route[0].tolist() == path[0].tolist() and route[-1].tolist() == path[-1].tolist()
    assert len(route) >= 3  # it had to keep a corner
    assert path_cost(route, STEP) < path_cost(path, STEP)
    audit(world, route)


def test_short_paths_come_back_unchanged() -> None:
    world = empty_world()
    for path in ([[5, 5, 5]], [[5, 5, 5], [12, 5, 5]]):
        assert shortcut(np.array(path), step=STEP, motions=checker(world)).tolist() == path


def test_a_path_already_straight_is_kept() -> None:
    world = empty_world()
    path = np.array([(10 + STEP * k, 20, 30) for k in range(10)])
    route = shortcut(path, step=STEP, motions=checker(world))
    assert path_cost(route, STEP) == path_cost(path, STEP) == 9
    assert route[0].tolist() == [10, 20, 30] and route[-1].tolist() == path[-1].tolist()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_search_paths_in_random_worlds_shorten_and_stay_free(seed: int) -> None:
    rng = np.random.default_rng(seed)
    world = random_box_world(rng, 300, 12, size=(10, 60))
    a = random_free_point(rng, world, 300, margin=5)
    b = random_free_point(rng, world, 300, margin=5)
    r = search(a, b, config=SearchConfig(k1=1.0, k2=100.0, units_max=300, max_nodes=20_000),
               model=world.model)
    if not r.solved:
        return
    path = r.path if np.array_equal(r.path[-1], b) else np.vstack([r.path, b[None]])
    route = shortcut(path, step=STEP, motions=checker(world))
    assert route[0].tolist() == a.tolist() and route[-1].tolist() == b.tolist()
    assert path_cost(route, STEP) <= path_cost(path, STEP)
    audit(world, route)
    again = shortcut(path, step=STEP, motions=checker(world))
    assert again.tolist() == route.tolist()  # deterministic


@pytest.mark.parametrize("passes", [1, 2, 4])
def test_more_passes_never_cost_more(passes: int) -> None:
    world = BoxWorld([((120, 120, 0), (300, 300, 999))])
    path = np.array([(100, 100 + STEP * k, 100 + k) for k in range(40)]
                    + [(100 + STEP * k, 100 + STEP * 39, 139) for k in range(1, 40)], dtype=np.int64)
    one = path_cost(shortcut(path, step=STEP, motions=checker(world), passes=1), STEP)
    more = path_cost(shortcut(path, step=STEP, motions=checker(world), passes=passes), STEP)
    assert more <= one < path_cost(path, STEP)
