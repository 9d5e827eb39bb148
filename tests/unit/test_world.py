"""Tests of ma2k_bus.world: boxes and the floor, the wrist-centre collision model and its
clearance, sampled motion validation, and the scenario files.

The reference task is SPEC §3: wall 200 <= x <= 300 mm, z <= 400 mm, any y; floor
clearance 50 mm; start (400, 0, 100), goal (28, 129, 100); the straight C-space line
between them collides.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ma2k_bus.arm.kinematics import Pose, ik, ik_nearest, wrist_centre, wrist_lipschitz
from ma2k_bus.arm.model import ArmModel
from ma2k_bus.errors import ConfigError, ScenarioError
from ma2k_bus.world.collision import CertifiedMotionValidator, SampledMotionValidator, WristCentreModel
from ma2k_bus.world.geometry import DEFAULT_FLOOR_CLEARANCE_MM, Box, World
from ma2k_bus.world.scenario import SHIPPED, Scenario, load_scenario

WriteToml = Callable[..., Path]  # the conftest fixture write_toml
PROPERTY = settings(max_examples=200, deadline=None)
INF = math.inf
WALL = Box(name="wall", lo=(200.0, -INF, -INF), hi=(300.0, INF, 400.0))


# --- helpers -----------------------------------------------------------------------------

def units_of(arm: ArmModel, pose: Pose, near: np.ndarray | None = None) -> np.ndarray:
    """Waist/shoulder/elbow reference units of ``pose`` (the first IK solution, or the one
    nearest ``near``)."""
    sol = ik(arm, pose)[0] if near is None else ik_nearest(arm, pose, near)
    return arm.rad_to_units(sol.q)[:3]


@pytest.fixture(scope="module")
def model(arm: ArmModel, one_wall: Scenario) -> WristCentreModel:
    return WristCentreModel(arm, one_wall.world)


@pytest.fixture(scope="module")
def task_units(arm: ArmModel, one_wall: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal of one-wall in reference units (goal: the solution nearest the start)."""
    start_q = ik(arm, one_wall.start)[0].q
    goal_q = ik_nearest(arm, one_wall.goal, start_q).q
    return arm.rad_to_units(start_q)[:3], arm.rad_to_units(goal_q)[:3]


def one_wall_dict() -> dict[str, Any]:
    text = resources.files("ma2k_bus.world").joinpath("data", "one-wall.toml").read_text()
    return tomllib.loads(text)


class RecordingStates:
    """A StateValidator double: free everywhere, records every configuration it is asked about."""

    def __init__(self) -> None:
        self.calls: list[np.ndarray] = []

    def free(self, q_units: np.ndarray) -> np.ndarray:
        self.calls.append(np.array(q_units, dtype=np.float64))
        return np.ones(len(q_units), dtype=bool)

    def clearance(self, q_units: np.ndarray) -> np.ndarray:
        return np.zeros(len(q_units))


units3 = st.tuples(*[st.floats(0.0, 999.0, allow_nan=False)] * 3).map(np.array)


# --- Box ---------------------------------------------------------------------------------

def test_box_contains_interior_faces_edges_and_corners() -> None:
    box = Box(name="b", lo=(0.0, 0.0, 0.0), hi=(1.0, 2.0, 3.0))
    inside = [(0.5, 1.0, 1.5),             # interior
              (0.0, 1.0, 1.5), (1.0, 1.0, 1.5), (0.5, 0.0, 1.5), (0.5, 2.0, 1.5),
              (0.5, 1.0, 0.0), (0.5, 1.0, 3.0),   # the six faces (closed box)
              (0.0, 0.0, 1.5), (1.0, 2.0, 3.0), (0.0, 0.0, 0.0)]  # an edge, two corners
    assert box.contains(inside).tolist() == [True] * len(inside)


def test_box_excludes_points_just_outside() -> None:
    box = Box(name="b", lo=(0.0, 0.0, 0.0), hi=(1.0, 2.0, 3.0))
    outside = [(math.nextafter(0.0, -1.0), 1.0, 1.5), (math.nextafter(1.0, 2.0), 1.0, 1.5),
               (0.5, -1e-9, 1.5), (0.5, 2.0 + 1e-9, 1.5), (0.5, 1.0, -0.1), (0.5, 1.0, 3.1),
               (5.0, 5.0, 5.0)]
    assert box.contains(outside).tolist() == [False] * len(outside)


