"""One call from a scenario to a plan: kinematics, collision model, search, micro-steps.

:func:`plan` is what the ``ma2k plan`` command and the tests call. It never raises for a
planning outcome: an unreachable or colliding start or goal, no path, a limit reached all
come back as a :class:`PlanResult` with a status and a reason. It raises
:class:`~ma2k_bus.errors.ConfigError` for bad parameters.

Every solved plan passes :func:`finish`, whoever searched: the micro-steps it returns are
checked here, with this process's own arm and world, exactly (every motion between two
micro-steps certified free, both ends the task's start and goal, references in range, no
increment above the amplitude). A path that fails is never returned as solved: its
status is ``rejected`` and its reason says where it fails. Paths from other processes
(the searchers' half paths) are checked arc by arc first (:func:`route_problem`), so that
a bad one is refused naming who sent it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.arm.kinematics import ik_nearest
from ma2k_bus.arm.model import ArmModel, load_arm
from ma2k_bus.errors import ConfigError, KinematicsError, ScenarioError
from ma2k_bus.microsteps import check_micro_steps, micro_steps
from ma2k_bus.search import SearchConfig, SearchResult, SearchStats, Status, deadline, search
from ma2k_bus.search.astar import GUIDE_SPACING
from ma2k_bus.search.polish import polish
from ma2k_bus.search.shortcut import path_cost, shortcut
from ma2k_bus.world.collision import CertifiedMotionValidator, WholeArmModel, WristCentreModel
from ma2k_bus.world.geometry import World
from ma2k_bus.world.scenario import COLLISION_MODELS, Scenario

#: A collision model the planner searches with.
StateModel = WristCentreModel | WholeArmModel

#: The original thesis's heuristics for the sequential search.
HEURISTICS: dict[str, tuple[float, float]] = {"A": (1.0, 1.0), "B": (1.0, 1.668), "C": (1.0, 100.0)}


@dataclass(frozen=True, kw_only=True)
class PlanOptions:
    """What a plan may override of the scenario, plus limits. None keeps the scenario's value.

    timeout_s: wall-clock limit on the search (None: no limit).
    collision: "wrist-centre" or "whole-arm" over the scenario's model; padding_mm over its
        padding (the whole-arm model's margin, mm).
    current: the arm's current configuration (6 references) used to choose among the start
        pose's IK solutions; None means the arm model's park pose.
    shortcut: straighten the search's path before making micro-steps
        (:mod:`ma2k_bus.search.shortcut`); False follows the search's nodes as the original thesis does.
    polish: after the shortcut, run short searches between the route's vertices of a
        bidirectional or distributed plan's joined path and keep what is cheaper
        (:mod:`ma2k_bus.search.polish`); False keeps the joined path as the trees made it.
        Only with the shortcut.
    distance: the heuristic's distance to the goal, "grid" or "straight", over the scenario's;
        guide_spacing: the guide grid's spacing in units (None: GUIDE_SPACING).
    polish_sequential: polish a sequential plan's route too (off by default: the sequential
        plan is the fast reference a joined path is measured against; on a whole-arm
        workspace the polish can take out much of its route's length for a few tens of
        milliseconds more, docs/SEARCH.md). Only with ``polish`` and the shortcut.
    """

    k1: float | None = None
    k2: float | None = None
    step: int | None = None
    triad: str = "variable"
    repeat_tolerance: int | None = None
    max_nodes: int = 1_000_000
    timeout_s: float | None = None
    current: tuple[int, ...] | None = None
    shortcut: bool = True
    polish: bool = True
    polish_sequential: bool = False
    collision: str | None = None
    padding_mm: float | None = None
    distance: str | None = None
    guide_spacing: int | None = None


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    """A plan: status, the configurations it joins, the search path, the route the
    micro-steps follow (the shortcut path, or the search path itself) and the micro-steps."""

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
    route: NDArray[np.int64] | None = None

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
            "distance": self.config.distance,
            "guide_spacing": self.config.guide_spacing if self.config.distance == "grid" else None,
            "collision": self.extra.get("collision"),
            "padding_mm": self.extra.get("padding_mm"),
            "start": None if self.start_units is None else self.start_units.tolist(),
            "goal": None if self.goal_units is None else self.goal_units.tolist(),
            "micro_steps": self.micro_steps.tolist(),
            "stats": {**self.stats.to_dict(), "micro_steps": len(self.micro_steps),
                      **{k: v for k, v in self.extra.items() if k not in ("collision", "padding_mm")}},
        }


def to_units(arm: ArmModel, q: NDArray[np.float64]) -> NDArray[np.int64]:
    """Joint angles (radians) to the nearest integer references (round half up)."""
    return np.floor(arm.rad_to_units(q) + 0.5).astype(np.int64)


def _empty_stats(t0: float) -> SearchStats:
    return SearchStats(nodes_generated=0, nodes_expanded=0, nodes_stored=0, repeats=0, redirects=0,
                       revised_descendants=0, path_length=0, cost=0.0,
                       wall_time_s=time.perf_counter() - t0)


@dataclass(frozen=True, kw_only=True)
class Task:
    """A scenario made ready to search: configurations in references, collision model."""

    scenario: Scenario
    arm: ArmModel
    config: SearchConfig
    start_units: NDArray[np.int64]
    goal_units: NDArray[np.int64]
    states: StateModel
    motions: CertifiedMotionValidator
    t0: float
    shortcut: bool = True
    polish: bool = True
    polish_sequential: bool = False

    def failed(self, status: Status, reason: str, stats: SearchStats | None = None,
               extra: dict[str, Any] | None = None) -> PlanResult:
        return _failed(self.scenario, self.config, self.t0, status, reason, self.start_units,
                       self.goal_units, stats, extra)


def _failed(scenario: Scenario, config: SearchConfig, t0: float, status: Status, reason: str,
            start: Any = None, goal: Any = None, stats: SearchStats | None = None,
            extra: dict[str, Any] | None = None) -> PlanResult:
    return PlanResult(status=status, reason=reason, scenario=scenario.name, config=config,
                      start_units=start, goal_units=goal, path=np.zeros((0, 3), dtype=np.int64),
                      micro_steps=np.zeros((0, 6), dtype=np.int64), stats=stats or _empty_stats(t0),
                      extra={**(extra or {}), **model_summary(scenario)})


def search_config(scenario: Scenario, arm: ArmModel, options: PlanOptions) -> SearchConfig:
    """The search parameters: the options' overrides over the scenario's values."""
    return SearchConfig(
        step=options.step if options.step is not None else scenario.step,
        k1=options.k1 if options.k1 is not None else scenario.k1,
        k2=options.k2 if options.k2 is not None else scenario.k2,
        triad=options.triad, repeat_tolerance=options.repeat_tolerance,
        max_nodes=options.max_nodes, units_max=arm.units_max,
        distance=options.distance if options.distance is not None else scenario.distance,
        guide_spacing=options.guide_spacing if options.guide_spacing is not None else GUIDE_SPACING)


def with_model(scenario: Scenario, options: PlanOptions | None) -> Scenario:
    """The scenario with the options' collision model and padding over its own."""
    if options is None or (options.collision is None and options.padding_mm is None):
        return scenario
    if options.collision is not None and options.collision not in COLLISION_MODELS:
        raise ConfigError(f"collision must be one of {', '.join(COLLISION_MODELS)}, not {options.collision!r}")
    try:
        return replace(scenario,
                       collision=options.collision if options.collision is not None else scenario.collision,
                       padding_mm=float(options.padding_mm) if options.padding_mm is not None else scenario.padding_mm)
    except ScenarioError as exc:
        raise ConfigError(str(exc)) from None


