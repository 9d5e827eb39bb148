"""Tests of ma2k_bus.arm: the arm model file, the unit mapping, forward and inverse kinematics.

Numbers come from SPEC §1 (geometry, ranges, unit mapping) and §3 (the seed's task).
"""

from __future__ import annotations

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
from hypothesis.extra import numpy as hnp

from ma2k_bus.arm.kinematics import (
    Pose,
    fk_frames,
    gripper_pose,
    has_planar_arm,
    ik,
    ik_candidates,
    ik_nearest,
    orientation_angles,
    orientation_matrix,
    pose_of,
    wrist_centre,
    wrist_centre_fast,
    wrist_lipschitz,
)
from ma2k_bus.arm.model import JOINT_NAMES, ArmModel, load_arm
from ma2k_bus.errors import (
    ArmModelError,
    ConfigError,
    JointLimitError,
    KinematicsError,
    UnreachablePose,
)

START = Pose(x=400.0, y=0.0, z=100.0, azimuth=-90.0, meridian=45.0, roll=0.0)
GOAL = Pose(x=28.0, y=129.0, z=100.0, azimuth=-90.0, meridian=45.0, roll=0.0)
RANGES_DEG = {"waist": (-135.0, 135.0), "shoulder": (-45.0, 225.0), "elbow": (-135.0, 135.0),
              "pitch": (-90.0, 90.0), "yaw": (-90.0, 90.0), "roll": (-90.0, 90.0)}
WriteToml = Callable[..., Path]  # the conftest fixture write_toml
PROPERTY = settings(max_examples=200, deadline=None)


# --- helpers -----------------------------------------------------------------------------

def shipped_arm_dict() -> dict[str, Any]:
    text = resources.files("ma2k_bus.arm").joinpath("data", "ma2000.toml").read_text()
    return tomllib.loads(text)


def angle_diff(a: Any, b: Any) -> np.ndarray:
    """Elementwise |a − b| modulo 2π, in [0, π]."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return np.abs(np.arctan2(np.sin(d), np.cos(d)))


def inside_limits(arm: ArmModel, q: np.ndarray) -> bool:
    return bool(np.all(q >= arm.lo - 1e-12) and np.all(q <= arm.hi + 1e-12))


units6 = st.tuples(*[st.floats(0.0, 999.0, allow_nan=False)] * 6).map(np.array)
units3 = st.tuples(*[st.floats(0.0, 999.0, allow_nan=False)] * 3).map(np.array)


def non_singular(arm: ArmModel, q: np.ndarray) -> bool:
    """Away from the wrist's gimbal lock (yaw ±90°), the waist axis and the straight elbow."""
    w = wrist_centre(arm, q)
    return (abs(math.cos(q[4])) > 0.02          # |sin(yaw + 90°)|
            and math.hypot(w[0], w[1]) > 10.0   # wrist centre off the waist axis
            and abs(math.sin(q[2])) > 0.02)     # elbow not straight


# --- the shipped model -------------------------------------------------------------------

def test_shipped_model_has_the_spec_geometry(arm: ArmModel) -> None:
    assert tuple(j.name for j in arm.joints) == JOINT_NAMES
    assert [j.kind for j in arm.joints] == ["major"] * 3 + ["minor"] * 3
    assert [j.d for j in arm.joints] == [300.0, 0.0, 0.0, 0.0, 0.0, 100.0]
    assert [j.a for j in arm.joints] == [0.0, 250.0, 250.0, 25.0, 0.0, 0.0]
    assert np.degrees([j.alpha for j in arm.joints]) == pytest.approx([90, 0, 0, -90, 90, 0])
    assert np.degrees([j.offset for j in arm.joints]) == pytest.approx([0, 0, 0, 0, 90, 0])
    assert arm.units_max == 999
    assert arm.park_units == (500, 500, 167, 500, 500, 500)
    assert has_planar_arm(arm)