def test_box_contains_shapes() -> None:
    box = Box(name="b", lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0))
    assert box.contains(np.zeros((4, 5, 3))).shape == (4, 5)
    single = box.contains([0.5, 0.5, 0.5])
    assert single.shape == () and bool(single) is True


def test_box_with_infinite_bounds() -> None:
    pts = [(250.0, 1e300, -1e300), (250.0, -1e12, 400.0), (200.0, 0.0, 0.0), (300.0, 7.0, -INF)]
    assert WALL.contains(pts).tolist() == [True] * 4
    out = [(199.999, 0.0, 0.0), (300.001, 0.0, 0.0), (250.0, 0.0, 400.001), (250.0, 0.0, INF)]
    assert WALL.contains(out).tolist() == [False] * 4


@pytest.mark.parametrize("lo, hi, axis", [
    ((0.0, 0.0, 0.0), (0.0, 1.0, 1.0), "x"),    # zero thickness is empty
    ((0.0, 2.0, 0.0), (1.0, 1.0, 1.0), "y"),    # min > max
    ((0.0, 0.0, INF), (1.0, 1.0, INF), "z"),    # [inf, inf]
])
def test_box_empty_range_raises(lo: tuple[float, ...], hi: tuple[float, ...], axis: str) -> None:
    with pytest.raises(ConfigError, match=f"obstacle b: {axis} range .* is empty"):
        Box(name="b", lo=lo, hi=hi)  # type: ignore[arg-type]


@pytest.mark.parametrize("lo, hi", [
    ((math.nan, 0.0, 0.0), (1.0, 1.0, 1.0)),
    ((0.0, 0.0, 0.0), (1.0, 1.0, math.nan)),
])
def test_box_nan_raises(lo: tuple[float, ...], hi: tuple[float, ...]) -> None:
    with pytest.raises(ConfigError, match="obstacle b: . bound is NaN"):
        Box(name="b", lo=lo, hi=hi)  # type: ignore[arg-type]


def test_box_needs_three_coordinates() -> None:
    with pytest.raises(ConfigError, match="3 coordinates"):
        Box(name="b", lo=(0.0, 0.0), hi=(1.0, 1.0, 1.0))  # type: ignore[arg-type]


# --- World -------------------------------------------------------------------------------

def test_floor_clearance_default_is_50() -> None:
    assert World().floor_clearance == DEFAULT_FLOOR_CLEARANCE_MM == 50.0


def test_floor_clearance_boundary() -> None:
    world = World()
    pts = [(400.0, 0.0, 49.999), (400.0, 0.0, math.nextafter(50.0, 0.0)), (400.0, 0.0, 50.0),
           (400.0, 0.0, 50.001), (0.0, 0.0, -100.0)]
    assert world.forbidden(pts).tolist() == [True, True, False, False, True]


def test_custom_floor_clearance() -> None:
    world = World(floor_clearance=-20.0)
    assert world.forbidden([(0.0, 0.0, -20.0), (0.0, 0.0, -20.5)]).tolist() == [False, True]


@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_floor_clearance_must_be_finite(bad: float) -> None:
    with pytest.raises(ConfigError, match="floor_clearance"):
        World(floor_clearance=bad)


def test_one_wall_forbidden_points(one_wall: Scenario) -> None:
    world = one_wall.world
    inside = [(200.0, 0.0, 100.0), (300.0, -1e6, 400.0), (250.0, 5000.0, 399.0), (250.0, 0.0, 51.0)]
    assert world.forbidden(inside).tolist() == [True] * 4
    free = [(199.9, 0.0, 100.0), (300.1, 0.0, 100.0), (250.0, 0.0, 400.1), (250.0, 1e6, 1000.0),
            (400.0, 0.0, 100.0), (28.0, 129.0, 100.0)]
    assert world.forbidden(free).tolist() == [False] * 6


def test_forbidden_shape() -> None:
    world = World(boxes=(WALL,))
    assert world.forbidden(np.full((3, 4, 3), 250.0)).shape == (3, 4)


def test_offender_names_floor_or_box(one_wall: Scenario) -> None:
    world = one_wall.world
    assert world.offender((400.0, 0.0, 10.0)) == "floor"
    assert world.offender((250.0, 0.0, 200.0)) == "wall"
    assert world.offender((250.0, 0.0, 10.0)) == "floor"  # the floor is reported first
    assert world.offender((400.0, 0.0, 100.0)) is None
    assert world.offender((250.0, 0.0, 400.5)) is None


