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
    (lambda p: p.__setitem__((5, 0), p[4, 0] + 40), "above its speed limit"),
])
def test_out_of_range_and_too_fast_are_refused(mutate, words: str) -> None:
    p = path()
    mutate(p)
    assert words in (check(p) or "")


def test_the_speed_limit_depends_on_the_interval() -> None:
    fast = path(step=9)                       # 9 units per micro-step on the waist
    assert check(fast, interval_s=0.06) is None          # 166 units/s × 60 ms = 10
    assert "speed limit" in check(fast, interval_s=0.04)  # × 40 ms = 6.6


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


def test_watchdog_is_the_expected_duration_times_1_1_plus_half_a_second() -> None:
    assert watchdog_s(100, 0.06) == pytest.approx(100 * 0.06 * 1.1 + 0.5)
