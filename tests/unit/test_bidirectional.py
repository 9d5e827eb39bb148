"""The bidirectional core: opposite index, configuration, the lockstep reference run."""

from __future__ import annotations

import numpy as np
import pytest

from ma2k_bus.arm import ik_nearest, load_arm
from ma2k_bus.errors import ConfigError
from ma2k_bus.microsteps import micro_steps
from ma2k_bus.planner import to_units
from ma2k_bus.search import SearchConfig, Status
from ma2k_bus.search.bidirectional import (BiConfig, OppositeIndex, Searcher, X, join_halves,
                                           run_lockstep)
from ma2k_bus.world import CertifiedMotionValidator, WristCentreModel, load_scenario


def task(name: str):
    arm = load_arm()
    sc = load_scenario(name)
    sq = ik_nearest(arm, sc.start, arm.units_to_rad(np.array(arm.park_units))).q
    gq = ik_nearest(arm, sc.goal, sq).q
    su, gu = to_units(arm, sq), to_units(arm, gq)
    states = WristCentreModel(arm, sc.world)
    return su, gu, states, CertifiedMotionValidator(states)


@pytest.mark.parametrize("seed", range(5))
def test_opposite_index_agrees_with_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.integers(0, 1000, (400, 3))
    g = rng.uniform(0, 500, 400)
    index = OppositeIndex()
    for chunk in np.array_split(np.arange(400), 7):
        index.add(pts[chunk], g[chunk])
    # most points have a coarse cell of their own: the cells' records grew past their first
    from ma2k_bus.search.bidirectional import _RECORDS
    from ma2k_bus.search.compiled import kernel
    assert index._opp[6][kernel().ON_OCC_OPP] > 4 * _RECORDS
    for q in rng.integers(0, 1000, (200, 3)).tolist():
        d = np.abs(pts - q).max(axis=1)
        want = int(np.flatnonzero(d == d.min())[0])  # ties: the older node
        got, dist, gg = index.nearest(tuple(q))
        assert (got, dist, gg) == (want, int(d[want]), g[want])
        # any hint, near or far, gives the same answer
        for hint in (want, int(d.argmax()), int(rng.integers(0, 400))):
            assert index.nearest(tuple(q), hint) == (want, int(d[want]), g[want])


