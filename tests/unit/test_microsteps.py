"""micro_steps() and check_micro_steps() on hand-built paths (pure, fast).

The rules (microsteps.py, SPEC §2–§3): the first micro-step is the start, the last the goal;
no joint moves more than the amplitude between consecutive micro-steps; waist/shoulder/elbow
follow the path node by node, arcs longer than the amplitude split into equal rounded parts,
the final gap to the goal closed the same way; the wrist joints' total change is spread evenly
over all micro-steps (rounded), forcing extra micro-steps when it would need increments above
the amplitude.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ma2k_bus.errors import ConfigError
from ma2k_bus.microsteps import check_micro_steps, micro_steps


# --- independent helpers -------------------------------------------------------------------

def increments(steps: np.ndarray) -> np.ndarray:
    """The amplitude of every micro-step: max over the six joints of |difference|."""
    return np.abs(np.diff(steps.astype(np.int64), axis=0)).max(axis=1)


def assert_wrist_even(steps: np.ndarray, start: np.ndarray, goal: np.ndarray) -> None:
    """Each wrist column k is the linear interpolation start → goal at k / n, rounded: within
    half a unit of the exact value (integer arithmetic, no float ties), and every increment is
    floor or ceil of delta / n."""
    n = len(steps) - 1
    for col in range(3, 6):
        s, d = int(start[col]), int(goal[col]) - int(start[col])
        w = steps[:, col].astype(np.int64)
        if n == 0:
            assert d == 0 and w[0] == s
            continue
        k = np.arange(n + 1, dtype=np.int64)
        # |w - (s + d k / n)| <= 1/2   <=>   2 |w n - s n - d k| <= n
        assert np.all(2 * np.abs(w * n - s * n - d * k) <= n), (col, w.tolist())
        inc = np.diff(w)
        lo, hi = d // n, -((-d) // n)
        assert np.all((inc == lo) | (inc == hi)), (col, inc.tolist())


def assert_path_followed(steps: np.ndarray, path: np.ndarray, goal: np.ndarray) -> None:
    """The path's nodes, then the goal's arm joints, appear in order among the micro-steps'
    waist/shoulder/elbow columns."""
    arm = steps[:, :3].tolist()
    want = [list(p) for p in path] + [list(goal[:3])]
    i = 0
    for node in want:
        while i < len(arm) and arm[i] != node:
            i += 1
        assert i < len(arm), f"node {node} of the path is not among the micro-steps in order"


def assert_well_formed(steps: np.ndarray, path, start, goal, step: int) -> None:
    path = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    start = np.asarray(start, dtype=np.int64)
    goal = np.asarray(goal, dtype=np.int64)
    assert steps.ndim == 2 and steps.shape[1] == 6
    assert np.issubdtype(steps.dtype, np.integer)
    assert len(steps) >= 2
    assert steps[0].tolist() == start.tolist()
    assert steps[-1].tolist() == goal.tolist()
    assert increments(steps).max() <= step
    assert steps.min() >= 0 and steps.max() <= 999
    assert_path_followed(steps, path, goal)
    assert_wrist_even(steps, start, goal)
    assert check_micro_steps(steps, start=start, goal=goal, step=step) is None


# --- hand-built paths ----------------------------------------------------------------------

STEP = 7
WRIST = [500, 500, 500]


def full(arm, wrist=WRIST) -> np.ndarray:
    return np.array(list(arm) + list(wrist), dtype=np.int64)


def test_simple_path_ends_and_amplitude():
    path = [[100, 200, 300], [107, 200, 300], [114, 205, 300], [121, 210, 303]]
    start, goal = full(path[0]), full(path[-1])
    steps = micro_steps(path, start, goal, STEP)
    assert_well_formed(steps, path, start, goal, STEP)
    # every arc is within the amplitude and the wrist is still: the micro-steps are the path
    assert steps[:, :3].tolist() == path
    assert (steps[:, 3:] == 500).all()


def test_integer_dtype():
    path = [[0, 0, 0], [7, 7, 7]]
    steps = micro_steps(path, full(path[0]), full(path[-1]), STEP)
    assert np.issubdtype(steps.dtype, np.integer)
    assert steps.shape == (2, 6)


def test_long_arc_is_split_into_equal_rounded_parts():
    path = [[0, 0, 0], [20, 0, 0]]
    steps = micro_steps(path, full(path[0]), full(path[-1]), STEP)
    # ceil(20 / 7) = 3 parts: 20/3 = 6.67 -> 7, 13.33 -> 13
    assert steps[:, 0].tolist() == [0, 7, 13, 20]
    assert (steps[:, 1:3] == 0).all()
    assert increments(steps).max() <= STEP


def test_long_diagonal_arc_split():
    path = [[10, 50, 90], [24, 43, 100]]  # one arc of Chebyshev length 14
    start, goal = full(path[0]), full(path[-1])
    steps = micro_steps(path, start, goal, STEP)
    assert len(steps) == 3  # two parts of 7
    assert steps[1, :3].tolist() == [17, 47, 95]  # (17, 46.5 -> 47, 95)
    assert_well_formed(steps, path, start, goal, STEP)


def test_mixed_short_and_long_arcs():
    path = [[300, 300, 300], [307, 300, 300], [307, 322, 300], [307, 322, 301]]
    start, goal = full(path[0]), full(path[-1])
    steps = micro_steps(path, start, goal, STEP)
    assert_well_formed(steps, path, start, goal, STEP)
    # 1 + ceil(22/7) = 4 + 1 arcs
    assert len(steps) == 1 + 1 + 4 + 1


def test_final_gap_to_goal_is_closed():
    # the search ends within 2 * step of the goal; the gap is an arc of its own
    path = [[100, 100, 100], [107, 100, 100], [114, 100, 100]]
    start = full(path[0])
    goal = full([125, 104, 96])  # gap 11 > step
    steps = micro_steps(path, start, goal, STEP)
    assert steps[-1].tolist() == goal.tolist()
    assert steps[:3, :3].tolist() == path
    assert len(steps) == 3 + 2  # the gap in two parts
    assert_well_formed(steps, path, start, goal, STEP)


def test_small_final_gap_one_micro_step():
    path = [[100, 100, 100], [107, 100, 100]]
    start, goal = full(path[0]), full([110, 98, 101])
    steps = micro_steps(path, start, goal, STEP)
    assert steps[:, :3].tolist() == [[100, 100, 100], [107, 100, 100], [110, 98, 101]]


def test_path_ending_at_goal_adds_no_extra_step():
    path = [[100, 100, 100], [107, 100, 100]]
    steps = micro_steps(path, full(path[0]), full(path[-1]), STEP)
    assert len(steps) == 2


def test_wrist_changes_evenly():
    path = [[100, 100, 100], [107, 100, 100], [114, 100, 100], [121, 100, 100], [128, 100, 100]]
    start = full(path[0], [500, 400, 600])
    goal = full(path[-1], [510, 393, 600])  # +10 over 4 micro-steps, -7, 0
    steps = micro_steps(path, start, goal, STEP)
    assert len(steps) == 5
    # round-half-up of 500 + 10 k / 4 and 400 - 7 k / 4
    assert steps[:, 3].tolist() == [500, 503, 505, 508, 510]
    assert steps[:, 4].tolist() == [400, 398, 397, 395, 393]
    assert steps[:, 5].tolist() == [600] * 5
    assert_well_formed(steps, path, start, goal, STEP)


def test_large_wrist_change_on_short_path_forces_extra_micro_steps():
    path = [[100, 100, 100], [107, 100, 100]]  # one arc
    start = full(path[0], [100, 500, 900])
    goal = full(path[-1], [800, 450, 100])  # 800 units of roll: ceil(800/7) = 115 micro-steps
    steps = micro_steps(path, start, goal, STEP)
    assert len(steps) - 1 >= 115
    assert increments(steps).max() <= STEP
    assert_well_formed(steps, path, start, goal, STEP)


def test_large_wrist_change_spread_over_several_arcs():
    path = [[100, 100, 100], [107, 100, 100], [114, 100, 100], [121, 100, 100]]
    start = full(path[0], [0, 500, 500])
    goal = full(path[-1], [999, 500, 500])  # 999 units: at least 143 micro-steps
    steps = micro_steps(path, start, goal, STEP)
    assert len(steps) - 1 >= 143
    assert_well_formed(steps, path, start, goal, STEP)


def test_wrist_extra_micro_steps_go_to_the_longest_arcs_and_no_more_than_needed():
    # arcs of 70 and 14 units need 10 + 2 micro-steps; the wrist's 140 units need 20
    path = [[100, 100, 100], [170, 100, 100], [170, 114, 100]]
    start = full(path[0], [0, 500, 500])
    goal = full(path[-1], [140, 500, 500])
    for refine in ("split", "hold"):
        steps = micro_steps(path, start, goal, STEP, refine=refine)
        assert len(steps) - 1 == 20  # exactly what the wrist needs
        assert increments(steps).max() <= STEP
        assert_well_formed(steps, path, start, goal, STEP)
        corner = [i for i, m in enumerate(steps[:, :3].tolist()) if m == [170, 100, 100]]
        # split: 16 + 4 makes the longest part shortest (70/16 = 4.4 units; 17 + 3 gives 4.7)
        # hold: the arm reaches the corner in its own 10 and waits there
        assert corner[0] == (16 if refine == "split" else 10)


def test_one_node_path_with_wrist_change():
    path = [[400, 300, 200]]
    start = full(path[0], [500, 500, 500])
    goal = full(path[0], [530, 480, 500])  # 30 units: ceil(30/7) = 5 micro-steps
    steps = micro_steps(path, start, goal, STEP)
    assert len(steps) - 1 >= 5
    assert (steps[:, :3] == [400, 300, 200]).all()
    assert_well_formed(steps, path, start, goal, STEP)


def test_one_node_path_nothing_to_do():
    path = [[400, 300, 200]]
    start = goal = full(path[0])
    steps = micro_steps(path, start, goal, STEP)
    assert steps[0].tolist() == start.tolist() and steps[-1].tolist() == goal.tolist()
    assert check_micro_steps(steps, start=start, goal=goal, step=STEP) is None


def test_one_node_path_with_arm_gap():
    path = [[400, 300, 200]]
    start, goal = full(path[0]), full([410, 300, 195], [520, 500, 500])
    steps = micro_steps(path, start, goal, STEP)
    assert_well_formed(steps, path, start, goal, STEP)


def test_step_one():
    path = [[10, 10, 10], [11, 11, 10], [12, 12, 11]]
    start, goal = full(path[0], [10, 10, 10]), full([14, 12, 11], [13, 10, 7])
    steps = micro_steps(path, start, goal, 1)
    assert_well_formed(steps, path, start, goal, 1)


def test_inputs_accept_lists_and_tuples():
    steps = micro_steps(((0, 0, 0), (7, 0, 0)), (0, 0, 0, 1, 2, 3), [7, 0, 0, 1, 2, 3], 7)
    assert steps.tolist() == [[0, 0, 0, 1, 2, 3], [7, 0, 0, 1, 2, 3]]


def test_bad_step_raises():
    with pytest.raises(ConfigError):
        micro_steps([[0, 0, 0]], full([0, 0, 0]), full([0, 0, 0]), 0)


def test_path_not_beginning_at_start_raises():
    with pytest.raises(ConfigError):
        micro_steps([[1, 0, 0], [8, 0, 0]], full([0, 0, 0]), full([8, 0, 0]), 7)
    with pytest.raises(ConfigError):
        micro_steps(np.zeros((0, 3)), full([0, 0, 0]), full([8, 0, 0]), 7)


# --- property: random walks ----------------------------------------------------------------

@st.composite
def walks(draw):
    step = draw(st.integers(1, 12))
    n = draw(st.integers(0, 25))
    first = draw(st.lists(st.integers(0, 999), min_size=3, max_size=3))
    pts = [np.array(first, dtype=np.int64)]
    for _ in range(n):
        d = np.array(draw(st.lists(st.integers(-2 * step, 2 * step), min_size=3, max_size=3)))
        pts.append(np.clip(pts[-1] + d, 0, 999))
    path = np.array(pts)
    if draw(st.booleans()):
        goal_arm = path[-1]
    else:  # the search stops within 2 * step of the goal
        d = np.array(draw(st.lists(st.integers(-2 * step, 2 * step), min_size=3, max_size=3)))
        goal_arm = np.clip(path[-1] + d, 0, 999)
    start_wrist = draw(st.lists(st.integers(0, 999), min_size=3, max_size=3))
    goal_wrist = draw(st.lists(st.integers(0, 999), min_size=3, max_size=3))
    start = np.concatenate([path[0], start_wrist])
    goal = np.concatenate([goal_arm, goal_wrist])
    return path, start, goal, step


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(walks())
def test_property_random_walks(case):
    path, start, goal, step = case
    steps = micro_steps(path, start, goal, step)
    assert_well_formed(steps, path, start, goal, step)
    # no overshoot: every arm micro-step lies in the bounding box of one of the arcs
    arm = np.vstack([path, goal[None, :3]])
    lo, hi = np.minimum(arm[:-1], arm[1:]), np.maximum(arm[:-1], arm[1:])
    if len(arm) > 1:
        p = steps[:, None, :3]
        assert np.all(((p >= lo) & (p <= hi)).all(axis=2).any(axis=1))


# --- check_micro_steps -----------------------------------------------------------------------

GOOD = np.array([[100, 100, 100, 500, 500, 500],
                 [107, 103, 100, 502, 500, 499],
                 [114, 106, 101, 504, 500, 498]])


def test_check_good_input():
    assert check_micro_steps(GOOD, start=GOOD[0], goal=GOOD[-1], step=7) is None
    assert check_micro_steps(GOOD.tolist(), start=GOOD[0].tolist(), goal=GOOD[-1].tolist(), step=7) is None
    one = GOOD[:1]
    assert check_micro_steps(one, start=one[0], goal=one[0], step=7) is None


def test_check_wrong_start():
    msg = check_micro_steps(GOOD, start=GOOD[0] + [1, 0, 0, 0, 0, 0], goal=GOOD[-1], step=7)
    assert msg is not None and "start" in msg and "first" in msg


def test_check_wrong_goal():
    msg = check_micro_steps(GOOD, start=GOOD[0], goal=GOOD[-1] + [0, 0, 0, 0, 0, 1], step=7)
    assert msg is not None and "goal" in msg and "last" in msg


def test_check_increment_too_big():
    msg = check_micro_steps(GOOD, start=GOOD[0], goal=GOOD[-1], step=6)
    assert msg is not None and "amplitude" in msg and "7" in msg and "micro-step 1" in msg
    bad = GOOD.copy()
    bad[2, 4] = 510  # the yaw jumps 10 units in micro-step 2
    msg = check_micro_steps(bad, start=bad[0], goal=bad[-1], step=7)
    assert msg is not None and "micro-step 2" in msg and "10" in msg and "amplitude" in msg


def test_check_out_of_range():
    bad = GOOD.copy()
    bad[1, 0] = -1
    bad[0, 0] = bad[2, 0] = 0
    msg = check_micro_steps(bad, start=bad[0], goal=bad[-1], step=7)
    assert msg is not None and "outside 0..999" in msg
    high = GOOD.copy()
    high[1, 5] = 1000
    high[0, 5] = high[2, 5] = 999
    msg = check_micro_steps(high, start=high[0], goal=high[-1], step=7)
    assert msg is not None and "outside 0..999" in msg
    msg = check_micro_steps(GOOD, start=GOOD[0], goal=GOOD[-1], step=7, units_max=499)
    assert msg is not None and "outside 0..499" in msg


@pytest.mark.parametrize("shape", [(3, 3), (0, 6), (6,), (2, 7), (2, 3, 6)])
def test_check_wrong_shape(shape):
    bad = np.zeros(shape, dtype=np.int64)
    msg = check_micro_steps(bad, start=[0] * 6, goal=[0] * 6, step=7)
    assert msg is not None and "shape" in msg and str(shape) in msg


# --- the points a long arc is split into, and the "hold" refinement -----------------------

def test_arc_points_split_long_arcs_at_rounded_equal_parts() -> None:
    from ma2k_bus.search import arc_points
    assert arc_points((0, 0, 0), (7, 3, 0), 7) == [(7, 3, 0)]
    assert arc_points((0, 0, 0), (13, 5, -1), 7) == [(7, 3, 0), (13, 5, -1)]  # 6.5→7, 2.5→3, -0.5→0
    pts = arc_points((10, 10, 10), (31, 0, 10), 7)
    assert len(pts) == 3 and pts[-1] == (31, 0, 10)
    assert arc_points((0, 0, 0), (4, 0, 0), 7, parts=4) == [(1, 0, 0), (2, 0, 0), (3, 0, 0), (4, 0, 0)]


def test_a_paths_points_are_the_kernels_arc_points_one_by_one() -> None:
    # the compiled checks certify arcs through kernel.arc_point and the micro-steps are made
    # of path_points: the two must round every point alike (halves included)
    from ma2k_bus.search.astar import path_points
    from ma2k_bus.search.compiled import kernel
    k = kernel()
    rng = np.random.default_rng(7)
    for step in (1, 7, 20):
        path = rng.integers(0, 1000, (40, 3))
        path[1::3] = path[0:-1:3] + rng.integers(-3 * step, 3 * step + 1, path[1::3].shape)  # short arcs too
        path[5] = path[4]  # an arc of length 0: one part, its end
        parts = np.maximum(1, -(-np.abs(np.diff(path, axis=0)).max(axis=1) // step))
        for given in (None, parts + rng.integers(0, 3, len(parts))):
            n = parts if given is None else given
            want = [k.arc_point(*a, *b, i, m) for a, b, m in zip(path[:-1].tolist(), path[1:].tolist(), n.tolist())
                    for i in range(1, m + 1)]
            assert path_points(path, step, given).tolist() == [list(p) for p in want]
    assert path_points(np.zeros((1, 3), dtype=np.int64), 7).shape == (0, 3)


def test_micro_steps_use_the_arc_points_the_search_checked() -> None:
    from ma2k_bus.search import arc_points
    path = np.array([[100, 100, 100], [113, 105, 99]])  # one redirected arc, 13 long
    start = np.array([100, 100, 100, 500, 500, 500])
    goal = np.array([113, 105, 99, 500, 500, 500])
    steps = micro_steps(path, start, goal, 7)
    assert [tuple(r) for r in steps[1:, :3].tolist()] == arc_points((100, 100, 100), (113, 105, 99), 7)


def test_hold_refinement_keeps_the_arm_on_the_path_nodes() -> None:
    path = np.array([[100, 100, 100], [107, 100, 100]])
    start = np.array([100, 100, 100, 0, 500, 500])
    goal = np.array([107, 100, 100, 70, 500, 500])   # the wrist needs 10 micro-steps of 7
    held = micro_steps(path, start, goal, 7, refine="hold")
    split = micro_steps(path, start, goal, 7, refine="split")
    for steps in (held, split):
        assert check_micro_steps(steps, start=start, goal=goal, step=7) is None
        assert len(steps) == 11
    assert {tuple(r) for r in held[:, :3].tolist()} == {(100, 100, 100), (107, 100, 100)}
    assert len({tuple(r) for r in split[:, :3].tolist()}) > 2


def test_refine_must_be_split_or_hold() -> None:
    with pytest.raises(ConfigError, match="refine"):
        micro_steps(np.array([[0, 0, 0]]), np.zeros(6, int), np.zeros(6, int), 7, refine="bogus")