def collision_model(scenario: Scenario, arm: ArmModel) -> tuple[StateModel, CertifiedMotionValidator]:
    """The scenario's collision model for ``arm`` (its ``collision`` and ``padding_mm``):
    its states and its exact motion check."""
    states: StateModel
    if scenario.collision == "whole-arm":
        states = WholeArmModel(arm, scenario.world, padding_mm=scenario.padding_mm)
    else:
        states = WristCentreModel(arm, scenario.world)
    return states, CertifiedMotionValidator(states)


def model_summary(scenario: Scenario) -> dict[str, Any]:
    """The model a plan was checked with, for its JSON."""
    return {"collision": scenario.collision,
            "padding_mm": scenario.padding_mm if scenario.collision == "whole-arm" else None}


def offender(states: StateModel, world: World, q: ArrayLike) -> str | None:
    """What collides at configuration ``q`` (3 or 6 references), in words, or None: under
    the whole-arm model, with six joints, the exact arm first and then the search's hand
    ball; with three, the search's model."""
    q = np.asarray(q, dtype=np.float64).reshape(-1)
    if isinstance(states, WholeArmModel):
        if len(q) >= 6:
            return states.offender6(q[:6]) or states.offender6(q[:6], ball=True)
        q6 = np.concatenate([q[:3], np.full(3, 500.0)])
        return states.offender6(q6, ball=True)
    where = world.offender(states.wrist_centres(q[None, :3])[0])
    return None if where is None else f"inside '{where}'"


