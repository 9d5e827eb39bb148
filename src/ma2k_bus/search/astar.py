"""The graph search of the original thesis (its A* over the arm's configuration space): one direction of search.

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
inside 0..units_max and its state is free (the original's precondition: these are the nodes
generated, T). The motion from q to a successor is certified (by the collision model's
exact motion certification) when the successor would become a new node; a successor within
the repeat tolerance of a stored node is that node, whose own arcs were checked.

**Where nodes live.** Nodes sit on the integer lattice of reference units: the arm takes
integer references, and rounding the rule vectors keeps every arc at exactly ``step``. The
variable triad's successors fall on no coarser lattice, so *repeated nodes* are recognised
within a tolerance: a successor is a repeat of the nearest stored node whose Chebyshev
distance to it is at most ``repeat_tolerance`` units (default ``step − 1``: closer than one
amplitude); ties go to the older node. Stored nodes are therefore pairwise more than the
tolerance apart, so a grid of cubic cells of side ``tolerance + 1`` holds at most one node
per cell and a repeat is found by looking at the 27 cells around the successor (one cell
for tolerance 0, exact repeats only). The grid is kept in blocks of 8 × 8 × 8 cells,
allocated as nodes arrive, found through a dense table (or, for ranges too large for one,
a hash): no scan of the tree, ever, and the memory of the explored region only.

**Graph search.** A* with OPEN as a binary heap ordered by (f, h, node id) — the explicit
tie-break makes runs deterministic; a node whose key changes moves in the heap. A repeat reached by a shorter
route has its pointer redirected to the new parent (after checking that motion); when the
repeat is CLOSED, all its descendants are revised (their g drops by the same amount, OPEN
ones are re-queued). ``g = step × depth`` (every arc costs one amplitude, even a redirected
arc that is longer; micro-step generation splits such arcs).

**Heuristic.** ``h = K1·|α| + K2·d`` with α the angle in degrees between root → node and
root → target in C-space, and d the Chebyshev distance from the node to the *goal region*
(the original's h estimates the cost to reach "any of the goals"): ``max(0, d(n, target) −
goal_radius)``. Shifting by the constant radius changes no order among nodes outside the
region and makes K1 = 0, K2 = 1 admissible and consistent.

**Termination.** The best node ends the search when its Chebyshev distance to the target is
below ``goal_radius`` (default 2 × step) and the straight motion from it to the target is
free.

**Where it runs.** The loop and every step of it are compiled
(:mod:`ma2k_bus.search.kernel`); :class:`Tree` holds the arrays, grows them, and offers the
steps one at a time to tests and studies. The collision model is handed over as data (its
``kernel_model``: a kind and parameter arrays, docs/SEARCH.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ConfigError
from ma2k_bus.search.compiled import kernel
from ma2k_bus.search.outcome import SearchResult, SearchStats, Status

StopCondition = Callable[[], "Status | None"]
#: (kind, params, boxes): a collision model as the compiled kernel takes it.
KernelModel = tuple[int, NDArray[np.float64], NDArray[np.float64]]

OPEN, CLOSED = 1, 0
_DENSE_GRID_LIMIT = 1 << 22  # blocks in the dense block table (16 MiB of int32 at most)
_NO_NODE = -1
_FIRST_CAPACITY = 1024
#: the stop condition is polled every this many expansions (the compiled loop runs between)
POLL_EXPANSIONS = 256


#: the distance to the goal in the heuristic: the straight Chebyshev distance (the original
#: thesis's) or the length of the guide grid's free route (docs/SEARCH.md, "The guide grid")
DISTANCES = ("straight", "grid")
#: the guide grid's spacing (units) unless asked otherwise (docs/SEARCH.md), and its most
#: points per joint
GUIDE_SPACING = 48
GUIDE_POINTS = 128


class SearchModel(Protocol):
    """What the search takes of a collision model: its compiled form, and a clearance
    for the checks of the start and the goal."""

    @property
    def kernel_model(self) -> KernelModel: ...

    def clearance(self, q_units: NDArray[np.float64]) -> NDArray[np.float64]: ...


@dataclass(frozen=True, kw_only=True)
class SearchConfig:
    """Parameters of one search, validated on construction.

    step: micro-step amplitude in reference units (1..99; the original thesis used 7).
    k1, k2: heuristic weights (≥ 0; the original's range 1..100).
    triad: "variable" (the original's choice) or "fixed".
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
    distance: str = "straight"
    guide_spacing: int = GUIDE_SPACING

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
        if self.distance not in DISTANCES:
            raise ConfigError(f"distance must be one of {', '.join(DISTANCES)}, not {self.distance!r}")
        least = -(-self.units_max // (GUIDE_POINTS - 1))
        if (isinstance(self.guide_spacing, bool) or not isinstance(self.guide_spacing, int)
                or not least <= self.guide_spacing <= self.units_max):
            raise ConfigError(f"guide_spacing must be an integer {least}..{self.units_max} units (at most "
                              f"{GUIDE_POINTS} grid points per joint), not {self.guide_spacing!r}")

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


def arc_parts(path: ArrayLike, step: int) -> NDArray[np.int64]:
    """How many parts each arc of ``path`` (k, 3) is split into so that no increment exceeds
    ``step``: ``ceil(Chebyshev / step)``, at least 1 (k − 1,)."""
    p = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    return np.maximum(1, -(-np.abs(np.diff(p, axis=0)).max(axis=1, initial=0) // step))


def path_points(path: ArrayLike, step: int, parts: ArrayLike | None = None) -> NDArray[np.int64]:
    """The integer points every arc of ``path`` (k, 3) is split into so that no increment
    exceeds ``step``, one after the other (m, 3): arc i → i + 1 in ``parts[i]`` equal parts
    (default ``ceil(Chebyshev / step)``, at least 1), each point rounded half up, the arc's
    start excluded and its end included (``path[0]`` is not among them). The search checks
    long arcs (redirected repeats, the last gap to the target) through these very points,
    and the micro-steps are made of them (the kernel's ``arc_point`` rounds the same way)."""
    p = np.asarray(path, dtype=np.int64).reshape(-1, 3)
    if len(p) < 2:
        return np.zeros((0, 3), dtype=np.int64)
    a, delta = p[:-1], np.diff(p, axis=0)
    n = arc_parts(p, step) if parts is None else np.asarray(parts, dtype=np.int64).reshape(len(delta))
    ends = np.cumsum(n)  # one past each arc's last point
    arc = np.repeat(np.arange(len(n)), n)  # the arc of each point, and its part 1..n
    i = np.arange(len(arc)) - np.repeat(ends - n, n) + 1
    # a + (b − a)·i / n + ½ in the order Python's integers and floats take it: the product
    # exact, one correctly rounded division, then the two additions
    out = np.floor(a[arc] + (delta[arc] * i[:, None]) / n[arc][:, None] + 0.5).astype(np.int64)
    out[ends - 1] = p[1:]  # each arc ends at its end exactly
    return out


def arc_points(a: tuple[int, int, int], b: tuple[int, int, int], step: int,
               parts: int | None = None) -> list[tuple[int, int, int]]:
    """:func:`path_points` of the one arc a → b (``parts`` equal parts if given), as tuples."""
    pts = path_points((a, b), step, None if parts is None else (parts,))
    return [(int(x), int(y), int(z)) for x, y, z in pts.tolist()]


class RepeatIndex:
    """Finds the stored node nearest to a point within the repeat tolerance (see module doc):
    the compiled index of a :class:`Tree`, on its own (for tests). ``_dense`` is the dense
    block table, or None where the blocks are found through a hash."""

    def __init__(self, tolerance: int, units_max: int) -> None:
        self.tolerance = tolerance
        self._k = kernel()
        self._p = np.zeros(self._k.P_SIZE)
        self._c = np.zeros(self._k.C_SIZE, dtype=np.int64)
        self._g, self._hk, self._hv, self._bp = _index_arrays(self._p, tolerance, units_max)
        self._dense = self._g if self._p[self._k.PDENSE] else None
        self._coords = np.zeros((_FIRST_CAPACITY, 3), dtype=np.int32)

    def insert(self, q: tuple[int, int, int], node: int) -> None:
        """Add ``node`` (ids are given in order 0, 1, 2, …) at ``q``."""
        k = self._k
        if node >= len(self._coords):
            self._coords = _grown(self._coords, node + 1)
        if not self._p[k.PDENSE] and 2 * (self._c[k.CHCOUNT] + 1) > len(self._hk):
            self._hk, self._hv = _rehashed(self._hk, self._hv, self._c[k.CHCOUNT] + 1)
        self._bp = _grown_pool(self._bp, int(self._c[k.CNBLOCKS]) + 1)
        self._coords[node] = q
        k.index_put(self._p, self._c, self._g, self._hk, self._hv, self._bp, *(int(v) for v in q), node + 1)

    def nearest(self, points: list[tuple[int, int, int]]) -> list[tuple[int, int]]:
        """For each point, the stored node nearest to it within the tolerance and its
        Chebyshev distance, ``(-1, tolerance + 1)`` when there is none; ties go to the lower
        node id."""
        k = self._k
        return [k.nearest_stored(self._coords, self._p, self._g, self._hk, self._hv, self._bp,
                                 *(int(v) for v in q)) for q in points]

    @property
    def nbytes(self) -> int:
        return int(self._g.nbytes + self._hk.nbytes + self._hv.nbytes + self._bp.nbytes + self._coords.nbytes)


def _index_arrays(p: NDArray[np.float64], tolerance: int, units_max: int
                  ) -> tuple[NDArray[np.int32], NDArray[np.int64], NDArray[np.int32], NDArray[np.int64]]:
    """Set the index's parameters in ``p``; the block table (or a dummy), the block hash
    (or dummies) and the pool of blocks."""
    k = kernel()
    cell = tolerance + 1
    cells = units_max // cell + 3  # one padding cell on each side, per axis
    blocks = -(-cells // 8)
    p[k.PTOL], p[k.PCELL], p[k.PNB] = tolerance, cell, blocks
    dense = blocks ** 3 <= _DENSE_GRID_LIMIT
    p[k.PDENSE] = 1.0 if dense else 0.0
    pool = np.zeros(16 * k.BLOCK, dtype=np.int64)
    if dense:
        return np.zeros(blocks ** 3, dtype=np.int32), np.full(1, -1, dtype=np.int64), np.zeros(1, dtype=np.int32), pool
    return (np.zeros(1, dtype=np.int32), np.full(1024, -1, dtype=np.int64), np.zeros(1024, dtype=np.int32), pool)


def _grown_pool(pool: NDArray[np.int64], blocks: int) -> NDArray[np.int64]:
    return _grown(pool, blocks * kernel().BLOCK) if blocks * kernel().BLOCK > len(pool) else pool


def _grown(a: NDArray[Any], need: int) -> NDArray[Any]:
    """``a`` with its first axis doubled until it holds ``need`` rows (the rows kept)."""
    size = len(a)
    while size < need:
        size *= 2
    out = np.zeros((size,) + a.shape[1:], dtype=a.dtype)
    out[:len(a)] = a
    return out


def _rehashed(hk: NDArray[np.int64], hv: NDArray[np.int32], count: int
              ) -> tuple[NDArray[np.int64], NDArray[np.int32]]:
    size = len(hk)
    while 2 * count > size:
        size *= 2
    nk, nv = np.full(size, -1, dtype=np.int64), np.zeros(size, dtype=np.int32)
    kernel().rehash(hk, hv, nk, nv)
    return nk, nv


def _dummy_opposite() -> tuple[NDArray[Any], ...]:
    """The bidirectional state a sequential tree passes (never read: P[PBI] is 0)."""
    k = kernel()
    return (np.zeros((1, 3)), np.zeros((1, 3), dtype=np.int32), np.zeros((1, 4), dtype=np.int32),
            np.zeros(1), np.zeros((1, 16), dtype=np.int32), np.zeros(1),
            np.zeros(k.OCNT_SIZE, dtype=np.int64), np.zeros(4), np.zeros(1, dtype=np.int64))


class Tree:
    """One direction of search: nodes, OPEN, CLOSED and the production rules, in the
    compiled kernel's arrays (see :mod:`ma2k_bus.search.kernel`).

    ``root`` and ``target`` are integer reference units (3,); ``model`` is the collision
    model (:class:`SearchModel`). A node whose clearance exceeds one step has all six
    successors and their motions free, so they are not checked again.
    """

    def __init__(self, root: ArrayLike, target: ArrayLike, config: SearchConfig,
                 model: SearchModel) -> None:
        k = self._k = kernel()
        self.config = config
        self.model = model
        self._model = model.kernel_model
        self.root = np.asarray(root, dtype=np.int64).reshape(3)
        self.target = np.asarray(target, dtype=np.int64).reshape(3)
        self._root_t = tuple(int(v) for v in self.root)
        self._target_t = tuple(int(v) for v in self.target)
        p = np.zeros(k.P_SIZE)
        p[k.PSTEP], p[k.PK1], p[k.PK2] = config.step, config.k1, config.k2
        p[k.PRADIUS], p[k.PUMAX] = config.radius, config.units_max
        p[k.PFIXED] = 1.0 if config.triad == "fixed" else 0.0
        p[k.PRX:k.PRZ + 1] = self._root_t
        p[k.PTX:k.PTZ + 1] = self._target_t
        axis = [t - r for t, r in zip(self._target_t, self._root_t)]
        p[k.PAXIS_NORM] = math.sqrt(sum(c * c for c in axis))
        p[k.PTARGET_CLEAR] = math.nan
        p[k.PMAXN] = config.max_nodes
        g, hk, hv, pool = _index_arrays(p, config.tolerance, config.units_max)
        rules = np.zeros((6, 3), dtype=np.int32)  # the fixed triad's, set with the root
        cap = _FIRST_CAPACITY
        nodes = np.zeros((cap, k.I_COLS), dtype=np.int32)
        self._arrays = [nodes, np.zeros(cap, dtype=np.uint8), np.zeros((cap, k.F_COLS)),
                        np.zeros(k.C_SIZE, dtype=np.int64), p, rules, g, hk, hv, pool,
                        self._guide(p)]
        self._scratch = np.zeros(cap, dtype=np.int32)
        self._setup_opposite(p)
        self._retuple()
        k.init_root(self.t, *self._model, self.opp)

    def _guide(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """The guide grid's field (with distance "grid"; its slots set in ``p``), or a
        dummy."""
        k = self._k
        self._guide_info: dict[str, Any] | None = None
        if self.config.distance != "grid":
            return np.zeros(1)
        s = self.config.guide_spacing
        n = self.config.units_max // s + 1
        kind, params, boxes = self._model
        coarse = params.copy()
        coarse[0] = max(params[0], s / 8.0)  # the guide's motions are checked to pieces of s / 8
        field, calls = k.guide_field(kind, coarse, boxes, s, n, *self._target_t, *self._root_t, 2 * s)
        reached = field[np.isfinite(field)]
        # none reached: no grid point sees the target, and every node gets the straight order
        self._guide_info = {"spacing": s, "clearances": int(calls), "sees_target": bool(reached.size)}
        p[k.PGRID], p[k.PGN] = s, n
        p[k.PGFAR] = (float(reached.max()) if reached.size else 0.0) + s
        p[k.PGOFF] = k.guide_distance(p, field, *self._target_t)
        return field

    def guide_info(self) -> dict[str, Any] | None:
        """What the guide grid was (None with the straight distance): its spacing, the
        clearances it took, and whether any of its points sees the target (when none does,
        the heuristic orders the nodes as the straight distance does)."""
        return None if self._guide_info is None else dict(self._guide_info)

    # --- the arrays -----------------------------------------------------------------------
    def _setup_opposite(self, p: NDArray[np.float64]) -> None:
        self._opp = list(_dummy_opposite())

    def _retuple(self) -> None:
        self.t = tuple(self._arrays)
        self.opp = tuple(self._opp)

    def _room(self, nodes: int, opposite: int = 0) -> None:
        """Make room for ``nodes`` more nodes (and ``opposite`` more opposite nodes)."""
        k = self._k
        a = self._arrays
        need = int(a[3][k.CN]) + nodes
        if need > len(a[0]):
            for i in (0, 1, 2):
                a[i] = _grown(a[i], need)
            self._scratch = _grown(self._scratch, need)
            self._grow_own(need)
        if not a[4][k.PDENSE] and 2 * (a[3][k.CHCOUNT] + nodes) > len(a[7]):
            a[7], a[8] = _rehashed(a[7], a[8], int(a[3][k.CHCOUNT]) + nodes)
        a[9] = _grown_pool(a[9], int(a[3][k.CNBLOCKS]) + nodes)
        if opposite:
            self._grow_opposite(opposite)
        self._retuple()

    def _grow_own(self, need: int) -> None:
        pass

    def _grow_opposite(self, more: int) -> None:
        pass

    @property
    def root_t(self) -> tuple[int, int, int]:
        return self._root_t

    @property
    def target_t(self) -> tuple[int, int, int]:
        return self._target_t

    # --- nodes (views of the arrays; for tests and studies) --------------------------------
    def __len__(self) -> int:
        return int(self._arrays[3][self._k.CN])

    def _col(self, col: int) -> NDArray[np.int32]:
        return self._arrays[0][:len(self), col]

    parent = property(lambda self: self._col(self._k.PARENT))
    depth = property(lambda self: self._col(self._k.DEPTH))
    first_child = property(lambda self: self._col(self._k.CHILD))
    next_sibling = property(lambda self: self._col(self._k.SIB))

    @property
    def status(self) -> NDArray[np.uint8]:
        return self._arrays[1][:len(self)]

    @property
    def h(self) -> NDArray[np.float64]:
        return self._arrays[2][:len(self), self._k.FH]

    @property
    def clear(self) -> NDArray[np.float64]:
        return self._arrays[2][:len(self), self._k.FCLEAR]

    @property
    def open(self) -> list[tuple[float, float, int]]:
        """OPEN's heap entries as (f, h, node)."""
        k, a = self._k, self._arrays
        step = self.config.step
        return [(step * int(a[0][n, k.DEPTH]) + float(a[2][n, k.FH]), float(a[2][n, k.FH]), int(n))
                for n in a[0][:a[3][k.CHSIZE], k.HEAP].tolist()]

    def _count(self, i: int) -> int:
        return int(self._arrays[3][i])

    generated = property(lambda self: self._count(self._k.CGEN))
    expanded = property(lambda self: self._count(self._k.CEXP))
    repeats = property(lambda self: self._count(self._k.CREP))
    redirects = property(lambda self: self._count(self._k.CREDIR))
    revised = property(lambda self: self._count(self._k.CREV))
    #: the collision work of the expansions: successors' clearances computed, successors'
    #: motions certified (the rest were covered by the expanded node's free ball)
    clearances = property(lambda self: self._count(self._k.CCLEARANCES))
    certified = property(lambda self: self._count(self._k.CCERTIFIED))

    def coords(self, node: int) -> tuple[int, int, int]:
        row = self._arrays[0][node]
        return int(row[0]), int(row[1]), int(row[2])

    def coords_array(self, first: int = 0, stop: int | None = None) -> NDArray[np.float64]:
        """Coordinates of nodes ``first..stop-1`` as a float (n, 3) array (a copy)."""
        stop = len(self) if stop is None else stop
        return self._arrays[0][first:stop, :3].astype(np.float64)

    def path_to_root(self, node: int) -> NDArray[np.int64]:
        """Coordinates from ``node`` back to the root, (depth + 1, 3)."""
        return self._k.path_to_root(self._arrays[0], node)

    def node_at(self, q: tuple[int, int, int]) -> int | None:
        """The id of the node at exactly ``q``, None if there is none."""
        a = self._arrays
        m, md = self._k.nearest_stored(a[0], a[4], a[6], a[7], a[8], a[9], *(int(v) for v in q))
        return int(m) if m >= 0 and md == 0 else None

    # --- the steps of the search (compiled) -------------------------------------------------
    def heuristic(self, q: tuple[int, int, int]) -> float:
        """h(q) = K1·|α| (degrees) + K2·(distance to the goal region: the straight
        Chebyshev distance, or the guide grid's)."""
        return float(self._k.base_heuristic(self._arrays[4], self._arrays[10], *(int(v) for v in q)))

    def pop_best(self) -> int | None:
        """Take the best OPEN node off the heap and close it; None when OPEN is empty."""
        n = self._k.pop_best(self.t, self.opp)
        return None if n < 0 else int(n)

    def reaches_target(self, node: int) -> bool:
        """The termination test: close enough to the target, with a free motion to it (the
        motion the micro-steps will make: :func:`arc_points`)."""
        return bool(self._k.reaches_target(self.t, *self._model, node))

    def expand(self, node: int) -> None:
        """Apply the six rules to ``node`` (already CLOSED) and set the pointers.

        A successor meets the rule's precondition when it is inside the joint range and its
        state is free (the original's precondition); those are the generated nodes. The
        motion to a successor is certified only when it could become a new node: a
        successor within the tolerance of a stored node is that node (its own arcs were
        checked), and a redirect checks the motion to the stored node itself.
        """
        self._room(6)
        self._k.expand(self.t, *self._model, node, self._scratch, self.opp)

    def run(self, max_expansions: int) -> int:
        """The compiled loop for at most ``max_expansions`` expansions; the kernel's outcome
        code (room is made as the tree grows)."""
        k = self._k
        end = self.expanded + max_expansions  # the budget goes on across the room made
        while True:
            code = k.run_search(self.t, *self._model, self.opp, self._scratch, end - self.expanded)
            if code != k.NEED_ROOM:
                return int(code)
            self._room(6)

    def stats(self, final: int | None, wall_time_s: float) -> SearchStats:
        length = int(self.depth[final]) if final is not None else 0
        return SearchStats(
            nodes_generated=self.generated, nodes_expanded=self.expanded, nodes_stored=len(self),
            repeats=self.repeats, redirects=self.redirects, revised_descendants=self.revised,
            path_length=length, cost=float(self.config.step * length), wall_time_s=wall_time_s)


def check_ends(start: ArrayLike, goal: ArrayLike, config: SearchConfig, model: SearchModel
               ) -> tuple[Status, str] | None:
    """Why the start or the goal cannot be searched from (status, reason), None when both can."""
    for which, q, bad in (("start", start, Status.INVALID_START), ("goal", goal, Status.INVALID_GOAL)):
        arr = np.asarray(q, dtype=np.float64).reshape(-1)
        reason = None
        if arr.shape != (3,) or not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            reason = f"{which} must be 3 integer reference units, got {q!r}"
        elif np.any(arr < 0) or np.any(arr > config.units_max):
            reason = f"{which} {arr.astype(int).tolist()} is outside 0..{config.units_max}"
        elif not float(model.clearance(arr[None, :])[0]) >= 0:
            reason = f"{which} {arr.astype(int).tolist()} is in collision"
        if reason:
            return bad, reason
    return None


def empty_stats(wall_time_s: float) -> SearchStats:
    return SearchStats(nodes_generated=0, nodes_expanded=0, nodes_stored=0, repeats=0, redirects=0,
                       revised_descendants=0, path_length=0, cost=0.0, wall_time_s=wall_time_s)


def search(start: ArrayLike, goal: ArrayLike, *, config: SearchConfig, model: SearchModel,
           should_stop: StopCondition | None = None, poll_every: int = POLL_EXPANSIONS) -> SearchResult:
    """Sequential A* from ``start`` to ``goal`` (integer reference units, (3,)).

    ``model`` is the collision model (:class:`SearchModel`); ``should_stop`` is polled every
    ``poll_every`` expansions (the compiled loop runs in between) and ends the search with
    the status it returns (e.g. :func:`deadline`).

    Returns a :class:`SearchResult`; never raises for a search outcome (bad parameters raise
    :class:`ConfigError` when the config is built).
    """
    t0 = time.perf_counter()
    empty = np.zeros((0, 3), dtype=np.int64)
    bad = check_ends(start, goal, config, model)
    if bad is not None:
        return SearchResult(status=bad[0], path=empty, stats=empty_stats(time.perf_counter() - t0),
                            reason=bad[1])
    if isinstance(poll_every, bool) or not isinstance(poll_every, int) or poll_every < 1:
        raise ConfigError(f"poll_every must be a positive integer, not {poll_every!r}")
    k = kernel()
    tree = Tree(start, goal, config, model)
    budget = poll_every if should_stop is not None else 1 << 62
    final = None
    while True:
        code = tree.run(budget - tree.expanded % budget if should_stop is not None else budget)
        if code == k.SOLVED:
            status, reason, final = Status.SOLVED, "", int(tree.t[3][k.CFINAL])
        elif code == k.NO_PATH:
            status, reason = Status.NO_PATH, "OPEN is empty: no free path on this graph"
        elif code == k.NODE_LIMIT:
            status, reason = Status.NODE_LIMIT, f"{tree.generated} nodes generated"
        elif should_stop is not None and (stop := should_stop()) is not None:
            status, reason = stop, f"stopped after {tree.generated} nodes generated"
        else:
            continue
        break
    path = tree.path_to_root(final)[::-1].copy() if final is not None else empty
    return SearchResult(status=status, path=path, stats=tree.stats(final, time.perf_counter() - t0),
                        reason=reason, guide=tree.guide_info())
