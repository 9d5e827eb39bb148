"""The whole-arm collision model: the kernel's geometry against independent computations,
every shipped whole-arm plan re-checked by the independent dense check
(:mod:`whole_arm_check`), the original workspaces refused under it, and the final check."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from whole_arm_check import arm_file, dense_problems, link_polylines, sample_axis, scenario_file, hits
from ma2k_bus.arm.kinematics import fk_frames
from ma2k_bus.arm.model import load_arm
from ma2k_bus.planner import (PlanOptions, finish, micro_steps_problem, plan, plan_bidirectional, prepare,
                              route_problem)
from ma2k_bus.search import SearchStats, Status
from ma2k_bus.world.collision import WholeArmModel
from ma2k_bus.world.geometry import Box, World
from ma2k_bus.world.scenario import ORIGINAL, WHOLE_ARM_TASKS, load_scenario, scenario_from_dict

CLI = [sys.executable, "-m", "ma2k_bus.cli"]


@pytest.fixture(scope="module")
def arm():
    return load_arm()


@pytest.fixture(scope="module")
def plans(arm):
    """Every whole-arm scenario planned sequentially and bidirectionally (lockstep)."""
    return {(name, mode): fn(load_scenario(name), arm=arm)
            for name in WHOLE_ARM_TASKS for mode, fn in (("sequential", plan), ("bidirectional", plan_bidirectional))}


def _straight(task, n=None):
    """The straight six-joint motion from the task's start to its goal, one amplitude a step."""
    a, b = task.start_units.astype(np.float64), task.goal_units.astype(np.float64)
    n = n or int(np.ceil(np.abs(b - a).max() / task.config.step))
    return np.floor(a + (b - a) * (np.arange(n + 1)[:, None] / n) + 0.5).astype(np.int64)


# --- the geometry, against independent computations --------------------------------------

def test_segment_to_box_distance_is_exact(arm) -> None:
    from ma2k_bus.search.compiled import kernel
    k = kernel()
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    for _ in range(300):
        lo = rng.uniform(-100, 100, 3)
        hi = lo + rng.uniform(1, 80, 3)
        lo[rng.random(3) < 0.15] = -np.inf
        hi[rng.random(3) < 0.15] = np.inf
        a, b = rng.uniform(-200, 200, 3), rng.uniform(-200, 200, 3)
        p = a + t * (b - a)
        gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
        sampled = np.sqrt((gap * gap).sum(axis=1)).min()
        exact = float(np.sqrt(k.seg_box_sq(np.concatenate([lo, hi])[None, :], 0, *a, *b)))
        # the least over 4001 samples is at most the exact least plus half a sample's spacing
        assert exact <= sampled + 1e-9 and sampled - exact <= np.linalg.norm(b - a) / 4000 + 1e-9


def test_the_models_points_are_the_arms_frames(arm) -> None:
    model = WholeArmModel(arm, World())
    q = np.random.default_rng(3).integers(0, 1000, (50, 6)).astype(np.float64)
    chains = model.chains(q)
    for row, pts in zip(q, chains):
        frames = fk_frames(arm, arm.units_to_rad(row))
        np.testing.assert_allclose(pts[:6], frames[1:7, :3, 3], atol=1e-9)


def _independent_free(q6: np.ndarray, scenario: dict, pad: float) -> bool:
    """The dense check of one configuration (points every 1 mm along the links)."""
    for _, poly, radius in link_polylines(q6[None, :], arm_file()):
        bad, _ = hits(sample_axis(poly, 1.0).reshape(-1, 3), radius + pad, scenario)
        if bad.any():
            return False
    return True


@pytest.mark.parametrize("name", WHOLE_ARM_TASKS)
def test_every_configuration_inside_a_free_radius_is_free(arm, name) -> None:
    """The clearance is a radius of free configurations: configurations drawn inside it
    (the search's with any wrist pose, the exact one's with the wrist too) pass the
    independent check; and the search's model (the hand as a ball) never calls free what
    the exact one calls colliding."""
    sc = load_scenario(name)
    model = WholeArmModel(arm, sc.world, padding_mm=sc.padding_mm)
    data = scenario_file(name)
    rng = np.random.default_rng(11)
    q = rng.uniform(0, 999, (4000, 6))
    search_clear = model.clearance(q[:, :3])
    exact_clear = model.clearance6(q)
    assert (search_clear >= 0).any() and (search_clear < 0).any()
    assert not ((search_clear >= 0) & (exact_clear < 0)).any()
    checked = 0
    for row, c3, c6 in zip(q, search_clear, exact_clear):
        if c3 < 0.5 or checked >= 60:
            continue
        checked += 1
        for _ in range(3):
            near = row.copy()
            near[:3] += rng.uniform(-c3, c3, 3)
            near[3:] = rng.uniform(0, 999, 3)       # any wrist pose
            assert _independent_free(near, data, sc.padding_mm), (row.tolist(), c3)
            near = row + rng.uniform(-c6, c6, 6)
            assert _independent_free(near, data, sc.padding_mm), (row.tolist(), c6)
    assert checked == 60


