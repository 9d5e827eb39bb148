"""Collision as a function of a configuration, and motion validation between two of them.

The planner sees only the :class:`StateValidator` and :class:`MotionValidator` protocols;
the default state model is the original thesis's (wrist centre only, :class:`WristCentreModel`). A
whole-arm model implements the same two methods.

Configurations here are **reference units** (0–999), real-valued, of the first three
joints (waist, shoulder, elbow), shape (N, 3).

``clearance`` is what lets the search skip work far from obstacles: it is a Chebyshev
radius in reference units around a configuration inside which *every* configuration is
free (negative where the configuration itself collides). The wrist-centre model derives
it from the wrist centre's distance to the nearest forbidden region and a Lipschitz bound
of the wrist centre's motion per unit (:func:`ma2k_bus.arm.kinematics.wrist_lipschitz`).

**One implementation.** Every model here is also data for the compiled search kernel
(:mod:`ma2k_bus.search.kernel`): ``kernel_model`` is its kind and parameter arrays, and the
methods below (clearance, free, wrist centres, motion certification) call the same
compiled functions the search calls. numba is imported when one of them is first used.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import ModuleType
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.arm.kinematics import has_planar_arm, wrist_lipschitz
from ma2k_bus.arm.model import ArmModel
from ma2k_bus.errors import ConfigError
from ma2k_bus.world.geometry import World
from ma2k_bus.world.scenario import DEFAULT_PADDING_MM

#: Default motion-check resolution: samples at most this many reference units apart
#: (Chebyshev). One unit is 0.27° of a major joint; with the shipped geometry the wrist
#: centre moves at most 5.9 mm between two samples (``wrist_lipschitz``).
DEFAULT_MOTION_RESOLUTION = 1.0
#: Certification bisects a motion down to pieces this long (units) before it calls it
#: colliding.
DEFAULT_MIN_PIECE = 1e-3


def _kernel() -> ModuleType:
    from ma2k_bus.search.compiled import kernel
    return kernel()


def _points(q: object) -> NDArray[np.float64]:
    """Configurations (…, ≥ 3; extra columns ignored) as the kernel takes them: a C-ordered
    float (N, 3) array."""
    arr = np.asarray(q, dtype=np.float64)
    return np.ascontiguousarray(arr[..., :3].reshape(-1, 3))


class StateValidator(Protocol):
    """Tells which configurations are collision-free, and how far from a collision."""

    def free(self, q_units: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``q_units`` (N, 3) reference units → (N,) True where the configuration is free."""
        ...

    def clearance(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 3) → (N,): a Chebyshev radius (units) of free configurations around each
        one, ≥ 0 where it is free and < 0 where it collides."""
        ...


class MotionValidator(Protocol):
    """Tells which straight C-space motions are collision-free (end points included)."""

    def free(self, a: NDArray[np.float64], b: NDArray[np.float64],
             clear_a: NDArray[np.float64] | None = None,
             clear_b: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        """Motions a[i] → b[i], shapes (N, 3) → (N,) True where the whole motion is free.
        ``clear_a``/``clear_b`` are the ends' clearances when the caller knows them (NaN
        where it does not); a validator may use them instead of computing them again."""
        ...


class WristCentreModel:
    """The original thesis's collision model: a configuration collides when its wrist
    centre is inside an obstacle (boxes are closed) or lower than the floor clearance."""

    def __init__(self, arm: ArmModel, world: World) -> None:
        from ma2k_bus.search import kernel_layout as kl
        self.arm = arm
        self.world = world
        self.mm_per_unit = wrist_lipschitz(arm)
        j = arm.joints[:3]
        p = np.zeros(kl.WP_SIZE)
        p[kl.WP_MIN_PIECE] = DEFAULT_MIN_PIECE
        planar = has_planar_arm(arm)
        p[kl.WP_PLANAR] = 1.0 if planar else 0.0
        p[kl.WP_LO:kl.WP_LO + 3] = arm.lo[:3]
        p[kl.WP_SCALE:kl.WP_SCALE + 3] = arm.rad_per_unit[:3]
        for i, joint in enumerate(j):
            p[kl.WP_OFFSET + i], p[kl.WP_D + i] = joint.offset, joint.d
            p[kl.WP_A + i], p[kl.WP_ALPHA + i] = joint.a, joint.alpha
        p[kl.WP_FLOOR], p[kl.WP_MM_PER_UNIT] = world.floor_clearance, self.mm_per_unit
        # Local Lipschitz bound (planar arms): the wrist centre moves at most
        # r·Δt1 + d·Δt2 + a3·Δt3, r its distance from the waist axis and d from the
        # shoulder, both of which grow by at most mm_per_unit·ρ inside a ball of radius ρ;
        # so ρ·(b + grow·ρ) <= distance, b = r·rpu1 + d·rpu2 + |a3|·rpu3, is a free radius.
        rpu = arm.rad_per_unit
        p[kl.WP_RPU1], p[kl.WP_RPU2] = rpu[0], rpu[1]
        p[kl.WP_LEVER3] = abs(j[2].a) * float(rpu[2])
        p[kl.WP_GROW] = self.mm_per_unit * float(rpu[0] + rpu[1])
        boxes = np.array([tuple(b.lo) + tuple(b.hi) for b in world.boxes], dtype=np.float64).reshape(-1, 6)
        self.kernel_model = (kl.WRIST_CENTRE, p, boxes)
        self._box_lo = boxes[:, :3].reshape(1, -1, 3)
        self._box_hi = boxes[:, 3:].reshape(1, -1, 3)

    def wrist_centres(self, q_units: ArrayLike) -> NDArray[np.float64]:
        """Wrist-centre positions (..., 3) mm of configurations (..., ≥ 3) in reference units."""
        q = np.asarray(q_units, dtype=np.float64)
        out = _kernel().wrist_points(self.kernel_model[1], _points(q))
        return out.reshape(q.shape[:-1] + (3,))

    def free(self, q_units: NDArray[np.float64]) -> NDArray[np.bool_]:
        return self.clearance(q_units) >= 0

    def clearance_mm(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance (mm) from each wrist centre to the nearest forbidden region; −1 inside."""
        w = self.wrist_centres(q_units).reshape(-1, 3)
        above = w[:, 2] - self.world.floor_clearance
        if self._box_lo.shape[1]:
            p = w[:, None, :]
            gap = np.maximum(np.maximum(self._box_lo - p, p - self._box_hi), 0.0)
            dist = np.sqrt((gap * gap).sum(axis=2))
            inside = (dist <= 0.0).any(axis=1)
            nearest = np.minimum(dist.min(axis=1), above)
        else:
            inside = np.zeros(len(w), dtype=bool)
            nearest = above
        return np.where(inside | (above < 0), -1.0, nearest)

    def clearance_point(self, q: Sequence[float]) -> float:
        """:meth:`clearance` of one configuration ``[w, s, e]`` (units)."""
        return float(_kernel().clearance(*self.kernel_model, float(q[0]), float(q[1]), float(q[2])))

    def clearance(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]:
        return _kernel().clearances(*self.kernel_model, _points(q_units))