def test_shipped_model_ranges(arm: ArmModel) -> None:
    for joint in arm.joints:
        lo, hi = RANGES_DEG[joint.name]
        assert math.degrees(joint.lo) == pytest.approx(lo), joint.name
        assert math.degrees(joint.hi) == pytest.approx(hi), joint.name


def test_speed_limits_in_units_per_second(arm: ArmModel) -> None:
    # 45°/s over 270°/999 units and 90°/s over 180°/999 units
    assert arm.max_speed_units_per_s() == pytest.approx([166.5] * 3 + [499.5] * 3)


# --- the unit mapping --------------------------------------------------------------------

@pytest.mark.parametrize("i", range(6), ids=JOINT_NAMES)
def test_unit_zero_is_lo_and_999_is_hi(arm: ArmModel, i: int) -> None:
    u = np.full(6, 500.0)
    u[i] = 0.0
    assert arm.units_to_rad(u)[i] == pytest.approx(arm.joints[i].lo, abs=1e-12)
    u[i] = 999.0
    assert arm.units_to_rad(u)[i] == pytest.approx(arm.joints[i].hi, abs=1e-12)


def test_degrees_per_unit(arm: ArmModel) -> None:
    deg = np.degrees(arm.rad_per_unit)
    assert deg[:3] == pytest.approx([0.27] * 3, abs=0.001)   # 270° / 999
    assert deg[3:] == pytest.approx([0.18] * 3, abs=0.001)   # 180° / 999
    assert deg == pytest.approx([270 / 999] * 3 + [180 / 999] * 3, rel=1e-12)


def test_units_to_rad_takes_the_first_n_joints(arm: ArmModel) -> None:
    q3 = arm.units_to_rad([0.0, 999.0, 499.5])
    assert q3.shape == (3,)
    assert np.degrees(q3) == pytest.approx([-135.0, 225.0, 0.0])


@PROPERTY
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 5), st.just(6)),
                  elements=st.floats(-100.0, 1100.0, allow_nan=False)))
