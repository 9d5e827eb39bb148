"""Path shortcutting: fewer micro-steps along the same free corridor (beyond the original thesis).

The search's path has one node per amplitude and bends wherever the production rules
turned; a robot following it makes every bend. :func:`shortcut` replaces runs of nodes by
straight arcs wherever the straight motion is free, deterministically (no random draws:
the same path gives the same result everywhere, so lockstep plans stay byte-identical).

**Method.** Repeated passes of *farthest visible node*: from the current vertex, gallop
along the path (1, 2, 4, … nodes ahead) while the straight arc to that node is free, then
bisect between the last free and the first blocked candidate; jump there and go on. The
first pass runs over the search's nodes; each later pass runs over the previous result
densified at the micro-step points, so a corner can be cut between points *on* two arcs,
not only at their ends. Passes stop when the cost no longer drops (at most ``passes``).

**What "free" means.** An arc is checked exactly as the search checks one: the motion
through the very integer points (:func:`~ma2k_bus.search.astar.path_points`) the
micro-steps will visit, each motion certified by the injected ``motion_free``. Gallop
and bisection find *a* far visible node, not always the farthest (visibility along a
path need not be monotone); every accepted arc is checked, so the result is always free.

**Cost.** Micro-steps at the amplitude: an arc of Chebyshev length d costs ``ceil(d /
step)``. A pass is kept only when it lowers that cost; the result never costs more than
the input.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.search.astar import arc_points, path_points

#: motion_free(a, b, clear_a, clear_b): motions a[i] → b[i] ((N, 3) each; the ends'
#: clearances, NaN where unknown) → (N,) True where free.
MotionFree = Callable[..., NDArray[np.bool_]]

Point = tuple[int, int, int]


def path_cost(path: ArrayLike, step: int) -> int:
    """Micro-steps needed to follow ``path`` (k, 3) at amplitude ``step``."""
    p = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    if len(p) < 2:
        return 0
    d = np.abs(np.diff(p, axis=0)).max(axis=1)
    return int((-(-d // step)).sum())


class _Arcs:
    """Free-arc queries, remembered: gallop and bisection ask about some arcs twice."""

    def __init__(self, step: int, motion_free: MotionFree) -> None:
        self.step = step
        self.motion_free = motion_free
        # a certified validator checks a whole arc in one compiled call
        validator: Any = getattr(motion_free, "__self__", None)
        self.arc_free = getattr(validator, "arc_free", None)
        self.known: dict[tuple[Point, Point], bool] = {}
        self.checked = 0

    def free(self, a: Point, b: Point) -> bool:
        key = (a, b)
        got = self.known.get(key)
        if got is None:
            if self.arc_free is not None:
                got = self.arc_free(a, b, self.step)
            else:
                points = [a] + arc_points(a, b, self.step)
                n = len(points) - 1
                nan = [math.nan] * n
                got = bool(self.motion_free(points[:-1], points[1:], nan, nan).all())
            self.known[key] = got
            self.checked += 1
        return got


def _densify(path: list[Point], step: int) -> list[Point]:
    return [path[0]] + list(map(tuple, path_points(path, step).tolist()))  # type: ignore[arg-type]


def _farthest_pass(points: list[Point], arcs: _Arcs) -> list[Point]:
    """One pass of farthest-visible-node over ``points`` (consecutive arcs known free)."""
    out = [points[0]]
    i, last = 0, len(points) - 1
    while i < last:
        a = points[i]
        good, ahead = i + 1, 1  # the next point is always reachable (the input's own arc)
        bad = None
        while True:  # gallop
            ahead *= 2
            j = min(i + ahead, last)
            if arcs.free(a, points[j]):
                good = j
                if j == last:
                    break
            else:
                bad = j
                break
        if bad is not None:  # bisect in (good, bad)
            while bad - good > 1:
                mid = (good + bad) // 2
                if arcs.free(a, points[mid]):
                    good = mid
                else:
                    bad = mid
        out.append(points[good])
        i = good
    return out


def shortcut(path: ArrayLike, *, step: int, motion_free: MotionFree, passes: int = 4
             ) -> NDArray[np.int64]:
    """A path (k, 3) from ``path[0]`` to ``path[-1]`` through free straight arcs, costing no
    more micro-steps than ``path`` (whose consecutive arcs must be free, as a search's are).
    See the module doc."""
    p = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    if len(p) < 3:
        return p.copy()
    arcs = _Arcs(step, motion_free)
    best = list(map(tuple, p.tolist()))
    cost = path_cost(best, step)
    points: list[Point] = best  # type: ignore[assignment]
    for _ in range(max(1, passes)):
        cand = _farthest_pass(points, arcs)
        c = path_cost(cand, step)
        if c >= cost:
            break
        best, cost = cand, c  # type: ignore[assignment]
        points = _densify(cand, step)
    return np.array(best, dtype=np.int64).reshape(-1, 3)