#: Names of the links, by the kernel's link codes.
LINK_NAMES = ("upper arm", "forearm", "hand")


class WholeArmModel:
    """The whole arm against boxes grown by ``padding_mm`` and the floor: the upper arm
    (shoulder → elbow), the forearm (elbow → wrist centre) and the hand with its gripper
    (wrist centre → frame-4 origin → … → tool point) as capsules, their radii from the arm
    file's [links] (docs/ARM.md). The floor is the plane ``z = world.floor_clearance``:
    every link, with its radius and the padding, stays above it.

    The search holds waist, shoulder and elbow only; in it (:meth:`free`,
    :meth:`clearance`, the kernel's kind ``WHOLE_ARM``) the hand is the ball about the wrist
    centre that holds it in any wrist pose (radius: the hand's length to the tool point plus
    its radius). The six-joint methods (:meth:`clearance6`, :meth:`motions6_free`,
    :meth:`offender6`) use the exact hand: the plan's final check."""

    def __init__(self, arm: ArmModel, world: World, *, padding_mm: float = DEFAULT_PADDING_MM) -> None:
        from ma2k_bus.search import kernel_layout as kl
        if not has_planar_arm(arm):
            raise ConfigError("the whole-arm model needs the MA2000 structure of waist, shoulder and elbow "
                              "(a1 = 0, alpha1 = +90°, d2 = d3 = 0, alpha2 = alpha3 = 0)")
        if isinstance(padding_mm, bool) or not math.isfinite(padding_mm) or not 0 <= padding_mm <= 500:
            raise ConfigError(f"padding must be a number of mm in 0..500, not {padding_mm!r}")
        self.arm = arm
        self.world = world
        self.padding_mm = float(padding_mm)
        base = WristCentreModel(arm, world)
        p = np.zeros(kl.WA_SIZE)
        p[:kl.WP_SIZE] = base.kernel_model[1]
        links, j = arm.links, arm.joints
        p[kl.WA_R_UPPER], p[kl.WA_R_FORE], p[kl.WA_R_HAND] = (links.upper_arm_radius, links.forearm_radius,
                                                               links.hand_radius)
        p[kl.WA_PAD] = self.padding_mm
        self.hand_length = sum(abs(j[i].a) + abs(j[i].d) for i in range(3, 6)) + links.tool
        self.hand_ball = self.hand_length + links.hand_radius
        p[kl.WA_HAND_BALL] = self.hand_ball
        p[kl.WA_TOOL] = links.tool
        p[kl.WA_LO6:kl.WA_LO6 + 3] = arm.lo[3:]
        p[kl.WA_SCALE6:kl.WA_SCALE6 + 3] = arm.rad_per_unit[3:]
        for i in range(3):
            joint = j[3 + i]
            p[kl.WA_OFFSET6 + i], p[kl.WA_D6 + i] = joint.offset, joint.d
            p[kl.WA_A6 + i], p[kl.WA_ALPHA6 + i] = joint.a, joint.alpha
        p[kl.WA_L_UPPER] = link_lipschitz(arm, 2)
        p[kl.WA_L_FORE] = link_lipschitz(arm, 3)
        p[kl.WA_L_HAND] = link_lipschitz(arm, 6)
        self.kernel_model = (kl.WHOLE_ARM, p, base.kernel_model[2])
        self._base = base

    def wrist_centres(self, q_units: ArrayLike) -> NDArray[np.float64]:
        """Wrist-centre positions (..., 3) mm of configurations (..., ≥ 3) in reference units."""
        return self._base.wrist_centres(q_units)

    def free(self, q_units: NDArray[np.float64]) -> NDArray[np.bool_]:
        return self.clearance(q_units) >= 0

    def clearance(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]:
        return _kernel().clearances(*self.kernel_model, _points(q_units))

    def clearance_point(self, q: Sequence[float]) -> float:
        """:meth:`clearance` of one configuration ``[w, s, e]`` (units)."""
        return float(_kernel().clearance(*self.kernel_model, float(q[0]), float(q[1]), float(q[2])))

    def chains(self, q6: ArrayLike) -> NDArray[np.float64]:
        """The model's points (N, 7, 3) mm of six-joint configurations (N, 6): shoulder,
        elbow, wrist centre, frames 4, 5, 6 and the tool point."""
        return _kernel().arm_chains(self.kernel_model[1], _six(q6))

    def clearance6(self, q6: ArrayLike) -> NDArray[np.float64]:
        """The exact model's clearance (units, Chebyshev over six joints) of (N, 6)."""
        return _kernel().clearances6(self.kernel_model[1], self.kernel_model[2], _six(q6))

    def motions6_free(self, a6: ArrayLike, b6: ArrayLike, *, min_piece: float = DEFAULT_MIN_PIECE) -> NDArray[np.bool_]:
        """Whether each six-joint straight motion a[i] → b[i] is free under the exact model
        (certified: balls and bisection, as the search's motions)."""
        params = self.kernel_model[1].copy()
        params[0] = min_piece
        return _kernel().certify6_many(params, self.kernel_model[2], _six(a6), _six(b6))

    def offender6(self, q6: ArrayLike, *, ball: bool = False) -> str | None:
        """What collides at one six-joint configuration, in words ("the forearm is in
        'wall'"), or None. ``ball``: the hand as the search's ball, not its capsules."""
        link, hit = _kernel().offender6(self.kernel_model[1], self.kernel_model[2],
                                        _six(q6)[0], bool(ball))
        if link < 0:
            return None
        what = "below the floor" if hit == -1 else f"in '{self.world.boxes[hit].name}'"
        name = "hand's ball (the hand in any wrist pose)" if (ball and link == 2) else LINK_NAMES[link]
        return f"the {name} is {what} (padding {self.padding_mm:g} mm)"