# --- every shipped whole-arm plan, checked independently ---------------------------------

@pytest.mark.parametrize("mode", ["sequential", "bidirectional"])
@pytest.mark.parametrize("name", WHOLE_ARM_TASKS)
def test_every_whole_arm_plan_passes_the_independent_dense_check(plans, name, mode) -> None:
    result = plans[(name, mode)]
    assert result.solved, result.reason
    data = scenario_file(name)
    assert data["collision"] == "whole-arm"
    steps = result.micro_steps
    assert np.abs(np.diff(steps, axis=0)).max() <= data["step"]
    assert steps[0].tolist() == result.start_units.tolist() and steps[-1].tolist() == result.goal_units.tolist()
    assert dense_problems(steps, data, substeps=8, spacing=2.0) == []
    assert result.to_json()["collision"] == "whole-arm" and result.to_json()["padding_mm"] == data["padding_mm"]


@pytest.mark.parametrize("name", ORIGINAL)
def test_every_original_plan_passes_the_dense_check_of_its_own_model(arm, name) -> None:
    """The original workspaces are planned with the wrist-centre model: sequential and
    bidirectional plans keep the wrist centre out of the boxes and above the floor
    clearance, densely checked (and the whole arm is what they do not protect)."""
    data = scenario_file(name)
    assert data["collision"] == "wrist-centre"
    for result in (plan(load_scenario(name), arm=arm), plan_bidirectional(load_scenario(name), arm=arm)):
        assert result.solved, result.reason
        assert dense_problems(result.micro_steps, data, substeps=50) == []
        assert dense_problems(result.micro_steps, data, padding=0.0) != []


@pytest.mark.parametrize("name", WHOLE_ARM_TASKS)
def test_the_straight_joint_motion_collides_and_start_and_goal_are_free(arm, name) -> None:
    task = prepare(load_scenario(name), arm=arm)
    data = scenario_file(name)
    assert dense_problems(task.start_units[None, :], data) == []
    assert dense_problems(task.goal_units[None, :], data) == []
    assert dense_problems(_straight(task), data) != []


def test_the_dense_check_rejects_a_known_colliding_plan(arm) -> None:
    """The original reference plan keeps the wrist centre out of the wall; the upper arm
    and the forearm go through it, which the dense check sees."""
    result = plan(load_scenario("one-wall"), arm=arm)
    assert result.solved
    problems = dense_problems(result.micro_steps, scenario_file("one-wall"), padding=20.0, first=False)
    assert any("upper arm is in wall" in p for p in problems)
    assert any("forearm is in wall" in p for p in problems)


# --- the original workspaces, the final check ---------------------------------------------

@pytest.mark.parametrize("name", ORIGINAL)
def test_each_original_workspace_under_the_whole_arm_is_refused_with_its_reason(arm, name) -> None:
    sc = load_scenario(name)
    assert sc.collision == "wrist-centre"
    result = plan(sc, arm=arm, options=PlanOptions(collision="whole-arm"))
    assert result.status is Status.INVALID_START
    assert result.reason == "start pose under the whole-arm model: the upper arm is in 'wall' (padding 20 mm)"
    assert result.to_json()["collision"] == "whole-arm"


