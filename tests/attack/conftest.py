"""Fixtures of the attack suite: the rig (:mod:`attack_rig`), stopped after the folder's
last test, the reference answers computed in this process, and the robot daemons at
known poses."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from attack_rig import PARK, Rig, goto, stop_motion


_RIGS: list[Rig] = []


@pytest.fixture(scope="session")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    """The rig, for every test of this folder; stopped when the last of them ends (the rest
    of the suite checks that nothing of this interpreter's is left running)."""
    r = Rig(tmp_path_factory.mktemp("attack-logs"))
    _RIGS.append(r)
    try:
        up = [r.searcher("sa"), r.searcher("sb"), r.robotd("r-plain"),
              r.robotd("r-wall", "--scenario", "one-wall")]
        r.wait_up(*up)
        yield r
    finally:
        r.close()


@pytest.hookimpl(trylast=True)  # after the test's own fixtures are torn down
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> None:
    if nextitem is None or Path(nextitem.path).parent != Path(__file__).parent:
        while _RIGS:
            _RIGS.pop().close()


@pytest.fixture(scope="session")
def reference() -> np.ndarray:
    """The lockstep plan's micro-steps on the reference task, computed in this process."""
    from ma2k_bus.planner import plan_bidirectional
    from ma2k_bus.world import load_scenario
    return plan_bidirectional(load_scenario("one-wall"), k3=1.0, k4=100.0, k5=4).micro_steps


@pytest.fixture(scope="session")
def task_ends() -> tuple[list[int], list[int]]:
    """The reference task's start and goal (six references each)."""
    from ma2k_bus.planner import prepare
    from ma2k_bus.world import load_scenario
    t = prepare(load_scenario("one-wall"))
    return t.start_units.tolist(), t.goal_units.tolist()


@pytest.fixture(scope="session")
def in_the_wall() -> Any:
    """Which configurations (k, >= 3 references) put the wrist centre more than 10 mm deep
    inside the reference task's wall, by the project's own kinematics: a motion through
    the wall, not the few millimetres a servo's tracking error takes the arm past a plan
    that keeps 4 mm from it (a finding of its own, measure.py's executed clearance)."""
    from ma2k_bus.planner import prepare
    from ma2k_bus.world import load_scenario
    task = prepare(load_scenario("one-wall"))
    wall = next(b for b in task.scenario.world.boxes if b.name == "wall")
    lo, hi = np.array(wall.lo) + 10.0, np.array(wall.hi) - 10.0

    def inside(q: Any) -> Any:
        w = task.states.wrist_centres(np.asarray(q, dtype=np.float64)[:, :3])
        return ((w > lo) & (w < hi)).all(axis=1)
    return inside


@pytest.fixture
def plain(rig: Rig) -> Iterator[str]:
    """``r-plain``, idle at the park pose; left still after the test."""
    stop_motion(rig, "r-plain")
    goto(rig, "r-plain", PARK)
    yield "r-plain"
    stop_motion(rig, "r-plain")


@pytest.fixture
def walled(rig: Rig, task_ends: Any) -> Iterator[str]:
    """``r-wall``, idle at the reference task's start; left still after the test."""
    stop_motion(rig, "r-wall")
    goto(rig, "r-wall", task_ends[0])
    yield "r-wall"
    stop_motion(rig, "r-wall")

