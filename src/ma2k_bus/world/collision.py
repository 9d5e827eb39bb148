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
A model that cannot bound it returns 0 for free configurations.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.arm.kinematics import has_planar_arm, wrist_centre, wrist_centre_fast, wrist_lipschitz
from ma2k_bus.arm.model import ArmModel
from ma2k_bus.errors import ConfigError
from ma2k_bus.world.geometry import World

#: Default motion-check resolution: samples at most this many reference units apart
#: (Chebyshev). One unit is 0.27° of a major joint; with the shipped geometry the wrist
#: centre moves at most 5.9 mm between two samples (``wrist_lipschitz``).
DEFAULT_MOTION_RESOLUTION = 1.0
_SCALAR_BATCH = 8  # batches up to this size are computed in plain Python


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
    """The original thesis's collision model: a configuration collides when its wrist centre is inside
    an obstacle (boxes are closed) or lower than the floor clearance."""

    def __init__(self, arm: ArmModel, world: World) -> None:
        self.arm = arm
        self.world = world
        self._lo = arm.lo[:3]
        self._scale = arm.rad_per_unit[:3]
        self._fk = wrist_centre_fast if has_planar_arm(arm) else wrist_centre
        self.mm_per_unit = wrist_lipschitz(arm)
        self._box_lo = np.array([b.lo for b in world.boxes], dtype=np.float64).reshape(1, -1, 3)
        self._box_hi = np.array([b.hi for b in world.boxes], dtype=np.float64).reshape(1, -1, 3)
        # Local Lipschitz bound (planar arms): the wrist centre moves at most
        # r·Δt1 + d·Δt2 + a3·Δt3, r its distance from the waist axis and d from the
        # shoulder, both of which grow by at most mm_per_unit·ρ inside a ball of radius ρ;
        # so ρ·(b + grow·ρ) <= distance, b = r·rpu1 + d·rpu2 + |a3|·rpu3, is a free radius.
        self._local: tuple[float, float, float, float, float] | None = None
        if has_planar_arm(arm):
            rpu = arm.rad_per_unit
            self._local = (float(rpu[0]), float(rpu[1]), abs(arm.joints[2].a) * float(rpu[2]),
                           self.mm_per_unit * float(rpu[0] + rpu[1]), arm.joints[0].d)
        self._scalar = self._make_scalar()
        if self._scalar is not None:  # the plain-Python function itself: one call less per point
            self.clearance_point = self._scalar  # type: ignore[method-assign]

    def wrist_centres(self, q_units: ArrayLike) -> NDArray[np.float64]:
        """Wrist-centre positions (N, 3) mm of configurations in reference units."""
        q = np.asarray(q_units, dtype=np.float64)[..., :3]
        return self._fk(self.arm, self._lo + q * self._scale)

    def free(self, q_units: NDArray[np.float64]) -> NDArray[np.bool_]:
        return ~self.world.forbidden(self.wrist_centres(q_units))

    def clearance_mm(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance (mm) from each wrist centre to the nearest forbidden region; −1 inside."""
        return self._clearance_mm(self.wrist_centres(q_units).reshape(-1, 3))

    def _clearance_mm(self, w: NDArray[np.float64]) -> NDArray[np.float64]:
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

    def clearance_point(self, q: list[float]) -> float:
        """:meth:`clearance` of one configuration ``[w, s, e]`` (units), in plain Python."""
        if self._scalar is None:
            return float(self.clearance(np.array([q], dtype=np.float64))[0])
        return self._scalar(q)

    def clearance(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]:
        if isinstance(q_units, list) and len(q_units) <= _SCALAR_BATCH and self._scalar is not None:
            return np.array([self._scalar(row) for row in q_units])  # the search's usual call
        q = np.asarray(q_units, dtype=np.float64).reshape(-1, 3)
        if len(q) <= _SCALAR_BATCH and self._scalar is not None:
            return np.array([self._scalar(row) for row in q.tolist()])
        w = self.wrist_centres(q).reshape(-1, 3)
        mm = self._clearance_mm(w)
        if self._local is None:
            return np.where(mm < 0, -1.0, mm / self.mm_per_unit)
        rpu1, rpu2, lever3, grow, d1 = self._local
        r = np.hypot(w[:, 0], w[:, 1])
        b = r * rpu1 + np.hypot(r, w[:, 2] - d1) * rpu2 + lever3
        radius = 2.0 * mm / (b + np.sqrt(b * b + 4.0 * grow * np.maximum(mm, 0.0)))
        return np.where(mm < 0, -1.0, radius)

    def _make_scalar(self) -> Callable[[list[float]], float] | None:
        """The clearance of one configuration in plain Python: a search expansion adds one
        or two nodes, and numpy's per-call cost dwarfs the arithmetic at that size."""
        if not has_planar_arm(self.arm):
            return None
        j1, j2, j3 = self.arm.joints[:3]
        lo1, lo2, lo3 = (float(v) for v in self._lo)
        s1, s2, s3 = (float(v) for v in self._scale)
        o1, o2, o3 = j1.offset, j2.offset, j3.offset
        a2, a3, d1 = j2.a, j3.a, j1.d
        floor = self.world.floor_clearance
        # per box, only the axes it bounds: (axis, lo, hi)
        boxes = [tuple((k, lo, hi) for k, (lo, hi) in enumerate(zip(b.lo, b.hi))
                       if not (lo == -math.inf and hi == math.inf)) for b in self.world.boxes]
        assert self._local is not None
        rpu1, rpu2, lever3, grow, _ = self._local
        cos, sin, sqrt, hypot = math.cos, math.sin, math.sqrt, math.hypot

        def clearance(q: list[float]) -> float:
            t1 = lo1 + q[0] * s1 + o1
            t2 = lo2 + q[1] * s2 + o2
            t23 = t2 + (lo3 + q[2] * s3) + o3  # the same order of additions as wrist_centre_fast
            r = a2 * cos(t2) + a3 * cos(t23)
            p = (r * cos(t1), r * sin(t1), d1 + a2 * sin(t2) + a3 * sin(t23))
            best = p[2] - floor
            if best < 0:
                return -1.0
            for axes in boxes:
                sq = 0.0
                for k, l, h in axes:
                    c = p[k]
                    if c < l:
                        sq += (l - c) * (l - c)
                    elif c > h:
                        sq += (c - h) * (c - h)
                if sq <= 0.0:
                    return -1.0
                if sq < best * best:
                    best = sqrt(sq)
            b = abs(r) * rpu1 + hypot(r, p[2] - d1) * rpu2 + lever3
            return 2.0 * best / (b + sqrt(b * b + 4.0 * grow * best))
        return clearance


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

    Both ends' clearances are computed; an end in collision condemns the motion; if the two
    balls together reach across (their radii add up to more than the motion's Chebyshev
    length) the motion is free. Otherwise it is bisected, the midpoint's clearance
    computed, and each half treated the same way. A piece still uncovered when shorter than
    ``min_piece`` units is taken as colliding: the motion grazes an obstacle closer than
    the arithmetic can tell. So no obstacle is jumped, however thin, and no motion is called
    free for having fallen between two samples. The start of a motion is checked like its
    end.
    """

    def __init__(self, states: StateValidator, *, min_piece: float = 1e-3) -> None:
        if not 0 < min_piece < 1 or not math.isfinite(min_piece):
            raise ConfigError(f"min_piece must be in (0, 1) units, not {min_piece}")
        self.states = states
        self.min_piece = float(min_piece)
        # a model may offer its clearance for one configuration in plain Python: bisection
        # asks about a point or two at a time, where numpy's per-call cost dominates
        one = getattr(states, "clearance_point", None)
        self._one: Callable[[list[float]], float] | None = one if callable(one) else None

    def free(self, a: NDArray[np.float64], b: NDArray[np.float64],
             clear_a: NDArray[np.float64] | None = None,
             clear_b: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        al, bl = _rows(a), _rows(b)
        m = len(al)
        if m == 0:
            return np.zeros(0, dtype=bool)
        ends = _values(clear_a, m) + _values(clear_b, m)
        unknown = [k for k, c in enumerate(ends) if c != c]  # NaN: not known
        if unknown:
            for k, c in zip(unknown, self._clearances([al[k] if k < m else bl[k - m] for k in unknown])):
                ends[k] = c
        ok = [ends[i] >= 0 and ends[m + i] >= 0 for i in range(m)]
        # pieces still to cover: (motion, lo point, hi point, lo clearance, hi clearance, length)
        pending = []
        for i in range(m):
            if ok[i]:
                lo, hi = al[i], bl[i]
                size = max(abs(hi[0] - lo[0]), abs(hi[1] - lo[1]), abs(hi[2] - lo[2]))
                if ends[i] + ends[m + i] <= size:
                    pending.append((i, lo, hi, ends[i], ends[m + i], size))
        while pending:
            mids = [[0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2])]
                    for _, lo, hi, _, _, _ in pending]
            c_mid = self._clearances(mids)
            nxt = []
            for (i, lo, hi, c_lo, c_hi, size), mid, c in zip(pending, mids, c_mid):
                if not ok[i]:
                    continue
                half = 0.5 * size
                if c < 0 or half < self.min_piece:
                    ok[i] = False
                    continue
                if c_lo + c <= half:
                    nxt.append((i, lo, mid, c_lo, c, half))
                if c + c_hi <= half:
                    nxt.append((i, mid, hi, c, c_hi, half))
            pending = [p for p in nxt if ok[p[0]]]
        return np.array(ok, dtype=bool)

    def _clearances(self, points: list[list[float]]) -> list[float]:
        if self._one is not None and len(points) <= _SCALAR_BATCH:
            return [self._one(q) for q in points]
        return self.states.clearance(np.array(points, dtype=np.float64)).tolist()


def _rows(points: object) -> list[list[float]]:
    """(N, 3) points as a list of lists of floats (lists pass through cheaply)."""
    if isinstance(points, list):
        return points  # type: ignore[return-value]  # the search's tuples of ints serve as they are
    return np.asarray(points, dtype=np.float64).reshape(-1, 3).tolist()


def _values(values: object, m: int) -> list[float]:
    """(N,) clearances as floats, NaN for None."""
    if values is None:
        return [math.nan] * m
    if isinstance(values, list):
        return list(values)
    return np.asarray(values, dtype=np.float64).reshape(m).tolist()
