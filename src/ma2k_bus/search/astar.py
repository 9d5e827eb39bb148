"""The original thesis's graph search as a pure core: numpy and the stdlib only.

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
inside 0..units_max and its state is free (the original thesis's precondition: these are the nodes
generated, T). The motion from q to a successor is checked (by the injected
``motion_free`` callable) when the successor would become a new node; a successor within
the repeat tolerance of a stored node is that node, whose own arcs were checked.

**Where nodes live.** Nodes sit on the integer lattice of reference units: the arm takes
integer references, and rounding the rule vectors keeps every arc at exactly ``step``. The
variable triad's successors fall on no coarser lattice, so *repeated nodes* are recognised
within a tolerance: a successor is a repeat of the nearest stored node whose Chebyshev
distance to it is at most ``repeat_tolerance`` units (default ``step − 1``: closer than one
amplitude); ties go to the older node. Stored nodes are therefore pairwise more than the
tolerance apart, so a grid of cubic cells of side ``tolerance + 1`` holds at most one node
per cell and a repeat is found by looking at the 27 cells around the successor (one cell
for tolerance 0, exact repeats only). The grid is a dense numpy array when it is small
enough (tolerance ≥ 3 with 0–999 units) and a dict otherwise: no scan of the tree, ever.

**Graph search.** A* with OPEN as a binary heap ordered by (f, h, node id) — the explicit
tie-break makes runs deterministic — and lazy deletion. A repeat reached by a shorter
route has its pointer redirected to the new parent (after checking that motion); when the
repeat is CLOSED, all its descendants are revised (their g drops by the same amount, OPEN
ones are re-queued). ``g = step × depth`` (every arc costs one amplitude, even a redirected
arc that is longer; micro-step generation splits such arcs).

**Heuristic.** ``h = K1·|α| + K2·d`` with α the angle in degrees between root → node and
root → target in C-space, and d the Chebyshev distance from the node to the *goal region*
(the original thesis's h estimates the cost to reach "any of the goals"): ``max(0, d(n, target) −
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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import product

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ConfigError
from ma2k_bus.search.outcome import SearchResult, SearchStats, Status

#: clearance(points): the core passes a plain list of points (tuples of 3 integers).
Clearance = Callable[[Sequence[Sequence[float]]], NDArray[np.float64]]
#: motion_free(a, b, clear_a, clear_b): the core passes plain lists (N points of 3
#: numbers, N clearances with NaN where unknown); it answers an (N,) boolean array.
MotionFree = Callable[[Sequence[Sequence[float]], Sequence[Sequence[float]], Sequence[float],
                       Sequence[float]], NDArray[np.bool_]]
StopCondition = Callable[[], "Status | None"]

OPEN, CLOSED = 1, 0
_DENSE_GRID_LIMIT = 1 << 24  # cells; 64 MiB of int32 at most
_NO_NODE = -1
_NONE_RANK = int(np.iinfo(np.int64).max)


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """Parameters of one search, validated on construction.

    step: micro-step amplitude in reference units (1..99; the original thesis: 7).
    k1, k2: heuristic weights (≥ 0; the original thesis's range 1..100).
    triad: "variable" (the original thesis's choice) or "fixed".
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
        if (isinstance(self.units_max, bool) or not isinstance(self.units_max, int)
                or not 1 <= self.units_max <= 65535):
            raise ConfigError(f"units_max must be an integer 1..65535, not {self.units_max!r}")
        if self.goal_radius is not None and (isinstance(self.goal_radius, bool)
                                             or not isinstance(self.goal_radius, (int, float))):
            raise ConfigError(f"goal_radius must be a number, not {self.goal_radius!r}")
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


def arc_points(a: tuple[int, int, int], b: tuple[int, int, int], step: int,
               parts: int | None = None) -> list[tuple[int, int, int]]:
    """The integer points an arc a → b is split into so that no increment exceeds ``step``:
    ``parts = ceil(Chebyshev(a, b) / step)`` equal parts (or ``parts`` if given), each point
    rounded half up; ``a`` excluded, ``b`` included. The search checks long arcs (redirected
    repeats, the last gap to the target) through these very points, and the micro-steps
    are made of them.
    """
    d = max(abs(b[0] - a[0]), abs(b[1] - a[1]), abs(b[2] - a[2]))
    n = parts if parts is not None else max(1, -(-d // step))
    if n == 1:
        return [b]
    return [tuple(math.floor(a[k] + (b[k] - a[k]) * i / n + 0.5) for k in range(3))  # type: ignore[misc]
            for i in range(1, n)] + [b]


class RepeatIndex:
    """Finds the stored node nearest to a point within the repeat tolerance (see module doc).

    The index keeps its own copy of the node coordinates, row ``id + 1`` for node ``id``;
    row 0 is a sentinel far outside the C-space, so an empty cell (which holds 0) is never
    within the tolerance. A dense grid answers a batch with a dozen numpy operations; the
    sparse map (small tolerances, whose grids would be too large) answers point by point.
    """

    _FAR = 1 << 20

    def __init__(self, tolerance: int, units_max: int) -> None:
        self.tolerance = tolerance
        self.cell = tolerance + 1
        k = units_max // self.cell + 3  # one padding cell on each side
        self._k = k
        self._mult = np.array([k * k, k, 1], dtype=np.int64)
        reach = 1 if tolerance > 0 else 0
        offsets = [(dx * k + dy) * k + dz for dx, dy, dz in product(range(-reach, reach + 1), repeat=3)]
        self._offsets = tuple(offsets)
        self._offsets_np = np.array(offsets, dtype=np.int64)
        self._dense: NDArray[np.int32] | None = None
        self._sparse: dict[int, int] = {}  # cell → row, for grids too large to hold densely
        self._points: list[tuple[int, int, int]] = [(self._FAR,) * 3]  # row → point (sparse only)
        if k ** 3 <= _DENSE_GRID_LIMIT:
            self._dense = np.zeros(k ** 3, dtype=np.int32)
        self._coords = np.full((1024, 3), self._FAR, dtype=np.int64)
        self._size = 0

    def key(self, q: tuple[int, int, int]) -> int:
        """The cell of one point."""
        c, k = self.cell, self._k
        return ((q[0] // c + 1) * k + q[1] // c + 1) * k + q[2] // c + 1

    def insert(self, q: tuple[int, int, int], node: int) -> None:
        """Add ``node`` (ids are given in order 0, 1, 2, …) at ``q``."""
        if node + 1 >= len(self._coords):
            grown = np.full((2 * len(self._coords), 3), self._FAR, dtype=np.int64)
            grown[:len(self._coords)] = self._coords
            self._coords = grown
        self._coords[node + 1] = q
        self._size = node + 1
        if self._dense is not None:
            self._dense[self.key(q)] = node + 1
        else:
            self._sparse[self.key(q)] = node + 1
            self._points.append(q)

    def nearest(self, points: list[tuple[int, int, int]]) -> list[tuple[int, int]]:
        """For each point, the stored node nearest to it within the tolerance and its
        Chebyshev distance, ``(-1, tolerance + 1)`` when there is none; ties go to the lower
        node id."""
        if self._dense is None or not points:
            return [self._nearest_one(q) for q in points]
        key = self.key
        rows = self._dense[np.array([key(q) for q in points])[:, None] + self._offsets_np]
        gap = self._coords.take(rows, axis=0)  # (m, cells, 3)
        gap -= np.array(points, dtype=np.int64)[:, None, :]
        np.abs(gap, out=gap)
        # the Chebyshev distance as two maxima of columns: numpy reduces a trailing axis of
        # three slowly (this is the search's hottest line)
        dist = np.maximum(np.maximum(gap[..., 0], gap[..., 1]), gap[..., 2])
        dist <<= 32
        dist |= rows
        tol, miss = self.tolerance, (_NO_NODE, self.tolerance + 1)
        out = []
        for b in dist.min(axis=1).tolist():
            d = b >> 32
            out.append(miss if d > tol else ((b & 0xFFFFFFFF) - 1, d))
        return out

    def _nearest_one(self, q: tuple[int, int, int]) -> tuple[int, int]:
        # plain Python: a few of the 27 cells hold a node, and numpy's per-call cost would
        # dwarf the arithmetic on each
        get, points, tol = self._sparse.get, self._points, self.tolerance
        base = self.key(q)
        best, best_d = 0, tol + 1
        x, y, z = q
        for off in self._offsets:
            row = get(base + off)
            if row:
                o = points[row]
                d = max(abs(o[0] - x), abs(o[1] - y), abs(o[2] - z))
                if d < best_d or (d == best_d and row < best):
                    best, best_d = row, d
        return (best - 1, best_d) if best else (_NO_NODE, tol + 1)

    @property
    def nbytes(self) -> int:
        """Memory held by the index (the sparse map's size is an estimate)."""
        grid = self._dense.nbytes if self._dense is not None else len(self._sparse) * 180
        return int(grid + self._coords.nbytes)


class Tree:
    """One direction of search: nodes, OPEN, CLOSED and the production rules.

    ``root`` and ``target`` are integer reference units (3,). ``clearance(q)`` answers for
    configurations (N, 3) a Chebyshev radius of free configurations around each (< 0 where
    it collides); ``motion_free(a, b, clear_a, clear_b)`` answers for motions a[i] → b[i]
    (lists of N points) an (N,) array telling whether each is collision-free, both ends
    included, given what is known of the ends' clearances (lists, NaN where unknown). A node whose clearance exceeds one step
    has all six successors and their motions free, so they are not checked again.
    """

    def __init__(self, root: ArrayLike, target: ArrayLike, config: SearchConfig,
                 clearance: Clearance, motion_free: MotionFree) -> None:
        self.config = config
        self.clearance_of = clearance
        self.motion_free = motion_free
        self.root = np.asarray(root, dtype=np.int64).reshape(3)
        self.target = np.asarray(target, dtype=np.int64).reshape(3)
        self._root_t = tuple(int(v) for v in self.root)
        self._target_t = tuple(int(v) for v in self.target)
        self._axis = tuple(t - r for t, r in zip(self._target_t, self._root_t))
        self._axis_norm = math.sqrt(sum(c * c for c in self._axis))
        self._fixed_rules = self._rules(self._root_t) if config.triad == "fixed" else None
        self._target_clear: float | None = None
        self.xyz = array("i")
        self.index = RepeatIndex(config.tolerance, config.units_max)
        self.parent = array("i")
        self.depth = array("i")
        self.h = array("d")
        self.clear = array("d")
        self.status = bytearray()
        self.first_child = array("i")
        self.next_sibling = array("i")
        self.open: list[tuple[float, float, int]] = []
        self.generated = 0
        self.expanded = 0
        self.repeats = 0
        self.redirects = 0
        self.revised = 0
        root_node = self._add_node(self._root_t, _NO_NODE, 0)
        self.clear[root_node] = float(clearance(self.root[None, :].astype(np.float64))[0])

    @property
    def root_t(self) -> tuple[int, int, int]:
        return self._root_t

    @property
    def target_t(self) -> tuple[int, int, int]:
        return self._target_t

    # --- nodes -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.parent)

    def _add_node(self, q: tuple[int, int, int], parent: int, depth: int) -> int:
        node = len(self.parent)
        self.xyz.extend(q)
        h = self.heuristic(q)
        self.parent.append(parent)
        self.depth.append(depth)
        self.h.append(h)
        self.clear.append(0.0)
        self.status.append(OPEN)
        self.next_sibling.append(self.first_child[parent] if parent >= 0 else _NO_NODE)
        self.first_child.append(_NO_NODE)
        if parent >= 0:
            self.first_child[parent] = node
        self.index.insert(q, node)
        heapq.heappush(self.open, (self.config.step * depth + h, h, node))
        return node

    def coords(self, node: int) -> tuple[int, int, int]:
        i = 3 * node
        return self.xyz[i], self.xyz[i + 1], self.xyz[i + 2]

    def coords_array(self, first: int = 0, stop: int | None = None) -> NDArray[np.float64]:
        """Coordinates of nodes ``first..stop-1`` as a float (n, 3) array (a copy)."""
        stop = len(self) if stop is None else stop
        return np.array(self.xyz[3 * first:3 * stop], dtype=np.float64).reshape(-1, 3)

    def path_to_root(self, node: int) -> NDArray[np.int64]:
        """Coordinates from ``node`` back to the root, (depth + 1, 3)."""
        chain = []
        while node != _NO_NODE:
            chain.append(self.coords(node))
            node = self.parent[node]
        return np.array(chain, dtype=np.int64).reshape(-1, 3)

    # --- rules and heuristic ------------------------------------------------------------
    def _rules(self, q: tuple[int, int, int]) -> list[tuple[int, int, int]]:
        """The six rule vectors at q, rounded to whole units: +V1, +V2, +V3, −V1, −V2, −V3."""
        t = self._target_t
        dx, dy, dz = t[0] - q[0], t[1] - q[1], t[2] - q[2]
        norm = math.sqrt(dx * dx + dy * dy + dz * dz)
        e1 = (dx / norm, dy / norm, dz / norm) if norm else (1.0, 0.0, 0.0)
        horiz = math.hypot(e1[0], e1[1])  # e2 = (-sin θ, cos θ, 0), θ the heading of e1
        e2 = (-e1[1] / horiz, e1[0] / horiz, 0.0) if horiz > 1e-12 else (0.0, 1.0, 0.0)
        e3 = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
              e1[0] * e2[1] - e1[1] * e2[0])
        step = self.config.step
        rows = []
        for e in (e1, e2, e3):
            scale = step / max(abs(e[0]), abs(e[1]), abs(e[2]))
            rows.append((math.floor(e[0] * scale + 0.5), math.floor(e[1] * scale + 0.5),
                         math.floor(e[2] * scale + 0.5)))
        return rows + [(-a, -b, -c) for a, b, c in rows]

    def heuristic(self, q: tuple[int, int, int]) -> float:
        """h(q) = K1·|α| (degrees) + K2·(Chebyshev distance to the goal region)."""
        cfg = self.config
        t = self._target_t
        d = max(abs(q[0] - t[0]), abs(q[1] - t[1]), abs(q[2] - t[2]))
        h = cfg.k2 * max(0.0, d - cfg.radius)
        if cfg.k1 and self._axis_norm:
            r = self._root_t
            rel = (q[0] - r[0], q[1] - r[1], q[2] - r[2])
            norm = math.sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2])
            if norm:
                a = self._axis
                cos = (rel[0] * a[0] + rel[1] * a[1] + rel[2] * a[2]) / (norm * self._axis_norm)
                h += cfg.k1 * math.degrees(math.acos(min(1.0, max(-1.0, cos))))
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
        """The termination test: close enough to the target, with a free motion to it (the
        motion the micro-steps will make: :func:`arc_points`)."""
        q = self.coords(node)
        t = self._target_t
        if max(abs(q[0] - t[0]), abs(q[1] - t[1]), abs(q[2] - t[2])) >= self.config.radius:
            return False
        if q == t:
            return True
        if self._target_clear is None:
            self._target_clear = float(self.clearance_of(np.array([t], dtype=np.float64))[0])
        return self._arc_free(q, t, self.clear[node], self._target_clear)

    def _arc_free(self, qa: tuple[int, int, int], qb: tuple[int, int, int],
                  clear_a: float, clear_b: float) -> bool:
        """Whether the motion a → b is free, as the micro-steps will make it: straight when
        it is at most one step long, else through the rounded points of :func:`arc_points`."""
        if clear_a + clear_b > max(abs(qa[0] - qb[0]), abs(qa[1] - qb[1]), abs(qa[2] - qb[2])):
            return True  # covered by the two free balls
        points = [qa] + arc_points(qa, qb, self.config.step)
        n = len(points) - 1
        ca = [clear_a] + [math.nan] * (n - 1)
        cb = [math.nan] * (n - 1) + [clear_b]
        return bool(self.motion_free(points[:-1], points[1:], ca, cb).all())

    def expand(self, node: int) -> None:
        """Apply the six rules to ``node`` (already CLOSED) and set the pointers.

        A successor meets the rule's precondition when it is inside the joint range and its
        state is free (the original thesis's precondition); those are the generated nodes. The motion
        to a successor is checked only when it could become a new node: a successor within
        the tolerance of a stored node is that node (its own arcs were checked), and a
        redirect checks the motion to the stored node itself.
        """
        cfg = self.config
        q = self.coords(node)
        umax = cfg.units_max
        rules = self._fixed_rules if self._fixed_rules is not None else self._rules(q)
        succ_t = [(q[0] + a, q[1] + b, q[2] + c) for a, b, c in rules]
        succ_t = [s for s in succ_t if 0 <= min(s) and max(s) <= umax]
        self.expanded += 1
        if not succ_t:
            return
        own = self.clear[node]
        clear: list[float] | None = None  # successors' clearances, when computed
        if own <= cfg.step:  # the successors are not all inside this node's free ball
            clear = self.clearance_of(succ_t).tolist()
            keep = [i for i, c in enumerate(clear) if c >= 0]
            if len(keep) < len(succ_t):
                succ_t = [succ_t[i] for i in keep]
                clear = [clear[i] for i in keep]
            if not succ_t:
                return
        self.generated += len(succ_t)
        found = self.index.nearest(succ_t)
        if clear is not None:
            # the motions the two free balls do not cover, to successors that are no stored
            # node's repeat, are certified (one batch); a blocked one is dropped
            doubt = [i for i, (m, _) in enumerate(found) if m == _NO_NODE and own + clear[i] <= cfg.step]
            if doubt:
                free = self.motion_free([q] * len(doubt), [succ_t[i] for i in doubt],
                                        [own] * len(doubt), [clear[i] for i in doubt]).tolist()
                blocked = {i for i, good in zip(doubt, free) if not good}
                if blocked:
                    keep = [i for i in range(len(succ_t)) if i not in blocked]
                    succ_t = [succ_t[i] for i in keep]
                    clear = [clear[i] for i in keep]
                    found = [found[i] for i in keep]
        tol = cfg.tolerance
        new_depth = self.depth[node] + 1
        added: list[tuple[int, tuple[int, int, int], int]] = []  # node, point, successor index
        for i, (s, (m, md)) in enumerate(zip(succ_t, found)):
            for sib, o, _ in added:  # nodes added by this expansion are not in the lookup
                sd = max(abs(o[0] - s[0]), abs(o[1] - s[1]), abs(o[2] - s[2]))
                if sd <= tol and (m == _NO_NODE or sd < md or (sd == md and sib < m)):
                    m, md = sib, sd
            if m == _NO_NODE:
                added.append((self._add_node(s, node, new_depth), s, i))
                continue
            self.repeats += 1
            if new_depth < self.depth[m] and self._free_arc(node, m):
                self._redirect(m, node, new_depth)
        if added:
            values = ([clear[i] for _, _, i in added] if clear is not None
                      else self.clearance_of([s for _, s, _ in added]).tolist())
            for (n, _, _), c in zip(added, values):
                self.clear[n] = c

    def _free_arc(self, a: int, b: int) -> bool:
        return self._arc_free(self.coords(a), self.coords(b), self.clear[a], self.clear[b])

    def _redirect(self, m: int, new_parent: int, new_depth: int) -> None:
        """Point ``m`` at ``new_parent`` and revise ``m`` and its descendants' g."""
        self.redirects += 1
        old_parent = self.parent[m]
        prev, c = _NO_NODE, self.first_child[old_parent]
        while c != m:  # unlink m from its old parent's children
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


def search(start: ArrayLike, goal: ArrayLike, *, config: SearchConfig, clearance: Clearance,
           motion_free: MotionFree, should_stop: StopCondition | None = None) -> SearchResult:
    """Sequential A* from ``start`` to ``goal`` (integer reference units, (3,)).

    ``clearance`` and ``motion_free`` are the collision model (see :class:`Tree`);
    ``should_stop`` is polled after every expansion and ends the search with the status it
    returns (e.g. :func:`deadline`).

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
        elif not float(clearance(arr[None, :])[0]) >= 0:
            reason = f"{which} {arr.astype(int).tolist()} is in collision"
        if reason:
            stats = SearchStats(nodes_generated=0, nodes_expanded=0, nodes_stored=0, repeats=0,
                                redirects=0, revised_descendants=0, path_length=0, cost=0.0,
                                wall_time_s=time.perf_counter() - t0)
            return SearchResult(status=bad, path=empty, stats=stats, reason=reason)
    tree = Tree(start, goal, config, clearance, motion_free)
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