def link_lipschitz(arm: ArmModel, end: int) -> float:
    """A bound (mm per reference unit, Chebyshev over the six joints) on how far any point
    of the link ending at frame ``end`` (2: upper arm, 3: forearm, 6: the hand to the tool
    point) moves: ``sum_i lever_i · rad_per_unit_i``, ``lever_i`` the sum of the lengths
    (|a| of rows i..end, |d| of rows i+1..end, the tool for the hand) from joint i's axis."""
    j, rpu = arm.joints, arm.rad_per_unit
    tool = arm.links.tool if end == 6 else 0.0
    total = 0.0
    for i in range(end):
        lever = sum(abs(j[k].a) for k in range(i, end)) + sum(abs(j[k].d) for k in range(i + 1, end)) + tool
        total += lever * float(rpu[i])
    return total


def _six(q: object) -> NDArray[np.float64]:
    arr = np.asarray(q, dtype=np.float64)
    return np.ascontiguousarray(arr.reshape(-1, 6))


class CSpaceBoxes:
    """Closed axis-aligned boxes ``lo <= q <= hi`` given directly in reference units: a
    collision model without an arm, for studies and tests of the search alone. Its
    clearance is the exact Chebyshev distance to the nearest box, less a hair (negative
    inside or on a box)."""

    def __init__(self, boxes: Sequence[tuple[ArrayLike, ArrayLike]] = (), *,
                 min_piece: float = DEFAULT_MIN_PIECE) -> None:
        from ma2k_bus.search import kernel_layout as kl
        rows = [tuple(np.asarray(lo, dtype=np.float64).reshape(3)) + tuple(np.asarray(hi, dtype=np.float64).reshape(3))
                for lo, hi in boxes]
        arr = np.array(rows, dtype=np.float64).reshape(-1, 6)
        if not np.all(arr[:, :3] <= arr[:, 3:]):
            raise ConfigError("a box's lo must not exceed its hi")
        p = np.zeros(kl.CP_SIZE)
        p[kl.CP_MIN_PIECE] = min_piece
        self.kernel_model = (kl.CSPACE_BOXES, p, arr)

    def clearance(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]:
        return _kernel().clearances(*self.kernel_model, _points(q_units))

    def free(self, q_units: NDArray[np.float64]) -> NDArray[np.bool_]:
        return self.clearance(q_units) >= 0