def test_offender_names_the_first_box_containing_the_point() -> None:
    a = Box(name="a", lo=(0.0, 0.0, 0.0), hi=(10.0, 10.0, 100.0))
    b = Box(name="b", lo=(5.0, 5.0, 0.0), hi=(20.0, 20.0, 100.0))
    world = World(boxes=(a, b), floor_clearance=0.0)
    assert world.offender((15.0, 15.0, 50.0)) == "b"
    assert world.offender((7.0, 7.0, 50.0)) == "a"
    assert world.offender((30.0, 30.0, 50.0)) is None


# --- WristCentreModel: free --------------------------------------------------------------

def test_one_wall_start_and_goal_are_free(model: WristCentreModel,
                                          task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, goal = task_units
    assert model.free(np.array([start, goal])).tolist() == [True, True]
    np.testing.assert_allclose(model.wrist_centres(np.array([start, goal])),
                               [[400.0, 0.0, 100.0], [28.0, 129.0, 100.0]], atol=1e-6)


def test_configuration_in_the_wall_collides(arm: ArmModel, model: WristCentreModel) -> None:
    u = units_of(arm, Pose(x=250.0, y=0.0, z=200.0))
    w = model.wrist_centres(u[None])[0]
    np.testing.assert_allclose(w, [250.0, 0.0, 200.0], atol=1e-6)
    assert model.free(u[None]).tolist() == [False]
    assert model.world.offender(w) == "wall"


def test_configuration_below_the_floor_clearance_collides(arm: ArmModel, model: WristCentreModel) -> None:
    u = units_of(arm, Pose(x=400.0, y=0.0, z=40.0))
    assert model.free(u[None]).tolist() == [False]
    assert model.world.offender(model.wrist_centres(u[None])[0]) == "floor"


def test_wrist_centres_use_the_unit_mapping(arm: ArmModel, model: WristCentreModel) -> None:
    u = np.random.default_rng(3).uniform(0, 999, size=(50, 3))
    np.testing.assert_allclose(model.wrist_centres(u), wrist_centre(arm, arm.units_to_rad(u)), atol=1e-9)


def test_free_accepts_extra_columns(model: WristCentreModel,
                                    task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, _ = task_units
    six = np.concatenate([start, [0.0, 999.0, 500.0]])[None]
    assert model.free(six).tolist() == [True]


# --- WristCentreModel: clearance ---------------------------------------------------------

def test_clearance_of_start_is_the_floor_distance(model: WristCentreModel,
                                                  task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, goal = task_units
    both = np.array([start, goal])
    np.testing.assert_allclose(model.clearance_mm(both), [50.0, 50.0], atol=1e-6)
    lip = wrist_lipschitz(model.arm)
    small = model.clearance(both)                   # the plain-Python path
    large = model.clearance(np.array([start, goal] * 5))[:2]  # the numpy path
    np.testing.assert_allclose(small, large, atol=1e-9)
    # the local bound is never below the global one (distance / Lipschitz constant)
    assert (small >= 50.0 / lip - 1e-9).all()
    # nor above what the elbow alone allows: the elbow moves the wrist centre a3 per radian
    assert (small <= 50.0 / (250.0 * model.arm.rad_per_unit[2])).all()


def test_clearance_local_bound_formula(arm: ArmModel, model: WristCentreModel,
                                       task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, _ = task_units
    w = model.wrist_centres(start[None])[0]
    r, d = math.hypot(w[0], w[1]), math.hypot(math.hypot(w[0], w[1]), w[2] - 300.0)
    rpu = arm.rad_per_unit
    b = r * rpu[0] + d * rpu[1] + 250.0 * rpu[2]
    grow = wrist_lipschitz(arm) * (rpu[0] + rpu[1])
    rho = model.clearance(start[None])[0]
    assert rho * (b + grow * rho) == pytest.approx(50.0, rel=1e-9)


def test_clearance_near_the_wall_face(arm: ArmModel, model: WristCentreModel) -> None:
    u = units_of(arm, Pose(x=320.0, y=0.0, z=200.0))  # 20 mm from the wall, 150 above the floor
    assert model.clearance_mm(u[None]) == pytest.approx([20.0], abs=1e-6)
    assert model.clearance(u[None])[0] >= 20.0 / wrist_lipschitz(arm) - 1e-9


def test_clearance_is_minus_one_in_collision(arm: ArmModel, model: WristCentreModel) -> None:
    wall = units_of(arm, Pose(x=250.0, y=0.0, z=200.0))
    floor = units_of(arm, Pose(x=400.0, y=0.0, z=40.0))
    both = np.array([wall, floor])
    assert model.clearance(both).tolist() == [-1.0, -1.0]
    assert model.clearance(np.array([wall, floor] * 3)).tolist() == [-1.0] * 6
    assert model.clearance_mm(both).tolist() == [-1.0, -1.0]


def test_clearance_on_the_floor_boundary_is_zero(arm: ArmModel, model: WristCentreModel) -> None:
    u = units_of(arm, Pose(x=400.0, y=0.0, z=50.0))
    z = model.wrist_centres(u[None])[0, 2]  # 50 up to rounding, on either side
    expected = 0.0 if z >= 50.0 else -1.0
    assert z == pytest.approx(50.0, abs=1e-9)
    assert model.clearance(u[None])[0] == pytest.approx(expected, abs=1e-9)
    assert model.clearance(np.array([u] * 5))[0] == pytest.approx(expected, abs=1e-9)


def _floor_boundary_configurations(arm: ArmModel) -> np.ndarray:
    """Configurations whose wrist centre is within ~1e-12 mm of the floor clearance."""
    rng = np.random.default_rng(0)
    base = [units_of(arm, Pose(x=float(x), y=y, z=50.0))
            for x in np.linspace(300.0, 400.0, 20) for y in (-100.0, 0.0, 100.0)]
    return np.concatenate([b + rng.normal(size=(200, 3)) * 1e-12 for b in base])


def test_large_batch_clearance_sign_agrees_with_free_on_the_floor_boundary(
        arm: ArmModel, model: WristCentreModel) -> None:
    q = _floor_boundary_configurations(arm)
    free = model.free(q)
    assert 0 < free.sum() < len(q)  # both sides of the boundary are present
    np.testing.assert_array_equal(model.clearance(q) >= 0, free)


def test_small_batch_clearance_sign_agrees_with_free_on_the_floor_boundary(
        arm: ArmModel, model: WristCentreModel) -> None:
    q = _floor_boundary_configurations(arm)
    free = model.free(q)
    small = np.concatenate([model.clearance(q[i:i + 1]) for i in range(len(q))])
    np.testing.assert_array_equal(small >= 0, free)


def _random_units(seed: int, n: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, 999.0, size=(n, 3))


@PROPERTY
@given(st.integers(0, 2**32 - 1))
def test_clearance_sign_agrees_with_free_large_batch(model: WristCentreModel, seed: int) -> None:
    q = _random_units(seed, 64)
    c = model.clearance(q)
    free = model.free(q)
    np.testing.assert_array_equal(c >= 0, free)
    np.testing.assert_array_equal(c[~free], -1.0)


@PROPERTY
@given(st.lists(units3, min_size=1, max_size=4))
def test_clearance_sign_agrees_with_free_small_batch(model: WristCentreModel, rows: list[np.ndarray]) -> None:
    q = np.array(rows)
    c = model.clearance(q)
    assert c.shape == (len(q),)
    free = model.free(q)
    np.testing.assert_array_equal(c >= 0, free)
    np.testing.assert_array_equal(c[~free], -1.0)


@PROPERTY
@given(st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_clearance_chunks_of_any_small_size_match_the_numpy_path(model: WristCentreModel, seed: int,
                                                                  k: int) -> None:
    q = _random_units(seed, 24)
    large = model.clearance(q)
    small = np.concatenate([model.clearance(q[i:i + k]) for i in range(0, 24, k)])
    np.testing.assert_allclose(small, large, rtol=0, atol=1e-9)
    np.testing.assert_allclose(model.clearance(q[:5]), large[:5], rtol=0, atol=1e-9)


@PROPERTY
@given(units3, st.tuples(*[st.floats(-1.0, 1.0)] * 3).map(np.array), st.floats(0.0, 0.999))
def test_clearance_ball_is_free(model: WristCentreModel, q: np.ndarray, direction: np.ndarray,
                                fraction: float) -> None:
    c = float(model.clearance(q[None])[0])
    assume(c > 0)
    other = q + fraction * c * direction  # Chebyshev distance < c
    assert float(np.abs(other - q).max()) < c
    assert model.free(other[None]).tolist() == [True]
    assert model.clearance(np.array([other] * 5))[0] >= 0  # the numpy path agrees


@PROPERTY
@given(st.floats(301.0, 340.0), st.floats(-150.0, 150.0), st.floats(55.0, 300.0),
       st.tuples(*[st.floats(-1.0, 1.0)] * 3).map(np.array))
def test_clearance_ball_edge_is_free_near_the_wall(arm: ArmModel, model: WristCentreModel, x: float,
                                                   y: float, z: float, direction: np.ndarray) -> None:
    """The same property at the ball's edge, for wrist centres 1–40 mm from the wall's face
    (or 5–250 mm above the floor), where the bound matters most."""
    q = units_of(arm, Pose(x=x, y=y, z=z))
    c = float(model.clearance(q[None])[0])
    assert 0 < c < 50.0 / wrist_lipschitz(arm)
    other = q + 0.999 * c * direction
    assert model.free(other[None]).tolist() == [True]


# --- SampledMotionValidator --------------------------------------------------------------

def test_straight_line_start_to_goal_collides(model: WristCentreModel,
                                              task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, goal = task_units
    assert model.free(np.array([start, goal])).tolist() == [True, True]
    assert SampledMotionValidator(model).free(start[None], goal[None]).tolist() == [False]
    assert SampledMotionValidator(model).free(goal[None], start[None]).tolist() == [False]


def test_straight_line_start_to_goal_passes_through_the_wall(
        model: WristCentreModel, task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, goal = task_units
    line = start + (goal - start) * np.linspace(0.0, 1.0, 101)[:, None]
    blocked = ~model.free(line)
    assert blocked.any()
    assert {model.world.offender(w) for w in model.wrist_centres(line[blocked])} == {"wall"}


def test_short_free_motion_is_accepted(model: WristCentreModel,
                                       task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, _ = task_units
    end = start + np.array([5.0, -5.0, 5.0])  # inside the start's clearance (8.5 units)
    assert model.clearance(start[None])[0] > 5.0
    assert SampledMotionValidator(model).free(start[None], end[None]).tolist() == [True]


def test_motions_are_judged_row_by_row(model: WristCentreModel,
                                       task_units: tuple[np.ndarray, np.ndarray]) -> None:
    start, goal = task_units
    a = np.array([start, start, goal])
    b = np.array([goal, start + np.array([3.0, 0.0, 0.0]), goal + np.array([0.0, -2.0, 1.0])])
    assert SampledMotionValidator(model).free(a, b).tolist() == [False, True, True]


def test_motion_ending_in_the_wall_is_rejected(arm: ArmModel, model: WristCentreModel) -> None:
    a = units_of(arm, Pose(x=301.0, y=0.0, z=200.0))  # 1 mm outside the wall's face
    b = units_of(arm, Pose(x=299.0, y=0.0, z=200.0))  # 1 mm inside
    assert model.free(np.array([a, b])).tolist() == [True, False]
    assert SampledMotionValidator(model).free(a[None], b[None]).tolist() == [False]


def test_motion_samples_respect_the_resolution() -> None:
    states = RecordingStates()
    a = np.array([[100.0, 200.0, 300.0]])
    b = np.array([[110.0, 197.0, 300.5]])
    assert SampledMotionValidator(states, resolution=1.0).free(a, b).tolist() == [True]
    (pts,) = states.calls
    assert len(pts) == 10
    np.testing.assert_allclose(pts[-1], b[0])                   # the end is checked
    steps = np.diff(np.vstack([a, pts]), axis=0)                # the start is not sampled
    assert np.abs(steps).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(steps, np.tile((b - a) / 10, (10, 1)))


def test_motion_samples_with_a_coarse_resolution() -> None:
    states = RecordingStates()
    a, b = np.zeros((1, 3)), np.array([[10.0, 0.0, -4.0]])
    SampledMotionValidator(states, resolution=2.5).free(a, b)
    (pts,) = states.calls
    assert len(pts) == 4
    assert np.abs(np.diff(np.vstack([a, pts]), axis=0)).max() <= 2.5 + 1e-12


def test_zero_length_motion_checks_the_end() -> None:
    states = RecordingStates()
    a = np.array([[5.0, 5.0, 5.0]])
    assert SampledMotionValidator(states).free(a, a).tolist() == [True]
    assert len(states.calls) == 1 and len(states.calls[0]) == 1


def test_empty_batch_of_motions() -> None:
    states = RecordingStates()
    out = SampledMotionValidator(states).free(np.zeros((0, 3)), np.zeros((0, 3)))
    assert out.shape == (0,) and out.dtype == bool
    assert states.calls == []


@pytest.mark.parametrize("resolution", [0.0, -1.0, math.nan, math.inf])
def test_motion_resolution_must_be_positive(model: WristCentreModel, resolution: float) -> None:
    with pytest.raises(ConfigError, match="resolution"):
        SampledMotionValidator(model, resolution=resolution)


# --- scenarios: the shipped ones ---------------------------------------------------------

def test_one_wall_scenario_content(one_wall: Scenario) -> None:
    assert one_wall.name == "one-wall"
    assert one_wall.start == Pose(x=400.0, y=0.0, z=100.0, azimuth=-90.0, meridian=45.0, roll=0.0)
    assert one_wall.goal == Pose(x=28.0, y=129.0, z=100.0, azimuth=-90.0, meridian=45.0, roll=0.0)
    assert (one_wall.step, one_wall.k1, one_wall.k2) == (7, 1.0, 100.0)
    assert one_wall.world.floor_clearance == 50.0
    assert one_wall.world.boxes == (WALL,)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_is_a_valid_task(arm: ArmModel, name: str) -> None:
    try:
        sc = load_scenario(name)
    except ScenarioError as exc:
        if "no scenario" in str(exc) and name != "one-wall":
            pytest.skip(f"{name} is not shipped yet")
        raise
    assert sc.name == name
    assert 1 <= sc.step <= 99
    states = WristCentreModel(arm, sc.world)
    start_q = ik(arm, sc.start)[0].q                  # reachable inside the limits
    goal_q = ik_nearest(arm, sc.goal, start_q).q
    ends = arm.rad_to_units(np.array([start_q, goal_q]))[:, :3]
    assert states.free(ends).tolist() == [True, True]


def test_shipped_names_are_the_three_of_the_seed_then_the_whole_arm_tasks() -> None:
    assert SHIPPED == ("one-wall", "two-obstacles", "three-obstacles",
                       "bin-over-wall", "shelf-bays", "pillar-tables")
    assert [load_scenario(n).collision for n in SHIPPED] == ["wrist-centre"] * 3 + ["whole-arm"] * 3


def test_scenario_by_path_equals_by_name(write_toml: WriteToml, one_wall: Scenario) -> None:
    sc = load_scenario(write_toml(one_wall_dict(), "copy.toml"))
    assert (sc.start, sc.goal, sc.world.boxes, sc.step) == (one_wall.start, one_wall.goal,
                                                          one_wall.world.boxes, one_wall.step)


def test_minimal_scenario_defaults(write_toml: WriteToml) -> None:
    sc = load_scenario(write_toml("[start]\nx = 400\ny = 0\nz = 100\n\n[goal]\nx = 28\ny = 129\nz = 100\n",
                                  "minimal.toml"))
    assert sc.start == Pose(x=400.0, y=0.0, z=100.0)
    assert (sc.step, sc.k1, sc.k2) == (7, 1.0, 100.0)
    assert sc.world.boxes == () and sc.world.floor_clearance == 50.0


# --- scenarios: malformed files ----------------------------------------------------------

def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def mutate(d: dict[str, Any]) -> None:
        *parents, leaf = path.split(".")
        for p in parents:
            d = d[p] if not p.isdigit() else d[int(p)]  # type: ignore[index]
        d[leaf] = value
    mutate.__name__ = f"{path}={value!r}"
    return mutate


def _delete(path: str) -> Callable[[dict[str, Any]], None]:
    def mutate(d: dict[str, Any]) -> None:
        *parents, leaf = path.split(".")
        for p in parents:
            d = d[p] if not p.isdigit() else d[int(p)]  # type: ignore[index]
        del d[leaf]
    mutate.__name__ = f"del {path}"
    return mutate


def _obstacle_field(field: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def mutate(d: dict[str, Any]) -> None:
        d["obstacle"][0][field] = value
    mutate.__name__ = f"obstacle.{field}={value!r}"
    return mutate


def _obstacle_as_table(d: dict[str, Any]) -> None:
    d["obstacle"] = {"name": "wall", "min": [200.0, -INF, -INF], "max": [300.0, INF, 400.0]}


@pytest.mark.parametrize("mutate, message", [
    (_delete("goal"), r"missing table \[goal\]"),
    (_delete("start"), r"missing table \[start\]"),
    (_set("start.x", "400"), r"\[start\]: 'x' must be a number, not '400'"),
    (_set("goal.roll", True), r"\[goal\]: 'roll' must be a number"),
    (_delete("goal.z"), r"\[goal\]: missing 'z'"),
    (_set("start.yaw", 3.0), r"\[start\] has unknown keys \['yaw'\]"),
    (_set("start.x", math.nan), r"\[start\]: pose x must be a finite number"),
    (_set("speed", 3), r"unknown keys \['speed'\]"),
    (_obstacle_field("min", [400.0, -INF, -INF]), r"obstacle\[0\]: obstacle wall: x range .* is empty"),
    (_obstacle_field("min", [200.0, -INF]), r"obstacle\[0\]: 'min' must be a list of 3 numbers"),
    (_obstacle_field("max", [300.0, INF, "400"]), r"obstacle\[0\]: 'max' must be a list of 3 numbers"),
    (_obstacle_field("max", [300.0, INF, math.nan]), r"obstacle\[0\]: obstacle wall: z bound is NaN"),
    (_delete("obstacle.0.max"), r"obstacle\[0\]: 'max' must be a list of 3 numbers"),
    (_obstacle_as_table, "'obstacle' must be an array of tables"),
    (_set("step", 0), "step must be an integer 1..99, not 0"),
    (_set("step", 7.5), "step must be an integer 1..99, not 7.5"),
    (_set("step", 100), "step must be an integer 1..99, not 100"),
    (_set("step", "7"), "step must be an integer 1..99, not '7'"),
    (_set("step", True), "step must be an integer 1..99, not True"),
    (_set("k2", -1.0), "k2 must be a finite number >= 0"),
    (_set("k1", math.inf), "k1 must be a finite number >= 0"),
    (_set("k1", "one"), "'k1' must be a number"),
    (_set("format", 2), "format 2 is not supported"),
    (_set("floor_clearance_mm", INF), "floor_clearance must be finite"),
    (_obstacle_field("name", 5), r"obstacle\[0\]: 'name' must be text, not 5"),
    (_set("name", 1), "'name' must be text, not 1"),
    (_set("description", ["a"]), "'description' must be text"),
], ids=lambda v: v.__name__ if callable(v) else "")
def test_malformed_scenario(write_toml: WriteToml, mutate: Callable[[dict[str, Any]], None],
                            message: str) -> None:
    data = copy.deepcopy(one_wall_dict())
    mutate(data)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(write_toml(data, "bad.toml"))


def test_scenario_file_errors_name_the_file(write_toml: WriteToml) -> None:
    data = one_wall_dict()
    del data["goal"]
    path = write_toml(data, "mine.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_invalid_toml_scenario(write_toml: WriteToml) -> None:
    path = write_toml("name = \"x\"\n[start\nx = 1\n", "broken.toml")
    with pytest.raises(ScenarioError, match="not valid TOML") as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_binary_scenario_file(tmp_path: Path) -> None:
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(path)


def test_missing_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="no scenario .*nope.toml.* not a shipped name"):
        load_scenario(tmp_path / "nope.toml")


def test_unknown_scenario_name() -> None:
    with pytest.raises(ScenarioError, match="no scenario 'four-walls'"):
        load_scenario("four-walls")


def test_scenario_path_that_is_a_directory(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path)


def test_scenario_error_is_a_config_error() -> None:
    assert issubclass(ScenarioError, ConfigError) and issubclass(ScenarioError, ValueError)


def test_format_true_is_rejected(write_toml: WriteToml) -> None:
    data = one_wall_dict()
    data["format"] = True
    with pytest.raises(ScenarioError, match="format"):
        load_scenario(write_toml(data, "bool-format.toml"))


# --- CertifiedMotionValidator -------------------------------------------------------------

def _three_obstacles_model(arm: ArmModel) -> WristCentreModel:
    return WristCentreModel(arm, load_scenario("three-obstacles").world)


def test_certified_rejects_a_motion_that_cuts_a_box_edge_between_samples(arm: ArmModel) -> None:
    # Both ends are free, and sampling every unit finds nothing, yet the straight motion
    # takes the wrist centre a fraction of a millimetre into the wall near its top edge.
    model = _three_obstacles_model(arm)
    a, b = np.array([[617.0, 375.0, 189.0]]), np.array([[624.0, 381.0, 189.0]])
    assert model.free(np.vstack([a, b])).all()
    dense = a + (b - a) * np.linspace(0, 1, 2001)[:, None]
    assert not model.free(dense).all()                      # the edge really is cut
    assert SampledMotionValidator(model).free(a, b).tolist() == [True]   # missed at 1 unit
    assert CertifiedMotionValidator(model).free(a, b).tolist() == [False]


def test_certified_catches_an_obstacle_thinner_than_the_sample_spacing(arm: ArmModel) -> None:
    start = units_of(arm, Pose(x=400.0, y=0.0, z=200.0))
    end = units_of(arm, Pose(x=400.0, y=120.0, z=200.0))
    world = World(boxes=(Box(name="foil", lo=(-1000.0, 60.0, -1000.0), hi=(1000.0, 60.5, 1000.0)),))
    model = WristCentreModel(arm, world)
    assert model.free(np.vstack([start, end])).all()
    assert SampledMotionValidator(model, resolution=20.0).free(start[None], end[None]).tolist() == [True]
    assert CertifiedMotionValidator(model).free(start[None], end[None]).tolist() == [False]


def test_certified_accepts_free_motions_and_agrees_with_dense_sampling(arm: ArmModel) -> None:
    model = _three_obstacles_model(arm)
    rng = np.random.default_rng(7)
    a = rng.uniform(0, 999, (300, 3))
    b = np.clip(a + rng.uniform(-7, 7, (300, 3)), 0, 999)
    certified = CertifiedMotionValidator(model).free(a, b)
    t = np.linspace(0, 1, 401)
    dense = np.array([model.free(ai + (bi - ai) * t[:, None]).all() for ai, bi in zip(a, b)])
    assert certified.any() and (~certified).any()
    # certified-free motions are free at every dense sample (never too lenient)
    assert not (certified & ~dense).any()
    # and it only refuses what dense sampling refuses, or what grazes within ~1e-3 units
    assert (~certified & dense).sum() <= 2


def test_certified_uses_the_clearances_it_is_given() -> None:
    from ma2k_bus.world.collision import CSpaceBoxes
    wall = CSpaceBoxes([((2.0, -1.0, -1.0), (3.0, 6.0, 6.0))])  # across both motions
    a, b = np.zeros((2, 3)), np.full((2, 3), 5.0)
    validator = CertifiedMotionValidator(wall)
    assert validator.free(a, b).tolist() == [False, False]
    # clearances the caller gives are trusted, not computed again: balls that cover a motion
    # pass it; NaN ones are computed (the first motion's start is 2 units from the wall)
    assert validator.free(a, b, np.array([100.0, np.nan]), np.array([100.0, 100.0])).tolist() == [True, True]
    assert validator.free(a, b, np.array([np.nan, np.nan]), np.array([1.0, 1.0])).tolist() == [False, False]


def test_certified_needs_a_compiled_model() -> None:
    with pytest.raises(ConfigError, match="compiled kernel"):
        CertifiedMotionValidator(RecordingStates())


def test_certified_rejects_a_start_in_collision(model: WristCentreModel, arm: ArmModel) -> None:
    inside = units_of(arm, Pose(x=250.0, y=0.0, z=200.0))
    outside = units_of(arm, Pose(x=400.0, y=0.0, z=200.0))
    assert CertifiedMotionValidator(model).free(inside[None], outside[None]).tolist() == [False]


@pytest.mark.parametrize("min_piece", [0.0, -1.0, 1.0, math.nan])
def test_certified_min_piece_must_be_small_and_positive(model: WristCentreModel, min_piece: float) -> None:
    with pytest.raises(ConfigError, match="min_piece"):
        CertifiedMotionValidator(model, min_piece=min_piece)


def test_hollow_box_seals_its_cavity() -> None:
    from ma2k_bus.world.geometry import hollow_box
    world = World(boxes=hollow_box("s", (0.0, 0.0, 500.0), inner=10.0, thickness=5.0))
    inside = np.array([[0.0, 0.0, 500.0], [9.9, -9.9, 509.9]])
    walls = np.array([[12.0, 0.0, 500.0], [0.0, -14.0, 500.0], [0.0, 0.0, 487.0]])
    outside = np.array([[16.0, 0.0, 500.0], [0.0, 0.0, 520.0]])
    assert not world.forbidden(inside).any()
    assert world.forbidden(walls).all()
    assert not world.forbidden(outside).any()
    # every straight way out of the cavity crosses a wall
    directions = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [1, 1, 1]])
    for d in directions:
        ray = np.array([0.0, 0.0, 500.0]) + np.outer(np.linspace(0, 30, 301), d)
        assert world.forbidden(ray).any()
