"""Every reason the robot daemon refuses a continuous-path step."""

from __future__ import annotations

import numpy as np
import pytest

from ma2k_bus.arm import load_arm
from ma2k_bus.planner import plan
from ma2k_bus.robotd.safety import Limits, check_continuous_path, watchdog_s
from ma2k_bus.world import CertifiedMotionValidator, WristCentreModel, load_scenario

ARM = load_arm()
LIMITS = Limits.of(ARM)
HERE = np.array([500, 500, 167, 500, 500, 500])


def path(n: int = 10, step: int = 7) -> np.ndarray:
    return np.array([HERE + [step * k, 0, 0, 0, 0, 0] for k in range(n)])


def check(steps, **kw) -> str | None:
    return check_continuous_path(steps, current=kw.pop("current", HERE), interval_s=kw.pop("interval_s", 0.06),
                                 limits=kw.pop("limits", LIMITS), **kw)


def test_a_good_plan_passes() -> None:
    assert check(path()) is None


@pytest.mark.parametrize("mutate, words", [
    (lambda p: p.__setitem__((3, 1), 1000), "shoulder reference 1000 is outside"),
    (lambda p: p.__setitem__((2, 4), -1), "yaw reference -1 is outside"),
    (lambda p: p.__setitem__((5, 0), p[4, 0] + 40), "above the per-micro-step limit"),
])
def test_out_of_range_and_too_fast_are_refused(mutate, words: str) -> None:
    p = path()
    mutate(p)
    assert words in (check(p) or "")


def test_the_speed_limit_depends_on_the_interval() -> None:
    fast = path(step=9)                       # 9 units per micro-step on the waist
    assert check(fast, interval_s=0.06) is None          # 166 units/s × 60 ms = 10
    assert "speed limit" in check(fast, interval_s=0.04)  # × 40 ms = 6.6


def test_a_long_interval_does_not_excuse_a_jump() -> None:
    # 490 units in one micro-step is slow on average over 10 s, and a jump all the same
    jump = np.array([HERE, HERE + [490, 0, 0, 0, 0, 0]])
    assert "above the per-micro-step limit (10 units)" in check(jump, interval_s=10.0)
    # the wrist joints may go three times as far (90°/s over 180° against 45°/s over 270°)
    assert check(np.array([HERE, HERE + [0, 0, 0, 30, 0, 0]]), interval_s=1.0) is None
    assert "per-micro-step" in check(np.array([HERE, HERE + [0, 0, 0, 31, 0, 0]]), interval_s=1.0)


def test_one_command_may_not_occupy_the_arm_for_ever() -> None:
    still = np.repeat(HERE[None, :], 10_001, axis=0)  # 600.06 s of doing nothing at 60 ms
    assert "longer than one command may run (600 s)" in check(still)
    assert check(still[:10_000]) is None
    short = Limits.of(ARM, max_command_s=1.0)
    assert "(1 s)" in check(path(20), limits=short)
    with pytest.raises(ValueError):
        Limits.of(ARM, max_command_s=0.0)


def test_a_first_micro_step_far_from_the_arm_is_refused() -> None:
    assert "move the arm to the start" in check(path(), current=HERE + [0, 0, 30, 0, 0, 0])
    assert check(path(), current=HERE + [0, 0, 5, 0, 0, 0]) is None


def test_malformed_input_is_refused() -> None:
    assert "non-empty" in check(np.zeros((0, 6), dtype=int))
    assert "non-empty" in check(np.zeros((3, 5), dtype=int))
    assert "integer" in check(path().astype(float))
    assert "interval" in check(path(), interval_s=0.0)


def test_a_known_obstacle_is_checked_when_asked() -> None:
    sc = load_scenario("one-wall")
    states = WristCentreModel(ARM, sc.world)
    motions = CertifiedMotionValidator(states)
    good = plan(sc, arm=ARM)
    start = good.micro_steps[0]
    assert check(good.micro_steps, current=start, motion_free=motions.free) is None
    # a straight run from start to goal, in steps of at most 7: it goes through the wall
    goal = good.micro_steps[-1]
    n = int(np.ceil(np.abs(goal - start).max() / 7))
    straight = np.round(start + (goal - start) * np.linspace(0, 1, n + 1)[:, None]).astype(int)
    assert "collides" in check(straight, current=start, motion_free=motions.free)
    # the motion from where the arm is to the first micro-step counts too: an arm held
    # inside the wall's shadow may not be sent through it by a plan that starts beside it
    inside = np.array([460, 200, 140, 500, 500, 500])  # wrist centre in the wall
    assert not states.free(inside[None, :3].astype(float))[0]
    assert "micro-step 0 collides" in check(inside[None, :] + [[5, 0, 0, 0, 0, 0]], current=inside,
                                              motion_free=motions.free)


def test_watchdog_is_the_expected_duration_times_1_1_plus_half_a_second() -> None:
    assert watchdog_s(100, 0.06) == pytest.approx(100 * 0.06 * 1.1 + 0.5)
