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
micro-steps will visit, each motion certified by the compiled kernel's
:func:`~ma2k_bus.search.kernel.arc_free` under the validator's model. A whole pass runs
in the kernel (:func:`~ma2k_bus.search.kernel.farthest_pass`). Gallop and bisection find
*a* far visible node, not always the farthest (visibility along a path need not be
monotone); every accepted arc is checked, so the result is always free.

**Cost.** Micro-steps at the amplitude: an arc of Chebyshev length d costs ``ceil(d /
step)``. A pass is kept only when it lowers that cost; the result never costs more than
the input.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.search.astar import path_points


class ArcChecker(Protocol):
    """What the shortcut checks its arcs with: a certified motion validator
    (:class:`~ma2k_bus.world.collision.CertifiedMotionValidator`)."""

    def farthest_pass(self, points: NDArray[np.int64], step: int) -> NDArray[np.int64]:
        ...


def path_cost(path: ArrayLike, step: int) -> int:
    """Micro-steps needed to follow ``path`` (k, 3) at amplitude ``step``."""
    p = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    if len(p) < 2:
        return 0
    d = np.abs(np.diff(p, axis=0)).max(axis=1)
    return int((-(-d // step)).sum())


def shortcut(path: ArrayLike, *, step: int, motions: ArcChecker, passes: int = 4) -> NDArray[np.int64]:
    """A path (k, 3) from ``path[0]`` to ``path[-1]`` through free straight arcs, costing no
    more micro-steps than ``path`` (whose consecutive arcs must be free, as a search's are),
    its arcs checked by ``motions``. See the module doc."""
    p = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    if len(p) < 3:
        return p.copy()
    best, cost = p, path_cost(p, step)
    points = p
    for _ in range(max(1, passes)):
        cand = points[motions.farthest_pass(points, step)]
        c = path_cost(cand, step)
        if c >= cost:
            break
        best, cost = cand, c
        # the next pass runs over the micro-step points of this one's arcs
        points = np.vstack([cand[:1], path_points(cand, step)])
    return best.copy()  # never the caller's array
