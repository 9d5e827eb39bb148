"""The seed's graph search (thesis §5.2, §6.3) as a pure core: numpy and the stdlib only.

One direction of search is a :class:`Tree`: a root, a target and the six production rules.
The sequential planner runs one tree from start to goal; the bidirectional searchers run
two, one per direction, with the same code.

**Production rules.** From a node q (integer reference units of waist, shoulder, elbow)
six successors ``q ± V1, q ± V2, q ± V3`` with ``Vi = Ki·Ei`` scaled so that
``max(|Vi,w|, |Vi,s|, |Vi,e|) = step``, then rounded to whole units (so the largest
increment is exactly ``step``). The triad (E1, E2, E3) is *variable* by default: E1 points
from q to the target; with θ the heading of E1 in the (w, s) plane, E2 = (−sin θ, cos θ, 0)
and E3 = E1 × E2 (a Z-Y Euler construction; when E1 is along e, θ = 0). The *fixed* triad
builds it once from the root → target direction. Precondition of a rule: the successor is
inside 0..units_max and the motion from q to it is collision-free (checked by the injected
``motion_free`` callable, which also checks the end state).

**Where nodes live.** Nodes sit on the integer lattice of reference units: the arm takes
integer references, and rounding the rule vectors keeps every arc at exactly ``step``. The
variable triad's successors fall on no coarser lattice, so *repeated nodes* are recognised
within a tolerance: a successor is a repeat of the nearest stored node whose Chebyshev
distance to it is at most ``repeat_tolerance`` units (default ``step − 1``: closer than one
amplitude); ties go to the older node. Stored nodes are therefore pairwise more than the
tolerance apart, so a grid of cubic cells of side ``tolerance + 1`` holds at most one node
per cell and a repeat is found by looking at the 27 cells around the successor (one cell
for tolerance 0, exact repeats only). The grid is a dense numpy array when it is small
enough (tolerance ≥ 2 with 0–999 units) and a dict otherwise: no scan of the tree, ever.

**Graph search.** A* with OPEN as a binary heap ordered by (f, h, node id) — the explicit
tie-break makes runs deterministic — and lazy deletion. A repeat reached by a shorter
route has its pointer redirected to the new parent (after checking that motion); when the
repeat is CLOSED, all its descendants are revised (their g drops by the same amount, OPEN
ones are re-queued). ``g = step × depth`` (every arc costs one amplitude, even a redirected
arc that is longer; micro-step generation splits such arcs).

**Heuristic.** ``h = K1·|α| + K2·d`` with α the angle in degrees between root → node and
root → target in C-space, and d the Chebyshev distance from the node to the *goal region*
(the seed's h estimates the cost to reach "any of the goals"): ``max(0, d(n, target) −
goal_radius)``. Shifting by the constant radius changes no order among nodes outside the
region and makes K1 = 0, K2 = 1 admissible and consistent.

**Termination.** The best node ends the search when its Chebyshev distance to the target is
below ``goal_radius`` (default 2 × step) and the straight motion from it to the target is
free.
"""

from __future__ import annotations

import heapq
import math
import time
from array import array
from collections.abc import Callable
from dataclasses import dataclass
from itertools import product

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ConfigError
from ma2k_bus.search.outcome import SearchResult, SearchStats, Status

StateFree = Callable[[NDArray[np.float64]], NDArray[np.bool_]]
MotionFree = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.bool_]]
StopCondition = Callable[[], "Status | None"]

OPEN, CLOSED = 1, 0
_DENSE_GRID_LIMIT = 1 << 24  # cells; 64 MiB of int32 at most
_NO_NODE = -1


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """Parameters of one search, validated on construction.

    step: micro-step amplitude in reference units (1..99, seed: 7).
    k1, k2: heuristic weights (≥ 0; seed range 1..100).
    triad: "variable" (seed's choice) or "fixed".
    repeat_tolerance: Chebyshev distance (units) within which a successor is a repeat;
        None means step − 1. Must be below step, or successors would repeat their parent.
    goal_radius: the search ends below this Chebyshev distance to the target; None means
        2 × step.
    max_nodes: limit on nodes generated (T).
    units_max: the top of the reference range (999).
    """

    step: int = 7
    k1: float = 1.0
    k2: float = 100.0
    triad: str = "variable"
    repeat_tolerance: int | None = None
    goal_radius: float | None = None
    max_nodes: int = 1_000_000
    units_max: int = 999

    def __post_init__(self) -> None:
        if isinstance(self.step, bool) or not isinstance(self.step, int) or not 1 <= self.step <= 99:
            raise ConfigError(f"step must be an integer 1..99, not {self.step!r}")
        for name in ("k1", "k2"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"{name} must be a finite number >= 0, not {v!r}")
        if self.triad not in ("variable", "fixed"):
            raise ConfigError(f"triad must be 'variable' or 'fixed', not {self.triad!r}")
        tol = self.tolerance
        if isinstance(tol, bool) or not isinstance(tol, int) or not 0 <= tol < self.step:
            raise ConfigError(f"repeat_tolerance must be an integer 0..step-1 ({self.step - 1}), not {tol!r}")
        if not self.radius > 0 or not math.isfinite(self.radius):
            raise ConfigError(f"goal_radius must be a positive number, not {self.goal_radius!r}")
        if isinstance(self.max_nodes, bool) or not isinstance(self.max_nodes, int) or self.max_nodes < 1:
            raise ConfigError(f"max_nodes must be a positive integer, not {self.max_nodes!r}")

    @property
    def tolerance(self) -> int:
        return self.step - 1 if self.repeat_tolerance is None else self.repeat_tolerance

    @property
    def radius(self) -> float:
        return 2.0 * self.step if self.goal_radius is None else float(self.goal_radius)


