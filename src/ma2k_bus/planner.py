"""One call from a scenario to a plan: kinematics, collision model, search, micro-steps.

:func:`plan` is what the ``ma2k plan`` command and the tests call. It never raises for a
planning outcome: an unreachable or colliding start or goal, no path, a limit reached all
come back as a :class:`PlanResult` with a status and a reason. It raises
:class:`~ma2k_bus.errors.ConfigError` for bad parameters.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ma2k_bus.arm.kinematics import ik, ik_nearest
from ma2k_bus.arm.model import ArmModel, load_arm
from ma2k_bus.errors import KinematicsError
from ma2k_bus.microsteps import check_micro_steps, micro_steps
from ma2k_bus.search import SearchConfig, SearchResult, SearchStats, Status, deadline, search
from ma2k_bus.world.collision import CertifiedMotionValidator, WristCentreModel
from ma2k_bus.world.scenario import Scenario

#: The seed's heuristics for the sequential search (thesis §6.4.2).
HEURISTICS: dict[str, tuple[float, float]] = {"A": (1.0, 1.0), "B": (1.0, 1.668), "C": (1.0, 100.0)}


@dataclass(frozen=True, kw_only=True)
class PlanOptions:
    """What a plan may override of the scenario, plus limits. None keeps the scenario's value.

    timeout_s: wall-clock limit on the search (None: no limit).
    current: the arm's current configuration (6 references) used to choose among the start
        pose's IK solutions; None means the arm model's park pose.
    """

    k1: float | None = None
    k2: float | None = None
    step: int | None = None
    triad: str = "variable"
    repeat_tolerance: int | None = None
    max_nodes: int = 1_000_000
    timeout_s: float | None = None
    current: tuple[int, ...] | None = None


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    """A plan: status, the configurations it joins, the search path and the micro-steps."""

    status: Status
    reason: str
    scenario: str
    config: SearchConfig
    start_units: NDArray[np.int64] | None
    goal_units: NDArray[np.int64] | None
    path: NDArray[np.int64]
    micro_steps: NDArray[np.int64]
    stats: SearchStats
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    def to_json(self) -> dict[str, Any]:
        """The ``ma2k plan --json`` object."""
        return {
            "status": self.status.value,
            "reason": self.reason,
            "scenario": self.scenario,
            "step": self.config.step,
            "k1": self.config.k1,
            "k2": self.config.k2,
            "triad": self.config.triad,
            "repeat_tolerance": self.config.tolerance,
            "start": None if self.start_units is None else self.start_units.tolist(),
            "goal": None if self.goal_units is None else self.goal_units.tolist(),
            "micro_steps": self.micro_steps.tolist(),
            "stats": {**self.stats.to_dict(), "micro_steps": len(self.micro_steps), **self.extra},
        }


def to_units(arm: ArmModel, q: NDArray[np.float64]) -> NDArray[np.int64]:
    """Joint angles (radians) to the nearest integer references (round half up)."""
    return np.floor(arm.rad_to_units(q) + 0.5).astype(np.int64)


def _empty_stats(t0: float) -> SearchStats:
    return SearchStats(nodes_generated=0, nodes_expanded=0, nodes_stored=0, repeats=0, redirects=0,
                       revised_descendants=0, path_length=0, cost=0.0,
                       wall_time_s=time.perf_counter() - t0)


def plan(scenario: Scenario, *, arm: ArmModel | None = None,
         options: PlanOptions | None = None) -> PlanResult:
    """Plan the scenario's continuous-path step with the sequential search."""
    t0 = time.perf_counter()
    arm = arm or load_arm()
    options = options or PlanOptions()
    config = SearchConfig(
        step=options.step if options.step is not None else scenario.step,
        k1=options.k1 if options.k1 is not None else scenario.k1,
        k2=options.k2 if options.k2 is not None else scenario.k2,
        triad=options.triad, repeat_tolerance=options.repeat_tolerance,
        max_nodes=options.max_nodes, units_max=arm.units_max)
    stop = deadline(options.timeout_s)
    empty = np.zeros((0, 3), dtype=np.int64)
    no_steps = np.zeros((0, 6), dtype=np.int64)

    def failed(status: Status, reason: str, start: Any = None, goal: Any = None,
               stats: SearchStats | None = None) -> PlanResult:
        return PlanResult(status=status, reason=reason, scenario=scenario.name, config=config,
                          start_units=start, goal_units=goal, path=empty, micro_steps=no_steps,
                          stats=stats or _empty_stats(t0))

    current = np.array(options.current if options.current is not None else arm.park_units)
    try:
        arm.check_units(current)
        start_q = ik_nearest(arm, scenario.start, arm.units_to_rad(current)).q
    except KinematicsError as exc:
        return failed(Status.INVALID_START, f"start pose: {exc}")
    try:
        goal_q = ik_nearest(arm, scenario.goal, start_q).q
    except KinematicsError as exc:
        return failed(Status.INVALID_GOAL, f"goal pose: {exc}")
    start_u, goal_u = to_units(arm, start_q), to_units(arm, goal_q)
    for label, u, status in (("start", start_u, Status.INVALID_START), ("goal", goal_u, Status.INVALID_GOAL)):
        try:
            arm.check_units(u)
        except KinematicsError as exc:
            return failed(status, f"{label} pose: {exc}", start_u, goal_u)

    states = WristCentreModel(arm, scenario.world)
    motions = CertifiedMotionValidator(states)
    for label, u, status in (("start", start_u, Status.INVALID_START), ("goal", goal_u, Status.INVALID_GOAL)):
        where = scenario.world.offender(states.wrist_centres(u[None, :3].astype(np.float64))[0])
        if where is not None:
            return failed(status, f"{label} wrist centre is inside the forbidden region '{where}'",
                          start_u, goal_u)

    result: SearchResult = search(start_u[:3], goal_u[:3], config=config, clearance=states.clearance,
                                  motion_free=motions.free, should_stop=stop)
    if not result.solved:
        return failed(result.status, result.reason, start_u, goal_u, result.stats)
    # The search checked every arc through the points micro_steps puts on it; only the
    # points a split for the wrist adds are new, so a "split" plan is checked again and
    # "hold" (the arm waits at the path's nodes) is the fallback.
    for refine in ("split", "hold"):
        steps = micro_steps(result.path, start_u, goal_u, config.step, refine=refine)
        problem = check_micro_steps(steps, start=start_u, goal=goal_u, step=config.step,
                                    units_max=arm.units_max)
        if problem is None and refine == "split":
            arm_steps = steps[:, :3].astype(np.float64)
            free = motions.free(arm_steps[:-1], arm_steps[1:]) if len(steps) > 1 else np.ones(0, bool)
            if not free.all():
                problem = f"micro-step {int(np.argmin(free)) + 1} collides"
        if problem is None:
            break
    if problem is not None:  # a defect, not an outcome: say it loudly
        raise AssertionError(f"planner produced invalid micro-steps: {problem}")
    return PlanResult(status=Status.SOLVED, reason="", scenario=scenario.name, config=config,
                      start_units=start_u, goal_units=goal_u, path=result.path, micro_steps=steps,
                      stats=replace(result.stats, wall_time_s=time.perf_counter() - t0))