@pytest.mark.parametrize("seed, units_max", [(0, 999), (1, 999), (2, 700), (3, 700)])
def test_opposite_index_agrees_with_brute_force_in_dense_clusters(seed: int, units_max: int) -> None:
    """Trees are dense where they grow: thousands of nodes a few units apart, queried from
    near (the cells around a point) and from far (the occupied super cells), on and off the
    fine, coarse and super cells' borders (multiples of 8, 32 and 128 units); a range of
    700 units has 22 coarse cells per axis, so its last super cells are not full."""
    rng = np.random.default_rng(100 + seed)
    top = units_max
    centres = rng.integers(40, top - 40, (6, 3))
    pts = np.clip(np.vstack([c + rng.integers(-45, 46, (500, 3)) for c in centres]), 0, top)
    pts = np.vstack([pts, pts[:50]])  # repeated points: ties on the older node
    g = rng.uniform(0, 500, len(pts))
    index = OppositeIndex(units_max)
    for chunk in np.array_split(np.arange(len(pts)), 23):
        index.add(pts[chunk], g[chunk])
    near = centres[rng.integers(0, 6, 150)] + rng.integers(-80, 81, (150, 3))
    borders = (rng.integers(0, top // 32, (60, 3)) * 32) + rng.integers(-1, 2, (60, 3)) * rng.integers(0, 9, (60, 1))
    far = rng.integers(0, top + 1, (60, 3))
    for q in np.clip(np.vstack([near, borders, far]), 0, top).tolist():
        d = np.abs(pts - q).max(axis=1)
        want = int(np.flatnonzero(d == d.min())[0])
        for hint in (-1, want, int(d.argmax()), int(rng.integers(0, len(pts)))):
            assert index.nearest(tuple(q), hint) == (want, int(d[want]), g[want]), (q, hint)


def test_opposite_index_hint_keeps_ties_on_the_older_node() -> None:
    index = OppositeIndex()
    pts = np.array([[0, 0, 0]] * 40 + [[100, 100, 100], [90, 100, 100], [110, 100, 100]])
    index.add(pts, np.arange(len(pts), dtype=float))
    # (100, 100, 110) is 10 from the last three; the hint is the youngest of them
    assert index.nearest((100, 100, 110), len(pts) - 1) == (40, 10, 40.0)
    assert index.nearest((100, 100, 110)) == (40, 10, 40.0)


def test_opposite_index_small_and_empty_batches() -> None:
    index = OppositeIndex()
    index.add(np.array([[10, 10, 10]]), [0.0])
    index.add(np.zeros((0, 3), dtype=int), [])
    assert index.nearest((12, 9, 10)) == (0, 2, 0.0)
    assert len(index) == 1


@pytest.mark.parametrize("kwargs, name", [
    (dict(k3=-1.0), "k3"), (dict(k4=float("nan")), "k4"), (dict(k5=0), "k5"),
    (dict(k5=True), "k5"), (dict(meet_tolerance=14), "meet_tolerance"),
])
def test_biconfig_rejects_bad_parameters(kwargs, name) -> None:
    with pytest.raises(ConfigError, match=name):
        BiConfig(**kwargs)


def test_searcher_rejects_an_unknown_role() -> None:
    su, gu, states, motions = task("one-wall")
    with pytest.raises(ConfigError, match="role"):
        Searcher("Z", su[:3], gu[:3], BiConfig(), states)


def test_join_halves_shares_the_meeting_point_once() -> None:
    hx = np.array([[0, 0, 0], [7, 0, 0]])
    hy = np.array([[20, 0, 0], [14, 0, 0], [7, 0, 0]])
    np.testing.assert_array_equal(join_halves(hx, hy), [[0, 0, 0], [7, 0, 0], [14, 0, 0], [20, 0, 0]])
    hy2 = np.array([[20, 0, 0], [12, 0, 0]])
    assert len(join_halves(hx, hy2)) == 4


@pytest.mark.parametrize("name", ["one-wall", "three-obstacles"])
def test_lockstep_solves_with_a_free_continuous_path(name: str) -> None:
    su, gu, states, motions = task(name)
    cfg = BiConfig(search=SearchConfig(k1=1.0, k2=100.0), k3=100.0, k4=1.0, k5=4)
    r = run_lockstep(su[:3], gu[:3], config=cfg, model=states)
    assert r.status is Status.SOLVED
    assert tuple(r.path[0]) == tuple(su[:3]) and tuple(r.path[-1]) == tuple(gu[:3])
    np.testing.assert_array_equal(r.half_x[0], su[:3])
    np.testing.assert_array_equal(r.half_y[0], gu[:3])
    assert r.nodes_x > 0 and r.nodes_y > 0 and r.batches == 2 * r.rounds
    steps = micro_steps(r.path, su, gu, 7)
    assert np.abs(np.diff(steps, axis=0)).max() <= 7
    arm_steps = steps[:, :3].astype(float)
    assert motions.free(arm_steps[:-1], arm_steps[1:]).all()


def test_lockstep_is_deterministic() -> None:
    su, gu, states, motions = task("two-obstacles")
    cfg = BiConfig(search=SearchConfig(k1=1.0, k2=100.0), k3=1.0, k4=100.0, k5=4)
    runs = [run_lockstep(su[:3], gu[:3], config=cfg, model=states) for _ in range(2)]
    a, b = runs
    assert (a.nodes_x, a.nodes_y, a.rounds, a.meeting) == (b.nodes_x, b.nodes_y, b.rounds, b.meeting)
    np.testing.assert_array_equal(a.path, b.path)


def test_batches_carry_every_generated_node_once() -> None:
    su, gu, states, motions = task("one-wall")
    s = Searcher(X, su[:3], gu[:3], BiConfig(), states)
    total = len(s.take_batch())           # the root
    for _ in range(5):
        s.run_round()
        total += len(s.take_batch())
    assert total == len(s)
    assert len(s.take_batch()) == 0       # nothing new: an empty batch


def test_node_limit_ends_the_lockstep_run() -> None:
    su, gu, states, motions = task("three-obstacles")
    cfg = BiConfig(search=SearchConfig(max_nodes=200), k5=4)
    r = run_lockstep(su[:3], gu[:3], config=cfg, model=states)
    assert r.status is Status.NODE_LIMIT and len(r.path) == 0


def test_parallelisation_factors() -> None:
    from ma2k_bus.search.outcome import parallelisation_factors
    assert parallelisation_factors(100, 100, 40, 40) == (1.0, 1.0)
    assert parallelisation_factors(200, 0, 80, 0) == (0.5, 0.0)
    c, l = parallelisation_factors(300, 100, 60, 20)
    assert c == pytest.approx(400 / 600) and l == pytest.approx(0.5)
    assert parallelisation_factors(0, 0, 0, 0) == (None, None)


@pytest.mark.parametrize("rounds", [6, 60])
def test_each_node_knows_its_nearest_opposite_node(rounds) -> None:
    """Every OPEN node's nearest opposite node is kept up to date by the batches, also
    after many rounds, when coarse cells have had all their OPEN nodes closed and been
    taken up again (the batches look only into cells that hold OPEN nodes now)."""
    su, gu, states, motions = task("one-wall")
    cfg = BiConfig(k3=1.0, k4=1.0, k5=4)
    sx = Searcher(X, su[:3], gu[:3], cfg, states)
    from ma2k_bus.search.bidirectional import Y
    sy = Searcher(Y, gu[:3], su[:3], cfg, states)
    for _ in range(rounds):
        sx.run_round()
        sy.run_round()
        bx, by = sx.take_batch(), sy.take_batch()
        sx.receive(by)
        sy.receive(bx)
    opp = sy.coords_array().astype(np.int64)
    status = sx.status
    open_nodes = np.flatnonzero(status == 1).tolist()
    assert len(open_nodes) > 20
    for node in open_nodes:
        coords, dist, g = sx.nearest_opposite(node)
        q = np.array(sx.coords(node))
        d = np.abs(opp - q).max(axis=1)
        assert dist == d.min()
        assert coords in {tuple(r) for r in opp[d == d.min()].tolist()} | {tuple(gu[:3])}


@pytest.mark.parametrize("name", ["one-wall", "three-obstacles"])
def test_without_the_opposite_terms_each_side_grows_the_sequential_tree(name: str) -> None:
    """K3 = K4 = 0: the batches, the nearest-opposite queries and OPEN's re-evaluation all
    run, and change nothing of either tree: each side grows, node for node, the sequential
    search's tree from its own root (what ``ma2k bench kernel``'s "same trees" compares)."""
    from ma2k_bus.search import Tree
    from ma2k_bus.search.bidirectional import Y
    from ma2k_bus.search.compiled import kernel
    k = kernel()
    su, gu, states, motions = task(name)
    search = SearchConfig(k1=1.0, k2=100.0)
    cfg = BiConfig(search=search, k3=0.0, k4=0.0, k5=4)
    sides = [Searcher(X, su[:3], gu[:3], cfg, states), Searcher(Y, gu[:3], su[:3], cfg, states)]
    batches = None
    for _ in range(40):
        if batches is not None:
            sides[0].receive(batches[1])
            sides[1].receive(batches[0])
        ends = [s.run_round() for s in sides]
        batches = [s.take_batch() for s in sides]
        assert ends == [None, None]
    assert min(len(b) for b in batches) > 0
    assert min(s._opp[6][k.ON_OPP] for s in sides) > 100  # opposite nodes taken in, both ways
    for side, root, target in ((sides[0], su, gu), (sides[1], gu, su)):
        tree = Tree(root[:3], target[:3], search, states)
        assert tree.run(side.expanded) == k.RUNNING  # the budget ran out
        assert (tree.expanded, tree.generated, len(tree)) == (side.expanded, side.generated, len(side))
        np.testing.assert_array_equal(tree.coords_array(), side.coords_array())
        np.testing.assert_array_equal(tree.parent, side.parent)
        np.testing.assert_array_equal(tree.depth, side.depth)
        np.testing.assert_array_equal(tree.status, side.status)


def test_lockstep_stops_when_told_to_after_a_whole_round() -> None:
    su, gu, states, motions = task("three-obstacles")
    cfg = BiConfig(search=SearchConfig(k1=1.0, k2=100.0), k3=1.0, k4=100.0, k5=4)
    polls = []

    def stop_on_the_third_poll() -> Status | None:
        polls.append(1)
        return Status.TIME_LIMIT if len(polls) == 3 else None
    r = run_lockstep(su[:3], gu[:3], config=cfg, model=states,
                     should_stop=stop_on_the_third_poll, poll_every=1)
    assert r.status is Status.TIME_LIMIT and r.rounds == 3 and len(r.path) == 0
    assert r.expanded_x == r.expanded_y == 3 * cfg.k5
    polls.clear()
    r = run_lockstep(su[:3], gu[:3], config=cfg, model=states,
                     should_stop=stop_on_the_third_poll, poll_every=5)  # the compiled loop in between
    assert r.status is Status.TIME_LIMIT and r.rounds == 15
    assert r.expanded_x == r.expanded_y == 15 * cfg.k5


def test_lockstep_reports_each_sides_counters() -> None:
    su, gu, states, motions = task("two-obstacles")
    r = run_lockstep(su[:3], gu[:3], config=BiConfig(k5=4), model=states)
    assert r.status is Status.SOLVED and r.stats_x is not None and r.stats_y is not None
    assert (r.stats_x.nodes_generated, r.stats_y.nodes_generated) == (r.nodes_x, r.nodes_y)
    assert (r.stats_x.nodes_expanded, r.stats_y.nodes_expanded) == (r.expanded_x, r.expanded_y)
    assert r.stats_x.repeats > 0 and r.stats_x.nodes_stored > 0


@pytest.mark.parametrize("bad", [[[5, 5, 61]], [[5, 5, 5], [65535, 0, 0]]])
def test_a_batch_outside_the_arms_range_is_refused_before_the_kernel_sees_it(bad) -> None:
    """The wire allows references up to 65535; a searcher's index covers its arm's range
    only, and an authentic peer's batch outside it is refused, the tree left as it was."""
    from ma2k_bus.search.bidirectional import NodeBatch
    from ma2k_bus.world.collision import CSpaceBoxes
    boxes = CSpaceBoxes([((20, 0, 0), (24, 40, 30))])
    side = Searcher("X", (5, 5, 5), (40, 20, 10), BiConfig(search=SearchConfig(units_max=60)), boxes)
    from ma2k_bus.search.compiled import kernel
    side.run_round()
    received = lambda: int(side._opp[6][kernel().ON_OPP])  # noqa: E731  (opposite nodes held)
    before = (len(side), side.generated, received())
    coords = np.array(bad, dtype=np.int32)
    with pytest.raises(ConfigError, match="outside this arm's range 0..60"):
        side.receive(NodeBatch(coords, np.zeros(len(coords))))
    assert (len(side), side.generated, received()) == before
    side.receive(NodeBatch(np.array([[40, 20, 11]], dtype=np.int32), np.zeros(1)))  # in range: taken
    assert received() == before[2] + 1
