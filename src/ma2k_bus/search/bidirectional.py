"""The original thesis's parallel bidirectional search as a pure core.

Two identical production systems grow trees towards each other: X from the start towards
the goal, Y from the goal towards the start. Each is a :class:`Searcher` — the sequential
:class:`~ma2k_bus.search.astar.Tree` plus what it knows of the opposite tree. The code is
the same for both roles; only the root and the target differ.

**What each node knows of the other tree.** Its nearest opposite node (Chebyshev
distance, and that node's g), found in an :class:`OppositeIndex`; the opposite root is
known from the start (it is this tree's target, with g = 0). The heuristic is the original thesis's
``h = K1·|α| + K2·d(n, goal region) + K3·dist(n, nearest opposite) + K4·depth(nearest
opposite)``, the depth being g / step: the original thesis's code (``coste_otro``,
"the depth of the opposite node") weighs the opposite node's depth in arcs, not its g in
units, so K4 = 100 weighs one arc of the other tree like one unit of distance weighted
by K2 = 100.

**The cycle** (the original thesis's), run by a driver in *rounds* of ``k5`` expansions:

1. take in the opposite side's node batch (:meth:`Searcher.receive`): the new opposite
   nodes enter the index, every OPEN node's nearest opposite node is brought up to date
   against them, h is recomputed and OPEN reordered;
2. up to ``k5`` times: take the best node; if it meets the other tree (an opposite node
   within ``meet_tolerance`` and a free motion to it) or reaches the target region, stop
   with a :class:`Meeting`; otherwise expand it;
3. hand out the nodes generated in this round (:meth:`Searcher.take_batch`), an empty
   batch if none, because a lockstep receiver waits for it.

A driver decides when batches move. :func:`run_lockstep` is the in-process reference of
the original thesis's synchronous mode: in round r each side first takes the other's batch of round
r − 1, so neither waits for a batch that has not been sent, and the result does not
depend on timing. The distributed searchers run the same schedule over the bus.

**Ending.** A side that meets stops and announces its meeting (tag 2). In lockstep the
other side learns it when it takes that round's batch; when both met in the same round,
X's meeting wins. The half paths are root → meeting node in each tree; the full path is
X's half followed by Y's half reversed.
"""

from __future__ import annotations

import heapq
import math
from array import array
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ConfigError
from ma2k_bus.search.astar import OPEN, Clearance, MotionFree, SearchConfig, StopCondition, Tree
from ma2k_bus.search.outcome import SearchStats, Status

X, Y = "X", "Y"  # the two roles: from the start, from the goal

_COARSE = 32  # units: side of the opposite index's cells
_SMALL = 32   # below this many opposite nodes a query looks at all of them


@dataclass(frozen=True, kw_only=True)
class BiConfig:
    """Parameters of a bidirectional search: the sequential ones plus K3, K4, K5.

    k3: weight of the distance to the nearest opposite node (≥ 0).
    k4: weight of the nearest opposite node's depth, g / step (≥ 0; the original thesis's code weights
        the opposite node's *depth*, ``coste_otro``, not its g in units).
    k5: expansions between two exchanges (1..100; the original thesis: 2..5, best 4).
    meet_tolerance: Chebyshev distance (units) at which a node meets an opposite one;
        None means the repeat tolerance (step − 1).
    """

    search: SearchConfig = field(default_factory=SearchConfig)
    k3: float = 1.0
    k4: float = 100.0
    k5: int = 4
    meet_tolerance: int | None = None

    def __post_init__(self) -> None:
        for name in ("k3", "k4"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"{name} must be a finite number >= 0, not {v!r}")
        if isinstance(self.k5, bool) or not isinstance(self.k5, int) or not 1 <= self.k5 <= 100:
            raise ConfigError(f"k5 must be an integer 1..100, not {self.k5!r}")
        tol = self.meet
        if isinstance(tol, bool) or not isinstance(tol, int) or not 0 <= tol < 2 * self.search.step:
            raise ConfigError(f"meet_tolerance must be an integer 0..2*step-1, not {tol!r}")

    @property
    def meet(self) -> int:
        return self.search.tolerance if self.meet_tolerance is None else self.meet_tolerance


@dataclass(frozen=True)
class NodeBatch:
    """The nodes one side generated in one round: coordinates (k, 3) int32 and g (k,)."""

    coords: NDArray[np.int32]
    g: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.g)