def test_units_rad_round_trip(arm: ArmModel, u: np.ndarray) -> None:
    q = arm.units_to_rad(u)
    assert q.shape == u.shape
    np.testing.assert_allclose(arm.rad_to_units(q), u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("value", [-1, 1000])
@pytest.mark.parametrize("i", range(6), ids=JOINT_NAMES)
def test_check_units_names_the_joint(arm: ArmModel, i: int, value: int) -> None:
    u = [500] * 6
    u[i] = value
    with pytest.raises(JointLimitError, match=JOINT_NAMES[i]) as info:
        arm.check_units(u)
    assert info.value.joint == JOINT_NAMES[i]
    assert info.value.value == value
    assert info.value.limits == (0.0, 999.0)


def test_check_units_accepts_the_ends_of_the_range(arm: ArmModel) -> None:
    arm.check_units([0, 999, 0, 999, 0, 999])  # no exception
    arm.check_units(list(arm.park_units))


def test_check_units_rejects_nan(arm: ArmModel) -> None:
    with pytest.raises(JointLimitError) as info:
        arm.check_units([500, 500, math.nan, 500, 500, 500])
    assert info.value.joint == "elbow"


# --- user arm files ----------------------------------------------------------------------

def test_load_arm_of_the_shipped_file_by_path_equals_the_default(write_toml: WriteToml,
                                                                  arm: ArmModel) -> None:
    path = write_toml(shipped_arm_dict())
    assert load_arm(path).joints == arm.joints


def test_user_arm_with_longer_links_loads_and_is_used(write_toml: WriteToml, arm: ArmModel) -> None:
    data = shipped_arm_dict()
    data["name"] = "my measured arm"
    data["joint"][1]["a_mm"] = 300.0
    data["joint"][2]["a_mm"] = 300
    mine = load_arm(write_toml(data))
    assert mine.name == "my measured arm"
    assert (mine.joints[1].a, mine.joints[2].a) == (300.0, 300.0)
    # q = 0: upper arm horizontal, forearm straight
    assert wrist_centre(mine, np.zeros(3)) == pytest.approx([600.0, 0.0, 300.0])
    far = Pose(x=550.0, y=0.0, z=300.0)
    with pytest.raises(UnreachablePose):
        ik(arm, far)
    sols = ik(mine, far)
    assert sols
    for sol in sols:
        assert wrist_centre(mine, sol.q) == pytest.approx(far.position, abs=1e-6)


def test_user_arm_park_and_units_max(write_toml: WriteToml) -> None:
    data = shipped_arm_dict()
    data["units_max"] = 4095
    data["park"] = {"units": [2048, 2048, 700, 2048, 2048, 2048]}
    mine = load_arm(write_toml(data))
    assert mine.units_max == 4095
    assert mine.park_units == (2048, 2048, 700, 2048, 2048, 2048)
    assert mine.units_to_rad(np.full(6, 4095.0)) == pytest.approx(mine.hi)


def _drop_key(d: dict[str, Any]) -> None:
    del d["joint"][1]["d_mm"]


def _wrong_type(d: dict[str, Any]) -> None:
    d["joint"][2]["a_mm"] = "250"


def _five_joints(d: dict[str, Any]) -> None:
    del d["joint"][5]


def _bad_range(d: dict[str, Any]) -> None:
    d["joint"][0]["range_deg"] = [-135.0]


def _empty_range(d: dict[str, Any]) -> None:
    d["joint"][3]["range_deg"] = [90.0, -90.0]


def _swapped_names(d: dict[str, Any]) -> None:
    d["joint"][0]["name"], d["joint"][1]["name"] = "shoulder", "waist"


def _bad_kind(d: dict[str, Any]) -> None:
    d["joint"][4]["kind"] = "medium"


def _short_park(d: dict[str, Any]) -> None:
    d["park"] = {"units": [500, 500, 167, 500, 500]}


def _park_out_of_range(d: dict[str, Any]) -> None:
    d["park"] = {"units": [500, 500, 167, 500, 500, 1000]}


def _zero_speed(d: dict[str, Any]) -> None:
    d["joint"][0]["max_speed_deg_s"] = 0.0


def _nan_length(d: dict[str, Any]) -> None:
    d["joint"][1]["a_mm"] = math.nan


def _no_joints(d: dict[str, Any]) -> None:
    del d["joint"]


@pytest.mark.parametrize("mutate, message", [
    (_drop_key, r"joint\[1\]: missing 'd_mm'"),
    (_wrong_type, r"joint\[2\]: 'a_mm' has the wrong type \(str\)"),
    (_five_joints, "an arm has 6 joints, this model has 5"),
    (_bad_range, r"joint\[0\]: 'range_deg' must be two numbers"),
    (_empty_range, "joint pitch: range .* is empty"),
    (_swapped_names, "joints must be named waist, shoulder, elbow, pitch, yaw, roll"),
    (_bad_kind, "joint yaw: kind must be 'major' or 'minor'"),
    (_short_park, "park pose must be 6 integers in 0..999"),
    (_park_out_of_range, "park pose must be 6 integers in 0..999"),
    (_zero_speed, "joint waist: max speed must be positive"),
    (_nan_length, "joint shoulder: a must be finite"),
    (_no_joints, "missing 'joint'"),
], ids=lambda v: v.__name__.strip("_") if callable(v) else "")
def test_broken_arm_file(write_toml: WriteToml, mutate: Any, message: str) -> None:
    data = shipped_arm_dict()
    mutate(data)
    with pytest.raises(ArmModelError, match=message):
        load_arm(write_toml(data))


def test_arm_model_error_is_a_config_error() -> None:
    assert issubclass(ArmModelError, ConfigError) and issubclass(ArmModelError, ValueError)


def test_arm_file_error_names_the_file(write_toml: WriteToml) -> None:
    data = shipped_arm_dict()
    del data["joint"][0]["alpha_deg"]
    path = write_toml(data, "mine.toml")
    with pytest.raises(ArmModelError) as info:
        load_arm(path)
    assert str(path) in str(info.value)


def test_invalid_toml_arm_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("name = \n[[joint]\n")
    with pytest.raises(ArmModelError, match="not valid TOML") as info:
        load_arm(path)
    assert str(path) in str(info.value)


def test_missing_arm_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ArmModelError, match="cannot read arm model") as info:
        load_arm(path)
    assert str(path) in str(info.value)
    assert "No such file" in str(info.value)