class SampledMotionValidator:
    """Checks a straight motion by sampling it so that consecutive samples (and the start)
    are at most ``resolution`` reference units apart in every joint. The start state is
    assumed valid (it is a node the search already holds); the end state is checked.

    A thin obstacle, or an obstacle's edge, can lie between two samples: the planner uses
    :class:`CertifiedMotionValidator`; this one is the simple reference."""

    def __init__(self, states: StateValidator, resolution: float = DEFAULT_MOTION_RESOLUTION) -> None:
        if not resolution > 0 or not math.isfinite(resolution):
            raise ConfigError(f"motion resolution must be a positive number of units, not {resolution}")
        self.states = states
        self.resolution = float(resolution)

    def free(self, a: NDArray[np.float64], b: NDArray[np.float64],
             clear_a: NDArray[np.float64] | None = None,
             clear_b: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        if len(a) == 0:
            return np.zeros(0, dtype=bool)
        delta = b - a
        n = max(1, math.ceil(float(np.abs(delta).max()) / self.resolution - 1e-9))
        t = np.arange(1, n + 1, dtype=np.float64) / n
        pts = a[:, None, :] + delta[:, None, :] * t[None, :, None]
        return self.states.free(pts.reshape(-1, 3)).reshape(len(a), n).all(axis=1)


class CertifiedMotionValidator:
    """Checks straight motions exactly, not just at samples: a motion is free only when the
    free balls (``StateValidator.clearance``) of points along it cover it.

    Both ends' clearances are computed (or taken from the caller); an end in collision
    condemns the motion; if the two balls together reach across (their radii add up to more
    than the motion's Chebyshev length) the motion is free. Otherwise it is bisected, the
    midpoint's clearance computed, and each half treated the same way. A piece still
    uncovered when shorter than ``min_piece`` units is taken as colliding: the motion grazes
    an obstacle closer than the arithmetic can tell. So no obstacle is jumped, however thin,
    and no motion is called free for having fallen between two samples. This is the
    compiled :func:`~ma2k_bus.search.kernel.certify`, the search's own.
    """

    def __init__(self, states: StateValidator, *, min_piece: float = DEFAULT_MIN_PIECE) -> None:
        if not 0 < min_piece < 1 or not math.isfinite(min_piece):
            raise ConfigError(f"min_piece must be in (0, 1) units, not {min_piece}")
        model = getattr(states, "kernel_model", None)
        if model is None:
            raise ConfigError(f"{type(states).__name__} is not a model the compiled kernel can check")
        self.states = states
        self.min_piece = float(min_piece)
        kind, params, boxes = model
        params = params.copy()
        params[0] = self.min_piece
        self.kernel_model = (kind, params, boxes)

    def free(self, a: NDArray[np.float64], b: NDArray[np.float64],
             clear_a: NDArray[np.float64] | None = None,
             clear_b: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        pa, pb = _points(a), _points(b)
        m = len(pa)
        return _kernel().certify_many(*self.kernel_model, pa, pb, _values(clear_a, m), _values(clear_b, m))

    def farthest_pass(self, points: ArrayLike, step: int) -> NDArray[np.int64]:
        """One shortcut pass over integer points (k, 3) whose consecutive arcs are free, in
        one call of the kernel (:func:`~ma2k_bus.search.kernel.farthest_pass`): the
        indices of the points it keeps, the first and the last included."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.int64).reshape(-1, 3))
        return _kernel().farthest_pass(*self.kernel_model, pts, int(step))

    def arcs_free(self, a: ArrayLike, b: ArrayLike, step: int) -> NDArray[np.bool_]:
        """Whether each integer arc a[i] → b[i] is free as the micro-steps make it: through
        the rounded points of :func:`~ma2k_bus.search.astar.arc_points`, each motion certified."""
        pa = np.ascontiguousarray(np.asarray(a, dtype=np.int64).reshape(-1, 3))
        pb = np.ascontiguousarray(np.asarray(b, dtype=np.int64).reshape(-1, 3))
        return _kernel().arc_free_many(*self.kernel_model, pa, pb, int(step))


def _values(values: object, m: int) -> NDArray[np.float64]:
    """(N,) clearances as a float array, NaN for None."""
    if values is None:
        return np.full(m, math.nan)
    return np.ascontiguousarray(np.asarray(values, dtype=np.float64).reshape(m))