def motions_free(task_states: StateModel, motions: CertifiedMotionValidator, a: NDArray[np.float64],
                 b: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether the motions a[i] → b[i] between arm configurations (N, 6) are free, certified:
    with all six joints (the exact hand) under the whole-arm model, with the first three
    (the wrist centre) under the original one."""
    if isinstance(task_states, WholeArmModel):
        return task_states.motions6_free(a, b)
    return motions.free(a[:, :3], b[:, :3])


def motion_check(scenario: Scenario, arm: ArmModel) -> Any:
    """The scenario's model as a check of six-joint motions, ``(a, b) -> free`` over (N, 6)
    rows, certified: what the robot daemon's optional obstacle re-check calls."""
    states, motions = collision_model(scenario, arm)
    return lambda a, b: motions_free(states, motions, np.asarray(a, dtype=np.float64).reshape(-1, 6),
                                     np.asarray(b, dtype=np.float64).reshape(-1, 6))


def _what_blocks(a: NDArray[np.float64], b: NDArray[np.float64],
                 offender_at: Callable[[NDArray[np.float64]], str | None]) -> str | None:
    """What the straight motion a → b (6 references each) runs into, looked for in quarter
    units with ``offender_at`` (a configuration → what collides there, or None)."""
    n = max(2, int(np.ceil(np.abs(b - a).max())) * 4 + 1)
    for t in np.linspace(0.0, 1.0, n):
        where = offender_at(a + (b - a) * t)
        if where is not None:
            return where
    return None


def approach_problem(scenario: Scenario, arm: ArmModel, here: ArrayLike, start: ArrayLike) -> str | None:
    """Why the arm at ``here`` (6 references) cannot go straight, in joint space, to a
    plan's ``start`` as ``ma2k plan --execute`` sends it there first, or None: that motion
    is certified with the plan's own model (the scenario's), as the plan's own motions are."""
    states, motions = collision_model(scenario, arm)
    a = np.asarray(here, dtype=np.float64).reshape(6)
    b = np.asarray(start, dtype=np.float64).reshape(6)
    if motions_free(states, motions, a[None, :], b[None, :])[0]:
        return None
    where = _what_blocks(a, b, lambda c: offender(states, scenario.world, c))
    inside = f" ({where})" if where else " (it grazes an obstacle)"
    return (f"the arm at {np.asarray(here).astype(int).tolist()} cannot go straight to the plan's start "
            f"{np.asarray(start).astype(int).tolist()}: that motion would pass{inside}; bring the arm to "
            f"the start another way first (e.g. `jog` or `move` to a free pose beside it)")


def prepare(scenario: Scenario, *, arm: ArmModel | None = None,
            options: PlanOptions | None = None) -> Task | PlanResult:
    """Solve the start and goal poses and build the collision model; a failed
    :class:`PlanResult` (invalid start or goal) when that is not possible."""
    t0 = time.perf_counter()
    arm = arm or load_arm()
    options = options or PlanOptions()
    scenario = with_model(scenario, options)
    config = search_config(scenario, arm, options)
    current = np.array(options.current if options.current is not None else arm.park_units)
    try:
        arm.check_units(current)
        start_q = ik_nearest(arm, scenario.start, arm.units_to_rad(current)).q
    except KinematicsError as exc:
        return _failed(scenario, config, t0, Status.INVALID_START, f"start pose: {exc}")
    try:
        goal_q = ik_nearest(arm, scenario.goal, start_q).q
    except KinematicsError as exc:
        return _failed(scenario, config, t0, Status.INVALID_GOAL, f"goal pose: {exc}")
    start_u, goal_u = to_units(arm, start_q), to_units(arm, goal_q)
    states, motions = collision_model(scenario, arm)
    for label, u, status in (("start", start_u, Status.INVALID_START), ("goal", goal_u, Status.INVALID_GOAL)):
        try:
            arm.check_units(u)
        except KinematicsError as exc:
            return _failed(scenario, config, t0, status, f"{label} pose: {exc}", start_u, goal_u)
        if isinstance(states, WholeArmModel):
            where = offender(states, scenario.world, u)
            if where is not None:
                ball = "ball" in where
                why = (f" (the search holds the hand as a {states.hand_ball:g} mm ball about the wrist centre, "
                       "docs/SCENARIOS.md)") if ball else ""
                return _failed(scenario, config, t0, status,
                               f"{label} pose under the whole-arm model: {where}{why}", start_u, goal_u)
            continue
        where = scenario.world.offender(states.wrist_centres(u[None, :3].astype(np.float64))[0])
        if where is not None:
            return _failed(scenario, config, t0, status,
                           f"{label} wrist centre is inside the forbidden region '{where}'", start_u, goal_u)
    return Task(scenario=scenario, arm=arm, config=config, start_units=start_u, goal_units=goal_u,
                states=states, motions=motions, t0=t0,
                shortcut=options.shortcut, polish=options.polish,
                polish_sequential=options.polish_sequential)


def route_problem(task: Task, path: ArrayLike, *, first: ArrayLike | None = None,
                  max_arc: int | None = None) -> str | None:
    """What is wrong with a C-space path (k, 3) as a route for ``task``, in words; None when
    it is one the search could have made: it begins at ``first`` (the task's start by
    default), every arc is at most ``max_arc`` units long (Chebyshev; default twice the
    amplitude, longer than any arc the search makes) and free, checked exactly through the
    very points the micro-steps will take (:func:`~ma2k_bus.search.astar.path_points`)."""
    from ma2k_bus.search.astar import path_points
    pts = np.asarray(path)
    if pts.ndim != 2 or pts.shape[1:] != (3,) or len(pts) == 0:
        return f"a path must be a non-empty (k, 3) array, not shape {pts.shape}"
    first_u = task.start_units[:3] if first is None else np.asarray(first)
    if not np.array_equal(pts[0], first_u):
        return f"it begins at {pts[0].tolist()}, not at {np.asarray(first_u).tolist()}"
    if pts.min() < 0 or pts.max() > task.arm.units_max:
        return f"a node is outside 0..{task.arm.units_max}"
    if len(pts) == 1:
        return None
    step = task.config.step
    longest = 2 * step if max_arc is None else max_arc
    arcs = np.abs(np.diff(pts, axis=0)).max(axis=1)
    if arcs.max() > longest:
        k = int(arcs.argmax())
        return f"arc {k + 1} is {int(arcs[k])} units long, longer than any the search makes ({longest})"
    b = path_points(pts, step)
    a = np.vstack([pts[:1], b[:-1]])
    free = task.motions.free(a.astype(np.float64), b.astype(np.float64))
    if not free.all():
        k = int(np.argmin(free))
        where = offender(task.states, task.scenario.world, b[k].astype(np.float64))
        inside = f" ({where})" if where is not None else ""
        return f"the motion {a[k].tolist()} -> {b[k].tolist()} collides{inside}"
    return None


def finish(task: Task, path: NDArray[np.int64], stats: SearchStats,
           extra: dict[str, Any] | None = None, *, origin: str = "", joined: bool = False) -> PlanResult:
    """Turn a solved search path into the plan's micro-steps (through the shortcut route
    when the task asks for it, polished when the task asks for that too and the path is
    ``joined``, a bidirectional search's joined path, or the task polishes sequential
    plans), and check them exactly; a :class:`PlanResult` with status ``rejected`` when
    they fail (``origin`` says where the path came from, for
    the reason)."""
    t_finish = time.perf_counter()
    start_u, goal_u, config = task.start_units, task.goal_units, task.config
    route = path
    extra = dict(extra or {})
    who = f"{origin}: " if origin else ""
    polishing = task.shortcut and task.polish and (joined or task.polish_sequential)
    if len(path) == 0 or not np.array_equal(path[0], start_u[:3]):
        return task.failed(Status.REJECTED, f"{who}the path does not begin at the start", stats)
    if task.shortcut:
        # the search checked its last gap to the goal through these points: the route's too
        full = path if np.array_equal(path[-1], goal_u[:3]) else np.vstack([path, goal_u[None, :3]])
        route = shortcut(full, step=config.step, motions=task.motions)
        # the micro-steps of the plan through the search's own nodes (what --no-shortcut
        # gives): one per amplitude along each arc, and the start
        extra.update(micro_steps_without_shortcut=path_cost(full, config.step) + 1)
        if polishing:
            before = len(micro_steps(route, start_u, goal_u, config.step))  # what --no-polish gives
            route, done = polish(route, config=config, model=task.states, motions=task.motions)
            extra.update(micro_steps_before_polish=before, polish_searches=done.searches,
                         polish_nodes=done.nodes, polish_splices=done.splices)
        extra["route_vertices"] = len(route)
    extra["shortcut"] = task.shortcut
    extra["polish"] = polishing
    extra.update(model_summary(task.scenario))
    # Only the points a split for the wrist adds are new to the route's arcs, so a "split"
    # plan may fail where "hold" (the arm waits at the route's vertices while the wrist
    # goes on) does not; whichever is returned is checked whole, here, exactly.
    for refine in ("split", "hold"):
        steps = micro_steps(route, start_u, goal_u, config.step, refine=refine)
        problem = micro_steps_problem(task, steps)
        if problem is None:
            break
    if problem is not None:
        return task.failed(Status.REJECTED, f"{who}the micro-steps fail the final check: {problem}", stats)
    # where the plan's time went after its search: the route, its micro-steps, their check
    extra["finish_s"] = time.perf_counter() - t_finish
    return PlanResult(status=Status.SOLVED, reason="", scenario=task.scenario.name, config=config,
                      start_units=start_u, goal_units=goal_u, path=path, micro_steps=steps,
                      stats=replace(stats, wall_time_s=time.perf_counter() - task.t0),
                      extra=extra, route=np.asarray(route, dtype=np.int64))


def micro_steps_problem(task: Task, steps: NDArray[np.int64]) -> str | None:
    """What is wrong with ``steps`` as the task's continuous-path step, or None: well formed
    (:func:`~ma2k_bus.microsteps.check_micro_steps`) and every motion between two
    micro-steps certified free."""
    problem = check_micro_steps(steps, start=task.start_units, goal=task.goal_units, step=task.config.step,
                                units_max=task.arm.units_max)
    if problem is None and len(steps) > 1:
        q = steps.astype(np.float64)
        free = motions_free(task.states, task.motions, q[:-1], q[1:])
        if not free.all():
            k = int(np.argmin(free)) + 1
            states, world = task.states, task.scenario.world
            exact = states.offender6 if isinstance(states, WholeArmModel) else None  # the exact arm only
            where = _what_blocks(q[k - 1], q[k], exact or (lambda c: offender(states, world, c)))
            problem = f"micro-step {k} collides" + (f" ({where})" if where is not None else "")
    return problem


def speedup(sequential_nodes: int, nodes_x: int, nodes_y: int) -> float | None:
    """``T_sequential / max(nodes_x, nodes_y)``: the time of a parallel run goes with its
    larger side. None when neither side generated anything."""
    biggest = max(nodes_x, nodes_y)
    return sequential_nodes / biggest if biggest else None


#: The counters of one search tree, named alike in :class:`SearchStats` and a half path.
COUNTERS = ("nodes_generated", "nodes_expanded", "nodes_stored", "repeats", "redirects", "revised_descendants")


def side_counts(side: Any) -> dict[str, int]:
    """The :data:`COUNTERS` of one side (a :class:`SearchStats` or a half path)."""
    return {name: int(getattr(side, name)) for name in COUNTERS}


def bidirectional_stats(x: Mapping[str, int], y: Mapping[str, int], *, path_length: int, step: int,
                        wall_time_s: float) -> SearchStats:
    """The statistics of a bidirectional plan: each counter is the sum over both trees;
    ``cost`` is the path's, ``step × path_length``, as for the sequential search."""
    return SearchStats(**{name: x[name] + y[name] for name in COUNTERS}, path_length=path_length,
                       cost=float(step * path_length), wall_time_s=wall_time_s)


def bidirectional_extra(*, x: Mapping[str, int], y: Mapping[str, int], half_x: int,
                        half_y: int) -> dict[str, Any]:
    """The bidirectional statistics: each side's counters (``per_side``, ``nodes_x`` and
    ``nodes_y`` its nodes generated) and the two parallelisation factors; ``half_x``/``half_y``
    are the half paths' node counts."""
    from ma2k_bus.search.outcome import parallelisation_factors
    nodes_x, nodes_y = x["nodes_generated"], y["nodes_generated"]
    computational, longitudinal = parallelisation_factors(nodes_x, nodes_y, max(0, half_x - 1),
                                                          max(0, half_y - 1))
    out: dict[str, Any] = {"nodes_x": nodes_x, "nodes_y": nodes_y,
                           "per_side": {"X": dict(x), "Y": dict(y)},
                           "parallelisation_computational": computational,
                           "parallelisation_longitudinal": longitudinal}
    return out


def plan(scenario: Scenario, *, arm: ArmModel | None = None,
         options: PlanOptions | None = None) -> PlanResult:
    """Plan the scenario's continuous-path step with the sequential search."""
    task = prepare(scenario, arm=arm, options=options)
    if isinstance(task, PlanResult):
        return task
    options = options or PlanOptions()
    result: SearchResult = search(task.start_units[:3], task.goal_units[:3], config=task.config,
                                  model=task.states, should_stop=deadline(options.timeout_s))
    guide = {"guide": result.guide} if result.guide is not None else {}
    if not result.solved:
        return task.failed(result.status, result.reason, result.stats, guide)
    # the search's own time (its tree and guide grid included), beside finish_s
    return finish(task, result.path, result.stats, {**guide, "search_s": result.stats.wall_time_s})


#: The original thesis's parallel heuristics, used with K1 = 1, K2 = 100.
BI_HEURISTICS: dict[str, tuple[float, float]] = {"A": (1.0, 12.92), "B": (1.0, 100.0), "C": (100.0, 1.0)}


def plan_bidirectional(scenario: Scenario, *, arm: ArmModel | None = None,
                       options: PlanOptions | None = None, k3: float = 1.0, k4: float = 100.0,
                       k5: int = 4, meeting: str | None = None, meeting_rounds: int | None = None,
                       lag: int | None = None) -> PlanResult:
    """Plan with the two searchers in this process, on the lockstep schedule (the reference
    the distributed run must reproduce). ``meeting``, ``meeting_rounds`` and ``lag`` are
    :class:`~ma2k_bus.search.bidirectional.BiConfig`'s (None: its defaults). ``stats.extra``
    has nodes_x, nodes_y, rounds, batches and batch_nodes."""
    task = prepare(scenario, arm=arm, options=options)
    if isinstance(task, PlanResult):
        return task
    return bidirectional(task, k3=k3, k4=k4, k5=k5, timeout_s=(options or PlanOptions()).timeout_s,
                         meeting=meeting, meeting_rounds=meeting_rounds, lag=lag)


def bidirectional(task: Task, *, k3: float, k4: float, k5: int, timeout_s: float | None,
                  meeting: str | None = None, meeting_rounds: int | None = None,
                  lag: int | None = None) -> PlanResult:
    """:func:`plan_bidirectional` of a prepared task (also the parent's fallback when no
    searchers are left on the bus)."""
    from ma2k_bus.search.bidirectional import DEFAULT_LAG, MEETING_ROUNDS, BiConfig, run_lockstep
    t0 = time.perf_counter()
    cfg = BiConfig(search=task.config, k3=k3, k4=k4, k5=k5, meeting=meeting or "best",
                   meeting_rounds=MEETING_ROUNDS if meeting_rounds is None else meeting_rounds,
                   lag=DEFAULT_LAG if lag is None else lag)
    r = run_lockstep(task.start_units[:3], task.goal_units[:3], config=cfg, model=task.states,
                     should_stop=deadline(timeout_s))
    assert r.stats_x is not None and r.stats_y is not None
    x, y = side_counts(r.stats_x), side_counts(r.stats_y)
    stats = bidirectional_stats(x, y, path_length=max(0, len(r.path) - 1), step=task.config.step,
                                wall_time_s=time.perf_counter() - t0)
    extra = {**bidirectional_extra(x=x, y=y, half_x=len(r.half_x), half_y=len(r.half_y)),
             "rounds": r.rounds, "messages": r.batches, "batch_nodes": r.batch_nodes,
             "k3": k3, "k4": k4, "k5": k5, "meeting_side": r.meeting.side if r.meeting else None,
             "meet": cfg.meeting, "meeting_rounds": cfg.meeting_rounds, "lag": cfg.lag,
             "search_s": stats.wall_time_s}  # both searchers', one after the other
    guide = {"guide": {"X": r.guide_x, "Y": r.guide_y}} if r.guide_x is not None else {}
    if r.status is not Status.SOLVED:
        return task.failed(r.status, r.reason, stats, guide)
    return finish(task, r.path, stats, {**extra, **guide}, joined=True)