def test_park_that_is_not_a_table(write_toml: WriteToml) -> None:
    data = shipped_arm_dict()
    data["park"] = [500, 500, 167, 500, 500, 500]  # written as a top-level array, not [park]
    with pytest.raises(ArmModelError, match="park"):
        load_arm(write_toml(data))


# --- forward kinematics ------------------------------------------------------------------

def test_fk_frames_shape_and_structure(arm: ArmModel) -> None:
    q = arm.units_to_rad(np.array([123.0, 456.0, 789.0, 10.0, 500.0, 990.0]))
    frames = fk_frames(arm, q)
    assert frames.shape == (7, 4, 4)
    np.testing.assert_array_equal(frames[0], np.eye(4))
    for f in frames:
        np.testing.assert_array_equal(f[3], [0.0, 0.0, 0.0, 1.0])
        np.testing.assert_allclose(f[:3, :3] @ f[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(f[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_array_equal(gripper_pose(arm, q), frames[6])


def test_fk_at_zero(arm: ArmModel) -> None:
    frames = fk_frames(arm, np.zeros(6))
    # upper arm horizontal along +X0 at the shoulder height, forearm straight
    np.testing.assert_allclose(frames[1][:3, 3], [0.0, 0.0, 300.0], atol=1e-12)
    np.testing.assert_allclose(frames[2][:3, 3], [250.0, 0.0, 300.0], atol=1e-12)
    np.testing.assert_allclose(frames[3][:3, 3], [500.0, 0.0, 300.0], atol=1e-12)
    # wrist straight: the approach axis continues along +X0 (azimuth 0, meridian 0)
    np.testing.assert_allclose(frames[6][:3, 2], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(frames[6][:3, 3], [625.0, 0.0, 300.0], atol=1e-12)


@PROPERTY
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 8), st.just(6)),
                  elements=st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)))