def test_the_cli_answers_in_one_line_which_link_is_in_which_obstacle() -> None:
    run = subprocess.run(CLI + ["plan", "--scenario", "two-obstacles", "--collision", "whole-arm"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1
    lines = [line for line in run.stderr.splitlines() if "whole-arm" in line]
    assert len(lines) == 1 and "the upper arm is in 'wall'" in lines[0] and "start" in lines[0], run.stderr


def test_a_user_file_without_the_key_gets_the_whole_arm(tmp_path: Path) -> None:
    text = (Path(__file__).parents[2] / "src/ma2k_bus/world/data/one-wall.toml").read_text()
    text = "\n".join(line for line in text.splitlines() if not line.startswith("collision"))
    path = tmp_path / "mine.toml"
    path.write_text(text)
    sc = load_scenario(path)
    assert (sc.collision, sc.padding_mm) == ("whole-arm", 20.0)
    run = subprocess.run(CLI + ["plan", "--scenario", str(path), "--padding", "5"], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 1 and "padding 5 mm" in run.stderr
    run = subprocess.run(CLI + ["plan", "--scenario", "one-wall", "--padding", "5"], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 2 and "--padding" in run.stderr


def test_a_bad_collision_key_is_a_one_line_error() -> None:
    data = {"name": "t", "start": {"x": 400.0, "y": 0.0, "z": 100.0}, "goal": {"x": 28.0, "y": 129.0, "z": 100.0}}
    with pytest.raises(Exception, match="collision must be one of"):
        scenario_from_dict({**data, "collision": "capsules"})
    with pytest.raises(Exception, match="padding_mm"):
        scenario_from_dict({**data, "padding_mm": -3.0})


def test_micro_steps_that_collide_are_rejected_naming_the_link(arm) -> None:
    task = prepare(load_scenario("pillar-tables"), arm=arm)
    straight = _straight(task)
    problem = micro_steps_problem(task, straight)
    assert problem is not None and "collides (the " in problem and "'pillar'" in problem
    assert "collides" in route_problem(task, straight[:, :3])
    stats = SearchStats(nodes_generated=0, nodes_expanded=0, nodes_stored=0, repeats=0, redirects=0,
                        revised_descendants=0, path_length=len(straight) - 1, cost=0.0, wall_time_s=0.0)
    result = finish(dataclasses.replace(task, shortcut=False), straight[:, :3], stats, origin="a test")
    assert result.status is Status.REJECTED and len(result.micro_steps) == 0
    assert result.reason.startswith("a test: the micro-steps fail the final check: micro-step")


def test_the_final_check_holds_the_exact_hand_the_search_does_not(arm) -> None:
    """The final check holds the hand's own capsules over all six joints: a small box put,
    after the search, where a mid-plan micro-step's tool point is makes it fail, naming
    the hand."""
    sc = load_scenario("bin-over-wall")
    result = plan(sc, arm=arm)
    assert result.solved
    model = WholeArmModel(arm, sc.world, padding_mm=sc.padding_mm)
    chains = model.chains(result.micro_steps.astype(np.float64))
    k = len(chains) // 2
    tip = chains[k, 6]
    box = Box(name="probe", lo=tuple((tip - 1.0).tolist()), hi=tuple((tip + 1.0).tolist()))
    probed = dataclasses.replace(sc, world=World(boxes=sc.world.boxes + (box,),
                                                 floor_clearance=sc.world.floor_clearance))
    task = prepare(probed, arm=arm)
    problem = micro_steps_problem(task, result.micro_steps)
    assert problem is not None and "the hand is in 'probe'" in problem


# --- what follows the plan's model: the robot daemon's re-check, the move to the start ---

def test_the_robot_daemons_recheck_and_the_move_to_the_start_use_the_plans_model(arm, plans) -> None:
    from ma2k_bus.planner import approach_problem, motion_check
    from ma2k_bus.robotd.safety import Limits, check_continuous_path
    sc = load_scenario("pillar-tables")
    task = prepare(sc, arm=arm)
    check = motion_check(sc, arm)
    limits = Limits.of(arm)
    steps = plans[("pillar-tables", "sequential")].micro_steps
    assert check_continuous_path(steps, current=steps[0], interval_s=0.06, limits=limits, motion_free=check) is None
    straight = _straight(task)
    why = check_continuous_path(straight, current=straight[0], interval_s=0.06, limits=limits, motion_free=check)
    assert why is not None and "collides with a known obstacle" in why
    # the same motions under the wrist-centre model: the straight one passes it (the wrist
    # centre goes around the pillar's side), which is why the model must follow the plan
    wrist = motion_check(dataclasses.replace(sc, collision="wrist-centre"), arm)
    assert wrist(straight[:-1], straight[1:]).all()
    reason = approach_problem(sc, arm, task.goal_units, task.start_units)
    assert reason is not None and "'pillar'" in reason
    assert approach_problem(sc, arm, task.start_units, task.start_units) is None


def test_the_default_padding_covers_how_far_the_simulated_arm_gets_off_its_plan() -> None:
    from ma2k_bus.studies.bench import tracking
    (row,) = tracking(scenarios=("bin-over-wall",))
    assert row["max_tracking_error_units"] > 10        # the servo lags its references...
    assert 0 < row["max_off_plan_mm"] < row["padding_mm"]  # ...but stays near its path
    assert row["executed_gap_mm"] > 0 and row["plan_gap_mm"] >= row["padding_mm"] - 1e-6