def deadline(seconds: float | None) -> StopCondition | None:
    """A stop condition that answers TIME_LIMIT once ``seconds`` have passed (None: never)."""
    if seconds is None:
        return None
    if not seconds > 0:
        raise ConfigError(f"timeout must be positive, not {seconds}")
    end = time.perf_counter() + seconds

    def stop() -> Status | None:
        return Status.TIME_LIMIT if time.perf_counter() >= end else None
    return stop


class RepeatIndex:
    """Finds the stored node nearest to a point within the repeat tolerance (see module doc)."""

    def __init__(self, tolerance: int, units_max: int) -> None:
        self.tolerance = tolerance
        self.cell = tolerance + 1
        k = units_max // self.cell + 3  # one padding cell on each side
        self._mult = np.array([k * k, k, 1], dtype=np.int64)
        reach = 1 if tolerance > 0 else 0
        self._offsets = np.array([(dx * k + dy) * k + dz for dx, dy, dz in
                                  product(range(-reach, reach + 1), repeat=3)], dtype=np.int64)
        self._dense = k ** 3 <= _DENSE_GRID_LIMIT
        self._grid = np.full(k ** 3 if self._dense else 0, _NO_NODE, dtype=np.int32)
        self._map: dict[int, int] = {}

    def keys(self, points: NDArray[np.int64]) -> NDArray[np.int64]:
        return (points // self.cell + 1) @ self._mult

    def candidates(self, keys: NDArray[np.int64]) -> NDArray[np.int64]:
        """Node ids in the cells around each key, (m, n_offsets), −1 where empty."""
        cells = keys[:, None] + self._offsets[None, :]
        if self._dense:
            return self._grid[cells].astype(np.int64)
        get = self._map.get
        return np.array([[get(c, _NO_NODE) for c in row] for row in cells.tolist()],
                        dtype=np.int64).reshape(cells.shape)

    def insert(self, key: int, node: int) -> None:
        if self._dense:
            self._grid[key] = node
        else:
            self._map[key] = node

    @property
    def nbytes(self) -> int:
        return int(self._grid.nbytes)


class Tree:
    """One direction of search: nodes, OPEN, CLOSED and the production rules.

    ``root`` and ``target`` are integer reference units (3,). ``motion_free(a, b)`` answers
    for arrays of motions (N, 3) → (N,) whether each is collision-free, end state included.
    """

    def __init__(self, root: ArrayLike, target: ArrayLike, config: SearchConfig,
                 motion_free: MotionFree) -> None:
        self.config = config
        self.motion_free = motion_free
        self.root = np.asarray(root, dtype=np.int64).reshape(3)
        self.target = np.asarray(target, dtype=np.int64).reshape(3)
        self._target_f = tuple(float(v) for v in self.target)
        self._axis = (self.target - self.root).astype(np.float64)
        self._axis_norm = float(np.linalg.norm(self._axis))
        self._fixed_rules = self._rules(self.root) if config.triad == "fixed" else None
        self.index = RepeatIndex(config.tolerance, config.units_max)
        self._cap = 1024
        self.coords = np.zeros((self._cap, 3), dtype=np.int64)
        self.parent = array("i")
        self.depth = array("i")
        self.h = array("d")
        self.status = bytearray()
        self.first_child = array("i")
        self.next_sibling = array("i")
        self.open: list[tuple[float, float, int]] = []
        self.generated = 0
        self.expanded = 0
        self.repeats = 0
        self.redirects = 0
        self.revised = 0
        self._add_node(self.root, _NO_NODE, 0, float(self._heuristic(self.root[None, :])[0]))

    # --- nodes -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.parent)

    def _add_node(self, q: NDArray[np.int64], parent: int, depth: int, h: float) -> int:
        node = len(self.parent)
        if node == self._cap:
            self._cap *= 2
            grown = np.zeros((self._cap, 3), dtype=np.int64)
            grown[:node] = self.coords[:node]
            self.coords = grown
        self.coords[node] = q
        self.parent.append(parent)
        self.depth.append(depth)
        self.h.append(h)
        self.status.append(OPEN)
        self.next_sibling.append(self.first_child[parent] if parent >= 0 else _NO_NODE)
        self.first_child.append(_NO_NODE)
        if parent >= 0:
            self.first_child[parent] = node
        self.index.insert(int(self.index.keys(q[None, :])[0]), node)
        heapq.heappush(self.open, (self.config.step * depth + h, h, node))
        return node

    def path_to_root(self, node: int) -> NDArray[np.int64]:
        """Coordinates from ``node`` back to the root, (depth + 1, 3)."""
        chain = []
        while node != _NO_NODE:
            chain.append(node)
            node = self.parent[node]
        return self.coords[chain].copy()

    # --- rules and heuristic ------------------------------------------------------------
    def _rules(self, q: NDArray[np.int64]) -> NDArray[np.int64]:
        """The six rule vectors at q, rounded to whole units: rows +V1, +V2, +V3, −V1, −V2, −V3."""
        tx, ty, tz = self._target_f if self._fixed_rules is None else self._target_f
        src = self.root if self.config.triad == "fixed" else q
        dx, dy, dz = tx - float(src[0]), ty - float(src[1]), tz - float(src[2])
        norm = math.sqrt(dx * dx + dy * dy + dz * dz)
        if norm == 0.0:
            e1 = (1.0, 0.0, 0.0)
        else:
            e1 = (dx / norm, dy / norm, dz / norm)
        horiz = math.hypot(e1[0], e1[1])
        theta = math.atan2(e1[1], e1[0]) if horiz > 1e-12 else 0.0
        e2 = (-math.sin(theta), math.cos(theta), 0.0)
        e3 = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0])
        step = self.config.step
        rows = []
        for e in (e1, e2, e3):
            scale = step / max(abs(e[0]), abs(e[1]), abs(e[2]))
            rows.append([math.floor(c * scale + 0.5) for c in e])
        v = np.array(rows, dtype=np.int64)
        return np.concatenate([v, -v])

    def _heuristic(self, pts: NDArray[np.int64]) -> NDArray[np.float64]:
        """h for points (m, 3): K1·|α| (degrees) + K2·(distance to the goal region)."""
        cfg = self.config
        d = np.abs(pts - self.target).max(axis=1).astype(np.float64)
        h = cfg.k2 * np.maximum(0.0, d - cfg.radius)
        if cfg.k1 and self._axis_norm > 0:
            rel = (pts - self.root).astype(np.float64)
            norms = np.sqrt((rel * rel).sum(axis=1))
            cos = np.divide(rel @ self._axis, norms * self._axis_norm,
                            out=np.ones(len(pts)), where=norms > 0)
            h += cfg.k1 * np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        return h

    # --- the search loop ----------------------------------------------------------------
    def pop_best(self) -> int | None:
        """Take the best OPEN node off the heap and close it; None when OPEN is empty."""
        open_, status, depth, h, step = self.open, self.status, self.depth, self.h, self.config.step
        while open_:
            f, _, node = heapq.heappop(open_)
            if status[node] == OPEN and f == step * depth[node] + h[node]:
                status[node] = CLOSED
                return node
        return None

    def reaches_target(self, node: int) -> bool:
        """The termination test: close enough to the target, with a free motion to it."""
        q = self.coords[node]
        if float(np.abs(q - self.target).max()) >= self.config.radius:
            return False
        if np.array_equal(q, self.target):
            return True
        return bool(self.motion_free(q[None, :].astype(np.float64),
                                     self.target[None, :].astype(np.float64))[0])

    def expand(self, node: int) -> None:
        """Apply the six rules to ``node`` (already CLOSED) and set the pointers."""
        cfg = self.config
        q = self.coords[node]
        rules = self._fixed_rules if self._fixed_rules is not None else self._rules(q)
        succ = q + rules
        inside = ((succ >= 0) & (succ <= cfg.units_max)).all(axis=1)
        succ = succ[inside]
        if len(succ):
            ok = self.motion_free(np.broadcast_to(q.astype(np.float64), succ.shape), succ.astype(np.float64))
            succ = succ[ok]
        self.expanded += 1
        if not len(succ):
            return
        self.generated += len(succ)
        tol = cfg.tolerance
        keys = self.index.keys(succ)
        cand = self.index.candidates(keys)
        dist = np.abs(self.coords[np.maximum(cand, 0)] - succ[:, None, :]).max(axis=2)
        rank = np.where((cand >= 0) & (dist <= tol), (dist << 32) + cand, np.iinfo(np.int64).max)
        best = rank.min(axis=1)
        nearest = np.where(best == np.iinfo(np.int64).max, _NO_NODE, best & 0xFFFFFFFF)
        near_dist = np.where(nearest >= 0, best >> 32, tol + 1)
        hs = self._heuristic(succ)
        new_depth = self.depth[node] + 1
        siblings: list[int] = []
        for i in range(len(succ)):
            s = succ[i]
            m, md = int(nearest[i]), int(near_dist[i])
            for sib in siblings:  # nodes added by this expansion are not in `cand`
                sd = int(np.abs(self.coords[sib] - s).max())
                if sd <= tol and (sd < md or (sd == md and sib < m)):
                    m, md = sib, sd
            if m == _NO_NODE:
                siblings.append(self._add_node(s, node, new_depth, float(hs[i])))
                continue
            self.repeats += 1
            if new_depth < self.depth[m] and self._free_arc(node, m):
                self._redirect(m, node, new_depth)

    def _free_arc(self, a: int, b: int) -> bool:
        return bool(self.motion_free(self.coords[a][None, :].astype(np.float64),
                                     self.coords[b][None, :].astype(np.float64))[0])

    def _redirect(self, m: int, new_parent: int, new_depth: int) -> None:
        """Point ``m`` at ``new_parent`` and revise ``m`` and its descendants' g."""
        self.redirects += 1
        old_parent = self.parent[m]
        # unlink m from its old parent's children
        prev, c = _NO_NODE, self.first_child[old_parent]
        while c != m:
            prev, c = c, self.next_sibling[c]
        if prev == _NO_NODE:
            self.first_child[old_parent] = self.next_sibling[m]
        else:
            self.next_sibling[prev] = self.next_sibling[m]
        self.parent[m] = new_parent
        self.next_sibling[m] = self.first_child[new_parent]
        self.first_child[new_parent] = m
        delta = self.depth[m] - new_depth
        step, depth, h, status = self.config.step, self.depth, self.h, self.status
        stack = [m]
        while stack:
            n = stack.pop()
            depth[n] -= delta
            if n != m:
                self.revised += 1
            if status[n] == OPEN:
                heapq.heappush(self.open, (step * depth[n] + h[n], h[n], n))
            c = self.first_child[n]
            while c != _NO_NODE:
                stack.append(c)
                c = self.next_sibling[c]

    def stats(self, final: int | None, wall_time_s: float) -> SearchStats:
        length = self.depth[final] if final is not None else 0
        return SearchStats(
            nodes_generated=self.generated, nodes_expanded=self.expanded, nodes_stored=len(self),
            repeats=self.repeats, redirects=self.redirects, revised_descendants=self.revised,
            path_length=length, cost=float(self.config.step * length), wall_time_s=wall_time_s)


