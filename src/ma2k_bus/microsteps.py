"""From a C-space path to a continuous-path step of micro-steps (as the original thesis defines them).

A *micro-step* is six integer joint references (0..units_max). The speed of a
continuous-path step is set by the largest joint increment between consecutive
micro-steps, the *amplitude*; a planner's micro-steps never exceed it. Rules:

- waist, shoulder and elbow follow the search's path node by node; an arc longer than the
  amplitude (a redirected repeat, or the final gap to the goal that the termination test
  leaves open) is split into equal parts, rounded to whole units — the very points
  (:func:`ma2k_bus.search.astar.path_points`) whose motions the search checked;
- the wrist joints' total change is spread evenly over all micro-steps (rounded); when it
  would need increments above the amplitude, more micro-steps are needed, given one at a
  time to the arc whose parts are longest (so the count is exactly what the wrist needs):
  ``refine="split"`` splits those arcs further (smooth, but the new rounded points were not checked by the
  search, so the planner checks them), ``refine="hold"`` keeps the arm still at the path's
  nodes for the extra micro-steps while the wrist goes on (always as safe as the path);
- the first micro-step is the start configuration and the last is the goal.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ConfigError
from ma2k_bus.search.astar import arc_parts, path_points


def _round(x: NDArray[np.float64]) -> NDArray[np.int64]:
    """Round half up: monotone, so rounded increments never exceed the real ones' ceiling."""
    return np.floor(x + 0.5).astype(np.int64)


def _parts(points: NDArray[np.int64], step: int, needed: int) -> list[int]:
    """How many micro-steps each arc gets: ``ceil(length / step)`` (length: Chebyshev), and,
    when the wrist needs more than their sum, the extra ones one at a time to the arc whose
    parts are then longest (ties to the earlier arc), so no arc gets more than it must."""
    lengths = np.abs(np.diff(points, axis=0)).max(axis=1).tolist() if len(points) > 1 else []
    parts: list[int] = arc_parts(points, step).tolist()
    extra = needed - sum(parts)
    if extra > 0 and parts:
        heap = [(-lengths[k] / parts[k], k) for k in range(len(parts))]
        heapq.heapify(heap)
        for _ in range(extra):
            _, k = heapq.heappop(heap)
            parts[k] += 1
            heapq.heappush(heap, (-lengths[k] / parts[k], k))
    return parts


def _split(points: NDArray[np.int64], step: int, needed: int, refine: str) -> NDArray[np.int64]:
    """Split each arc into its :func:`_parts`; with ``refine="hold"`` the parts beyond
    ``ceil(length / step)`` repeat the arc's end (the arm waits while the wrist goes on)."""
    parts = np.array(_parts(points, step, needed), dtype=np.int64)
    if refine == "split":
        return np.vstack([points[:1], path_points(points, step, parts)])
    own = arc_parts(points, step)
    times = np.ones(int(own.sum()), dtype=np.int64)
    times[np.cumsum(own) - 1] += parts - own  # each arc's end, once more per extra part
    return np.vstack([points[:1], np.repeat(path_points(points, step, own), times, axis=0)])


def micro_steps(path: ArrayLike, start: ArrayLike, goal: ArrayLike, step: int, *,
                refine: str = "split") -> NDArray[np.int64]:
    """The micro-steps (N, 6) of a plan.

    ``path`` is the search path (L + 1, 3) of waist/shoulder/elbow references from the start
    to the node that ended the search; ``start`` and ``goal`` are the full configurations
    (6,) in integer references, with ``path[0] == start[:3]``.
    """
    path = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    start = np.asarray(start, dtype=np.int64).reshape(6)
    goal = np.asarray(goal, dtype=np.int64).reshape(6)
    if step < 1:
        raise ConfigError(f"step must be at least 1, not {step}")
    if refine not in ("split", "hold"):
        raise ConfigError(f"refine must be 'split' or 'hold', not {refine!r}")
    if len(path) == 0 or not np.array_equal(path[0], start[:3]):
        raise ConfigError("the path must begin at the start configuration")
    arm = path if np.array_equal(path[-1], goal[:3]) else np.vstack([path, goal[None, :3]])
    wrist_delta = goal[3:] - start[3:]
    needed = math.ceil(int(np.abs(wrist_delta).max()) / step) if wrist_delta.any() else 0
    if len(arm) == 1:  # the arm stays put: one arc of length 0 for the wrist to use
        arm = np.vstack([arm, arm])
    joints = _split(arm, step, needed, refine)
    n = len(joints) - 1
    t = np.arange(n + 1, dtype=np.float64)[:, None] / max(n, 1)
    wrist = _round(start[3:] + wrist_delta * t)
    return np.hstack([joints, wrist])


def check_micro_steps(steps: ArrayLike, *, start: ArrayLike, goal: ArrayLike, step: int,
                      units_max: int = 999) -> str | None:
    """What is wrong with a continuous-path step, in words; None when it is well formed:
    begins at ``start``, ends at ``goal``, every reference in range, no increment above
    ``step``."""
    s = np.asarray(steps)
    if s.ndim != 2 or s.shape[1] != 6 or len(s) == 0:
        return f"micro-steps must be a non-empty (N, 6) array, not shape {s.shape}"
    if not np.array_equal(s[0], np.asarray(start)):
        return f"first micro-step {s[0].tolist()} is not the start {list(start)}"
    if not np.array_equal(s[-1], np.asarray(goal)):
        return f"last micro-step {s[-1].tolist()} is not the goal {list(goal)}"
    if s.min() < 0 or s.max() > units_max:
        return f"a reference is outside 0..{units_max}"
    if len(s) > 1:
        inc = np.abs(np.diff(s, axis=0)).max(axis=1)
        worst = int(inc.argmax())
        if inc[worst] > step:
            return f"micro-step {worst + 1} moves {int(inc[worst])} units, above the amplitude {step}"
    return None