def test_wrist_centre_is_frame_3_origin(arm: ArmModel, q: np.ndarray) -> None:
    expected = np.array([fk_frames(arm, row)[3][:3, 3] for row in q])
    np.testing.assert_allclose(wrist_centre(arm, q), expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(wrist_centre_fast(arm, q), expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(wrist_centre(arm, q[:, :3]), expected, rtol=0, atol=1e-9)


def test_wrist_centre_broadcasts_over_leading_axes(arm: ArmModel) -> None:
    q = np.random.default_rng(7).uniform(-3, 3, size=(2, 5, 3))
    w = wrist_centre(arm, q)
    assert w.shape == (2, 5, 3)
    np.testing.assert_allclose(w[1, 3], wrist_centre(arm, q[1, 3]), atol=1e-12)
    np.testing.assert_allclose(wrist_centre_fast(arm, q), w, atol=1e-9)


def test_wrist_centre_ignores_the_wrist_joints(arm: ArmModel) -> None:
    a = np.array([0.3, 0.2, -0.5, 0.0, 0.0, 0.0])
    b = np.array([0.3, 0.2, -0.5, 1.0, -1.2, 0.7])
    np.testing.assert_array_equal(wrist_centre(arm, a), wrist_centre(arm, b))
    np.testing.assert_allclose(fk_frames(arm, a)[3], fk_frames(arm, b)[3], atol=1e-12)


def test_spec_start_configuration(arm: ArmModel) -> None:
    q = np.array([0.0, 0.0, -math.acos(0.6)])  # −53.13°
    assert math.degrees(q[2]) == pytest.approx(-53.1, abs=0.05)
    np.testing.assert_allclose(wrist_centre(arm, q), [400.0, 0.0, 100.0], atol=1e-9)
    sol = ik(arm, START)[0]
    np.testing.assert_allclose(np.degrees(sol.q[:3]), [0.0, 0.0, -53.1], atol=0.05)


def test_spec_goal_configuration(arm: ArmModel) -> None:
    spec_q = np.radians([77.8, 4.8, -122.7])
    np.testing.assert_allclose(wrist_centre(arm, spec_q), [28.0, 129.0, 100.0], atol=1.0)
    sol = ik_nearest(arm, GOAL, ik(arm, START)[0].q)
    np.testing.assert_allclose(np.degrees(sol.q[:3]), [77.8, 4.8, -122.7], atol=0.05)
    np.testing.assert_allclose(wrist_centre(arm, sol.q), GOAL.position, atol=1e-9)


def test_pose_of_start_configuration(arm: ArmModel) -> None:
    sol = ik(arm, START)[0]
    pose = pose_of(arm, sol.q)
    assert (pose.x, pose.y, pose.z) == pytest.approx((400.0, 0.0, 100.0), abs=1e-9)
    assert (pose.azimuth, pose.meridian, pose.roll) == pytest.approx((-90.0, 45.0, 0.0), abs=1e-9)


# --- orientation angles ------------------------------------------------------------------

def test_orientation_convention_of_the_seed_task() -> None:
    r = orientation_matrix(-90.0, 45.0, 0.0)
    s = math.sqrt(0.5)
    np.testing.assert_allclose(r[:, 2], [0.0, -s, -s], atol=1e-12)  # down at 45° towards −Y0
    assert r[2, 1] == pytest.approx(0.0, abs=1e-12)                 # roll 0: jaws horizontal


def test_orientation_zero_points_along_x() -> None:
    np.testing.assert_allclose(orientation_matrix(0.0, 0.0, 0.0)[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(orientation_matrix(0.0, 90.0, 0.0)[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(orientation_matrix(90.0, 0.0, 0.0)[:, 2], [0.0, 1.0, 0.0], atol=1e-12)


angle = st.floats(-179.0, 179.0)


@PROPERTY
@given(angle, st.floats(-89.0, 89.0), angle)
def test_orientation_angles_round_trip(az: float, mer: float, roll: float) -> None:
    r = orientation_matrix(az, mer, roll)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    back = orientation_angles(r)
    assert angle_diff(np.radians(back), np.radians([az, mer, roll])) == pytest.approx([0, 0, 0], abs=1e-9)


@PROPERTY
@given(angle, st.floats(-90.0, 90.0), angle)
def test_orientation_matrix_round_trip_including_vertical(az: float, mer: float, roll: float) -> None:
    r = orientation_matrix(az, mer, roll)
    np.testing.assert_allclose(orientation_matrix(*orientation_angles(r)), r, atol=1e-7)


def test_vertical_approach_reports_azimuth_zero() -> None:
    az, mer, roll = orientation_angles(orientation_matrix(30.0, 90.0, 10.0))
    assert (az, mer) == pytest.approx((0.0, 90.0), abs=1e-6)
    np.testing.assert_allclose(orientation_matrix(az, mer, roll), orientation_matrix(30.0, 90.0, 10.0),
                               atol=1e-7)


# --- inverse kinematics: properties ------------------------------------------------------

@PROPERTY
@given(units6)
def test_ik_candidates_contain_the_configuration(arm: ArmModel, u: np.ndarray) -> None:
    q = arm.units_to_rad(u)
    assume(non_singular(arm, q))
    cands = ik_candidates(arm, pose_of(arm, q))
    assert len(cands) == 4
    assert {c.label for c in cands} == {"front/elbow-up", "front/elbow-down",
                                        "back/elbow-up", "back/elbow-down"}
    assert min(float(angle_diff(c.q, q).max()) for c in cands) < 1e-7


@PROPERTY
@given(units6)
def test_ik_candidates_are_wrapped(arm: ArmModel, u: np.ndarray) -> None:
    q = arm.units_to_rad(u)
    assume(non_singular(arm, q))
    for c in ik_candidates(arm, pose_of(arm, q)):
        assert np.all(c.q > -math.pi - 1e-12) and np.all(c.q <= math.pi + 1e-12)


@PROPERTY
@given(units6)
def test_ik_solutions_are_inside_limits_and_reproduce_the_pose(arm: ArmModel, u: np.ndarray) -> None:
    q = arm.units_to_rad(u)
    assume(non_singular(arm, q))
    pose = pose_of(arm, q)
    r06 = orientation_matrix(pose.azimuth, pose.meridian, pose.roll)
    sols = ik(arm, pose)
    assert 1 <= len(sols) <= 4
    for sol in sols:
        assert inside_limits(arm, sol.q), sol.label
        frames = fk_frames(arm, sol.q)
        np.testing.assert_allclose(frames[3][:3, 3], pose.position, rtol=0, atol=1e-6)
        np.testing.assert_allclose(frames[6][:3, :3], r06, rtol=0, atol=1e-9)


@PROPERTY
@given(units6)
def test_ik_nearest_returns_the_configuration_itself(arm: ArmModel, u: np.ndarray) -> None:
    q = arm.units_to_rad(u)
    assume(non_singular(arm, q))
    sol = ik_nearest(arm, pose_of(arm, q), q)
    np.testing.assert_allclose(sol.q, q, rtol=0, atol=1e-7)


@PROPERTY
@given(units6)
def test_ik_branch_labels_are_distinct(arm: ArmModel, u: np.ndarray) -> None:
    q = arm.units_to_rad(u)
    assume(non_singular(arm, q))
    labels = [s.label for s in ik(arm, pose_of(arm, q))]
    assert len(labels) == len(set(labels))


def test_ik_of_a_point_on_the_waist_axis(arm: ArmModel) -> None:
    pose = Pose(x=0.0, y=0.0, z=500.0, azimuth=0.0, meridian=0.0)
    sols = ik(arm, pose)
    assert sols
    for sol in sols:
        np.testing.assert_allclose(wrist_centre(arm, sol.q), pose.position, atol=1e-6)


# --- the seed's task ---------------------------------------------------------------------

def test_start_has_only_front_elbow_up_inside_the_limits(arm: ArmModel) -> None:
    assert [s.label for s in ik(arm, START)] == ["front/elbow-up"]


def test_start_elbow_down_breaks_the_shoulder_limit(arm: ArmModel) -> None:
    down = next(c for c in ik_candidates(arm, START) if c.label == "front/elbow-down")
    assert math.degrees(down.q[1]) == pytest.approx(-53.13, abs=0.01)  # below −45°


def test_goal_nearest_to_start_is_front_elbow_up(arm: ArmModel) -> None:
    start_q = ik(arm, START)[0].q
    sol = ik_nearest(arm, GOAL, start_q)
    assert sol.label == "front/elbow-up"
    assert inside_limits(arm, sol.q)


def test_ik_nearest_measures_chebyshev_units(arm: ArmModel) -> None:
    pose = pose_of(arm, np.radians([20.0, 60.0, -60.0, 0.0, 0.0, 0.0]))
    sols = ik(arm, pose)
    assert [s.label for s in sols] == ["front/elbow-up", "front/elbow-down"]
    for target in sols:
        assert ik_nearest(arm, pose, target.q).label == target.label


# --- inverse kinematics: errors ----------------------------------------------------------

def test_out_of_reach_raises_unreachable(arm: ArmModel) -> None:
    with pytest.raises(UnreachablePose, match="reaches") as info:
        ik(arm, Pose(x=2000.0, y=0.0, z=0.0))
    assert "500.0 mm" in str(info.value)
    with pytest.raises(UnreachablePose, match="reaches"):
        ik_candidates(arm, Pose(x=2000.0, y=0.0, z=0.0))


def test_every_solution_out_of_limits_raises_joint_limit_error(arm: ArmModel) -> None:
    pose = Pose(x=400.0, y=0.0, z=100.0, azimuth=0.0, meridian=-60.0)  # reachable position
    assert len(ik_candidates(arm, pose)) == 4
    with pytest.raises(JointLimitError) as info:
        ik(arm, pose)
    err = info.value
    assert err.joint in JOINT_NAMES
    assert err.joint in str(err)
    assert err.limits is not None and err.value is not None
    assert not err.limits[0] <= err.value <= err.limits[1]
    assert err.limits == pytest.approx(RANGES_DEG[err.joint])


def test_kinematics_errors_are_value_errors() -> None:
    assert issubclass(UnreachablePose, KinematicsError) and issubclass(JointLimitError, KinematicsError)
    assert issubclass(KinematicsError, ValueError)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "1", True, None])
@pytest.mark.parametrize("field", ["x", "y", "z", "azimuth", "meridian", "roll"])
def test_non_finite_pose_raises(field: str, bad: Any) -> None:
    values: dict[str, Any] = dict(x=400.0, y=0.0, z=100.0)
    values[field] = bad
    with pytest.raises(UnreachablePose, match=field):
        Pose(**values)


# --- inverse kinematics at the wrist's gimbal lock (yaw = ±90°) ----------------------------

def test_ik_at_yaw_plus_90_reproduces_the_orientation(arm: ArmModel) -> None:
    q = np.radians([30.0, 20.0, -60.0, 10.0, 90.0, 20.0])  # inside every limit
    pose = pose_of(arm, q)
    r06 = gripper_pose(arm, q)[:3, :3]
    for sol in ik(arm, pose):
        np.testing.assert_allclose(gripper_pose(arm, sol.q)[:3, :3], r06, atol=1e-9, err_msg=sol.label)


def test_ik_at_yaw_minus_90_finds_a_solution_inside_the_limits(arm: ArmModel) -> None:
    q = np.array([0.0, 0.0, -math.acos(0.6), math.radians(60.0), -math.pi / 2, math.radians(60.0)])
    assert inside_limits(arm, q)
    sols = ik(arm, pose_of(arm, q))
    assert any(s.label == "front/elbow-up" for s in sols)


# --- the wrist centre's Lipschitz bound --------------------------------------------------

def test_wrist_lipschitz_of_the_shipped_arm(arm: ArmModel) -> None:
    # levers 500 (waist), 500 (shoulder), 250 (elbow) mm, 270°/999 per unit each
    assert wrist_lipschitz(arm) == pytest.approx(1250.0 * math.radians(270.0) / 999.0)
    assert wrist_lipschitz(arm) == pytest.approx(5.9, abs=0.01)


@PROPERTY
@given(units3, st.tuples(*[st.floats(-1.0, 1.0)] * 3).map(np.array))
def test_wrist_lipschitz_bounds_one_unit_moves(arm: ArmModel, u: np.ndarray, du: np.ndarray) -> None:
    a = wrist_centre(arm, arm.units_to_rad(u))
    b = wrist_centre(arm, arm.units_to_rad(u + du))
    assert np.linalg.norm(b - a) <= wrist_lipschitz(arm) * float(np.abs(du).max()) + 1e-9


def test_wrist_lipschitz_is_nearly_tight(arm: ArmModel) -> None:
    # q = 0 (arm stretched horizontally): all three joints move the wrist centre the same way
    u = arm.rad_to_units(np.zeros(3))
    a = wrist_centre(arm, arm.units_to_rad(u))
    b = wrist_centre(arm, arm.units_to_rad(u + np.array([0.0, 1.0, 1.0])))
    assert np.linalg.norm(b - a) == pytest.approx(750.0 * math.radians(270.0) / 999.0, rel=1e-4)


def test_the_shipped_model_is_read_once_and_a_file_every_time(tmp_path: Path) -> None:
    assert load_arm() is load_arm()  # immutable: one per process
    text = resources.files("ma2k_bus.arm").joinpath("data", "ma2000.toml").read_text()
    path = tmp_path / "copy.toml"
    path.write_text(text)
    first, second = load_arm(path), load_arm(path)
    assert first is not second and first == second == load_arm()
    path.write_text(text.replace('name = "', 'name = "edited ', 1))
    assert load_arm(path).name != first.name  # a file is read again, edits and all