@dataclass(frozen=True)
class Meeting:
    """Where a side's search ended: its own node, and the opposite node it met (None when it
    reached the target region itself, in which case ``opposite`` is the target)."""

    side: str
    own: tuple[int, int, int]
    opposite: tuple[int, int, int]
    round: int
    cost: float  # g of the own node + g of the opposite node


def _cheb(gaps: NDArray[np.int64]) -> NDArray[np.int64]:
    """Row maxima of an (n, 3) array: two maxima of columns, which numpy does several times
    faster than a reduction over a trailing axis of three."""
    d = np.maximum(gaps[:, 0], gaps[:, 1])
    np.maximum(d, gaps[:, 2], out=d)
    return d


class OppositeIndex:
    """Nearest-node queries (Chebyshev) over the opposite tree's nodes.

    Nodes are bucketed in cubic cells of 32 units. A query ranks the occupied cells by a
    lower bound of the distance to them and looks inside them in that order until the
    bound exceeds the best distance found; with a hint (a node likely to be near, whose
    distance bounds the answer) it looks at once into every cell the bound admits. Ties
    go to the lower id (the older node).
    """

    def __init__(self) -> None:
        self._coords = np.zeros((256, 3), dtype=np.int64)
        self._pts: list[tuple[int, int, int]] = []  # the same coordinates, as Python values
        self._gs: list[float] = []
        self._n = 0
        self._cells: dict[tuple[int, int, int], list[int]] = {}
        self._cell_keys: list[tuple[int, int, int]] = []
        self._cell_index: dict[tuple[int, int, int], int] = {}
        self._arrays: list[NDArray[np.int64] | None] = []  # each cell's ids, built when asked
        # each cell's centre, doubled to stay integer: 2·lo + (side − 1)
        self._centre2 = np.zeros((0, 3), dtype=np.int64)

    def __len__(self) -> int:
        return self._n

    def add(self, coords: ArrayLike, g: ArrayLike) -> None:
        c = np.asarray(coords, dtype=np.int64).reshape(-1, 3)
        gv = np.asarray(g, dtype=np.float64).reshape(-1)
        k = len(c)
        while self._n + k > len(self._coords):
            self._coords = np.concatenate([self._coords, np.zeros_like(self._coords)])
        self._coords[self._n:self._n + k] = c
        rows = c.tolist()
        self._pts += [(x, y, z) for x, y, z in rows]
        self._gs += gv.tolist()
        new_cells = []
        cells, index, arrays = self._cells, self._cell_index, self._arrays
        for i, (x, y, z) in enumerate(rows, start=self._n):
            key = (x // _COARSE, y // _COARSE, z // _COARSE)
            bucket = cells.get(key)
            if bucket is None:
                cells[key] = bucket = []
                index[key] = len(self._cell_keys) + len(new_cells)
                new_cells.append(key)
                arrays.append(None)
            else:
                arrays[index[key]] = None
            bucket.append(i)
        if new_cells:
            self._cell_keys += new_cells
            self._centre2 = np.concatenate([self._centre2,
                                            np.array(new_cells, dtype=np.int64) * (2 * _COARSE) + (_COARSE - 1)])
        self._n += k

    def _bucket(self, ci: int) -> NDArray[np.int64]:
        """The ids in occupied cell ``ci`` as an array (rebuilt after the cell grew)."""
        arr = self._arrays[ci]
        if arr is None:
            arr = self._arrays[ci] = np.array(self._cells[self._cell_keys[ci]], dtype=np.int64)
        return arr

    def coords(self, i: int) -> tuple[int, int, int]:
        return self._pts[i]

    def g(self, i: int) -> float:
        return self._gs[i]

    def nearest(self, q: tuple[int, int, int], hint: int = -1) -> tuple[int, int, float]:
        """(id, Chebyshev distance, g) of the node nearest to ``q``; the index must not be
        empty. ``hint``, a node likely to be near (the parent's nearest), bounds the search
        from the start so that only the cells closer than it are looked into; the answer
        does not depend on it."""
        p = np.array(q, dtype=np.int64)
        if self._n <= _SMALL:
            d = _cheb(np.abs(self._coords[:self._n] - p))
            i = int(d.argmin())
            return i, int(d[i]), self._gs[i]
        # twice the Chebyshev distance from q to each cell's centre; the gap from q to the
        # cell (0 inside) is max(0, (that − (side − 1)) / 2), an integer
        centre_d2 = _cheb(np.abs(self._centre2 - 2 * p))
        if hint >= 0:  # every cell nearer than the hint, all at once (the hint's own among them)
            h = self._pts[hint]
            bound = max(abs(h[0] - q[0]), abs(h[1] - q[1]), abs(h[2] - q[2]))
            near = np.nonzero(centre_d2 <= 2 * bound + (_COARSE - 1))[0].tolist()
            arrays = self._arrays
            parts = [arrays[ci] if arrays[ci] is not None else self._bucket(ci) for ci in near]
            ids = parts[0] if len(parts) == 1 else np.concatenate(parts)
            key = _cheb(np.abs(self._coords[ids] - p))
            key <<= 32
            key |= ids  # the distance, then the id: ties go to the older node
            m = int(key.min())
            best, best_d = m & 0xFFFFFFFF, m >> 32
            return best, best_d, self._gs[best]
        gap = np.maximum((centre_d2 - (_COARSE - 1)) // 2, 0)
        best, best_d = -1, math.inf
        order = np.argsort(gap, kind="stable")
        for ci, lb in zip(order.tolist(), gap[order].tolist()):
            if lb > best_d:
                break
            ids = self._bucket(ci)
            d = _cheb(np.abs(self._coords[ids] - p))
            j = int(d.argmin())
            dj, idj = int(d[j]), int(ids[j])
            if dj < best_d or (dj == best_d and idj < best):
                best, best_d = idj, dj
        return best, int(best_d), self._gs[best]


class Searcher(Tree):
    """One side of the bidirectional search (see the module doc). ``role`` is X or Y."""

    def __init__(self, role: str, root: ArrayLike, target: ArrayLike, config: BiConfig,
                 clearance: Clearance, motion_free: MotionFree) -> None:
        if role not in (X, Y):
            raise ConfigError(f"role must be {X!r} or {Y!r}, not {role!r}")
        self.role = role
        self.bi = config
        self.opposite = OppositeIndex()
        self.opposite.add(np.asarray(target).reshape(1, 3), [0.0])  # the opposite root
        self.h_base = array("d")
        self.opp_id = array("i")    # the nearest opposite node, an id of ``self.opposite``
        self.opp_dist = array("d")
        self.opp_g = array("d")
        self._last_opp = (0, 0, 0.0)  # what heuristic() found, for _add_node to store
        self._hint = -1
        self._pending_base = 0.0
        self._sent = 0          # nodes handed out so far
        self.round = 0          # rounds completed (the round a meeting happens in)
        self.rounds_run = 0     # rounds started, the one that ended the search included
        self.meeting: Meeting | None = None
        self._k4_per_g = config.k4 / config.search.step  # K4 weighs depths: g / step
        super().__init__(root, target, config.search, clearance, motion_free)

    # --- heuristic with the opposite tree ---------------------------------------------------
    def heuristic(self, q: tuple[int, int, int]) -> float:
        base = Tree.heuristic(self, q)
        oid, od, og = self.opposite.nearest(q, self._hint)
        self._last_opp = (oid, od, og)
        self._pending_base = base
        return base + self.bi.k3 * od + self._k4_per_g * og

    def _add_node(self, q: tuple[int, int, int], parent: int, depth: int) -> int:
        self._hint = self.opp_id[parent] if parent >= 0 else -1  # a successor's nearest is near its parent's
        node = super()._add_node(q, parent, depth)
        self.h_base.append(self._pending_base)
        self.opp_id.append(self._last_opp[0])
        self.opp_dist.append(float(self._last_opp[1]))
        self.opp_g.append(self._last_opp[2])
        return node

    # --- exchange -------------------------------------------------------------------------
    def take_batch(self) -> NodeBatch:
        """The nodes generated since the last batch (possibly none)."""
        first, self._sent = self._sent, len(self)
        coords = np.array(self.xyz[3 * first:3 * self._sent], dtype=np.int32).reshape(-1, 3)
        g = np.array(self.depth[first:self._sent], dtype=np.float64) * self.config.step
        return NodeBatch(coords, g)

    def receive(self, batch: NodeBatch) -> None:
        """Add the opposite side's new nodes; update every OPEN node's nearest opposite node
        against them, recompute h and reorder OPEN (the changed nodes are pushed again and
        their old heap entries skipped as stale, which pops the same order as a rebuilt
        heap)."""
        if not len(batch):
            return
        first_id = len(self.opposite)
        self.opposite.add(batch.coords, batch.g)
        status = np.frombuffer(self.status, dtype=np.uint8)
        open_ids = np.nonzero(status == OPEN)[0]
        if not len(open_ids):
            return
        pts = np.frombuffer(self.xyz, dtype=np.int32).reshape(-1, 3)[open_ids]
        new = batch.coords.astype(np.int32)
        d = np.abs(pts[:, 0, None] - new[None, :, 0])  # (open, batch), one coordinate at a time
        for k in (1, 2):
            np.maximum(d, np.abs(pts[:, k, None] - new[None, :, k]), out=d)
        j = d.argmin(axis=1)
        dj = d[np.arange(len(open_ids)), j].astype(np.float64)
        cur_d = np.frombuffer(self.opp_dist, dtype=np.float64)[open_ids]
        better = dj < cur_d  # ties keep the older node
        if not better.any():
            return
        opp_d = np.frombuffer(self.opp_dist, dtype=np.float64)
        opp_g = np.frombuffer(self.opp_g, dtype=np.float64)
        opp_i = np.frombuffer(self.opp_id, dtype=np.int32)
        ids = open_ids[better]
        opp_i[ids] = first_id + j[better]
        opp_d[ids] = dj[better]
        opp_g[ids] = batch.g[j[better]]
        hv = np.frombuffer(self.h, dtype=np.float64)
        base = np.frombuffer(self.h_base, dtype=np.float64)
        hv[ids] = base[ids] + self.bi.k3 * opp_d[ids] + self._k4_per_g * opp_g[ids]
        del status, opp_d, opp_g, opp_i, hv, base  # release the buffers before the arrays grow again
        step = self.config.step
        depth, h = self.depth, self.h
        if len(self.open) + len(ids) > 4 * len(open_ids) + 1024:  # mostly stale: rebuild
            self.open = [(step * depth[n] + h[n], h[n], n) for n in open_ids.tolist()]
            heapq.heapify(self.open)
        else:  # the changed nodes' old entries go stale (pop_best skips them): push anew
            push, heap = heapq.heappush, self.open
            for n in ids.tolist():
                push(heap, (step * depth[n] + h[n], h[n], n))

    # --- one round ------------------------------------------------------------------------
    def nearest_opposite(self, node: int) -> tuple[tuple[int, int, int], float, float]:
        """What ``node`` knows of the other tree: its nearest opposite node's coordinates,
        their Chebyshev distance and that node's g (as of the last batch received)."""
        return self.opposite.coords(self.opp_id[node]), self.opp_dist[node], self.opp_g[node]

    def meets(self, node: int) -> tuple[tuple[int, int, int], float] | None:
        """The opposite node ``node`` meets (within the meeting tolerance, free motion) and
        that node's g; None when it meets none."""
        q = self.coords(node)
        # an OPEN node's nearest opposite node is kept exact against every batch received
        oid, od, og = self.opp_id[node], self.opp_dist[node], self.opp_g[node]
        if od > self.bi.meet:
            return None
        o = self.opposite.coords(oid)
        if o == q or self._arc_free(q, o, self.clear[node], math.nan):
            return o, og
        return None

    def run_round(self) -> Status | None:
        """Up to k5 expansions. Returns SOLVED when this side met the other tree (see
        :attr:`meeting`), NO_PATH when OPEN ran out, NODE_LIMIT at the node limit, else None."""
        self.rounds_run += 1
        for _ in range(self.bi.k5):
            node = self.pop_best()
            if node is None:
                return Status.NO_PATH
            met = self.meets(node)
            if met is None and self.reaches_target(node):
                met = (self._target_t, 0.0)  # the opposite root
            if met is not None:
                self.meeting = Meeting(side=self.role, own=self.coords(node), opposite=met[0],
                                       round=self.round, cost=self.config.step * self.depth[node] + met[1])
                return Status.SOLVED
            self.expand(node)
            if self.generated >= self.config.max_nodes:
                return Status.NODE_LIMIT
        self.round += 1
        return None

    def node_at(self, q: tuple[int, int, int]) -> int | None:
        """The id of the own node at exactly ``q`` (for a meeting named by the other side)."""
        m, md = self.index.nearest([q])[0]
        return m if m >= 0 and md == 0 else None

    def half_path(self, q: tuple[int, int, int]) -> NDArray[np.int64]:
        """Root → own node at ``q``, (k, 3)."""
        node = self.node_at(q)
        if node is None:
            raise ConfigError(f"{self.role}: no node at {q}")
        return self.path_to_root(node)[::-1].copy()


@dataclass(frozen=True, kw_only=True)
class BiResult:
    """Outcome of a bidirectional search."""

    status: Status
    reason: str
    path: NDArray[np.int64]           # start → goal through the meeting, (L + 1, 3)
    half_x: NDArray[np.int64]
    half_y: NDArray[np.int64]
    meeting: Meeting | None
    nodes_x: int
    nodes_y: int
    expanded_x: int
    expanded_y: int
    rounds: int
    batches: int                      # node batches exchanged (both ways)
    batch_nodes: int                  # nodes carried in them
    stats_x: SearchStats | None = None  # each side's own counters (path_length and cost 0)
    stats_y: SearchStats | None = None


def join_halves(half_x: NDArray[np.int64], half_y: NDArray[np.int64]) -> NDArray[np.int64]:
    """X's half (start → meeting) followed by Y's half reversed (meeting → goal); a
    meeting point shared by both halves appears once."""
    tail = half_y[::-1]
    if len(half_x) and len(tail) and np.array_equal(half_x[-1], tail[0]):
        tail = tail[1:]
    return np.vstack([half_x, tail]) if len(tail) else half_x.copy()


def run_lockstep(start: ArrayLike, goal: ArrayLike, *, config: BiConfig, clearance: Clearance,
                 motion_free: MotionFree, should_stop: StopCondition | None = None) -> BiResult:
    """Both searchers in one process on the original thesis's synchronous schedule (see module doc).

    The reference for the distributed lockstep mode: same requests, same bytes.
    ``should_stop`` is polled after every round (e.g. :func:`~ma2k_bus.search.astar.deadline`)
    and ends the search with the status it returns.
    """
    sx = Searcher(X, start, goal, config, clearance, motion_free)
    sy = Searcher(Y, goal, start, config, clearance, motion_free)
    batches = batch_nodes = 0
    pending: dict[str, NodeBatch | None] = {X: None, Y: None}
    outcome: dict[str, Status | None] = {X: None, Y: None}
    rounds = 0
    while True:
        for side, other in ((sx, sy), (sy, sx)):
            incoming = pending[other.role]
            if incoming is not None:
                side.receive(incoming)
        for side in (sx, sy):
            outcome[side.role] = side.run_round()
        for side in (sx, sy):
            batch = side.take_batch()
            pending[side.role] = batch
            batches += 1
            batch_nodes += len(batch)
        rounds += 1
        done = [s for s in (sx, sy) if outcome[s.role] is not None]
        if done:
            break
        if should_stop is not None and (stop := should_stop()) is not None:
            outcome[X] = outcome[Y] = stop
            break
    winner = next((s for s in (sx, sy) if outcome[s.role] is Status.SOLVED), None)
    empty = np.zeros((0, 3), dtype=np.int64)
    common = dict(nodes_x=sx.generated, nodes_y=sy.generated, expanded_x=sx.expanded,
                  expanded_y=sy.expanded, rounds=rounds, batches=batches, batch_nodes=batch_nodes,
                  stats_x=sx.stats(None, 0.0), stats_y=sy.stats(None, 0.0))
    if winner is None:
        status = outcome[X] or outcome[Y] or Status.NO_PATH
        return BiResult(status=status, reason=f"{status.value} in round {rounds}", path=empty,
                        half_x=empty, half_y=empty, meeting=None, **common)
    meeting = winner.meeting
    assert meeting is not None
    own_half = winner.half_path(meeting.own)
    loser = sy if winner is sx else sx
    if meeting.opposite == loser.root_t:
        other_half = loser.path_to_root(0)[::-1].copy()
    else:
        other_half = loser.half_path(meeting.opposite)
    # the winner's own node and the loser's named node are joined by the meeting arc
    half_x, half_y = (own_half, other_half) if winner is sx else (other_half, own_half)
    path = join_halves(half_x, half_y)
    return BiResult(status=Status.SOLVED, reason="", path=path, half_x=half_x, half_y=half_y,
                    meeting=meeting, **common)