def search(start: ArrayLike, goal: ArrayLike, *, config: SearchConfig, state_free: StateFree,
           motion_free: MotionFree, should_stop: StopCondition | None = None) -> SearchResult:
    """Sequential A* from ``start`` to ``goal`` (integer reference units, (3,)).

    Returns a :class:`SearchResult`; never raises for a search outcome (bad parameters raise
    :class:`ConfigError` when the config is built).
    """
    t0 = time.perf_counter()
    empty = np.zeros((0, 3), dtype=np.int64)
    for which, q, bad in (("start", start, Status.INVALID_START), ("goal", goal, Status.INVALID_GOAL)):
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
        reason = None
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            reason = f"{which} must be 3 integer reference units, got {q!r}"
        elif np.any(arr < 0) or np.any(arr > config.units_max):
            reason = f"{which} {arr.astype(int).tolist()} is outside 0..{config.units_max}"
        elif not bool(state_free(arr[None, :])[0]):
            reason = f"{which} {arr.astype(int).tolist()} is in collision"
        if reason:
            stats = SearchStats(nodes_generated=0, nodes_expanded=0, nodes_stored=0, repeats=0,
                                redirects=0, revised_descendants=0, path_length=0, cost=0.0,
                                wall_time_s=time.perf_counter() - t0)
            return SearchResult(status=bad, path=empty, stats=stats, reason=reason)
    tree = Tree(start, goal, config, motion_free)
    while True:
        node = tree.pop_best()
        if node is None:
            status, reason, final = Status.NO_PATH, "OPEN is empty: no free path on this graph", None
            break
        if tree.reaches_target(node):
            status, reason, final = Status.SOLVED, "", node
            break
        tree.expand(node)
        if tree.generated >= config.max_nodes:
            status, reason, final = Status.NODE_LIMIT, f"{tree.generated} nodes generated", None
            break
        if should_stop is not None and (stop := should_stop()) is not None:
            status, reason, final = stop, f"stopped after {tree.generated} nodes generated", None
            break
    path = tree.path_to_root(final)[::-1].copy() if final is not None else empty
    return SearchResult(status=status, path=path, stats=tree.stats(final, time.perf_counter() - t0),
                        reason=reason)
