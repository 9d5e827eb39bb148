"""The parallel bidirectional search of the original thesis (two A* searches growing towards each other).

Two identical production systems grow trees towards each other: X from the start towards
the goal, Y from the goal towards the start. Each is a :class:`Searcher` — the sequential
:class:`~ma2k_bus.search.astar.Tree` plus what it knows of the opposite tree. The code is
the same for both roles; only the root and the target differ. The work per node and per
batch is compiled (:mod:`ma2k_bus.search.kernel`), and so is the in-process lockstep loop.

**What each node knows of the other tree.** Its nearest opposite node (Chebyshev
distance, and that node's g), found in an :class:`OppositeIndex`; the opposite root is
known from the start (it is this tree's target, with g = 0). The heuristic is the original's
``h = K1·|α| + K2·d(n, goal region) + K3·dist(n, nearest opposite) + K4·depth(nearest
opposite)``, the depth being g / step: the original's code (its figure 8.3, ``coste_otro``,
"the depth of the opposite node") weighs the opposite node's depth in arcs, not its g in
units, so K4 = 100 weighs one arc of the other tree like one unit of distance weighted
by K2 = 100.

**The cycle** (as the original thesis describes it), run by a driver in *rounds* of ``k5`` expansions:

1. take in the opposite side's node batch (:meth:`Searcher.receive`): the new opposite
   nodes enter the index, every OPEN node's nearest opposite node is brought up to date
   against them, h is recomputed and OPEN reordered;
2. up to ``k5`` times: take the best node; if it meets the other tree (an opposite node
   within ``meet_tolerance`` and a free motion to it) or reaches the target region, stop
   with a :class:`Meeting`; otherwise expand it;
3. hand out the nodes generated in this round (:meth:`Searcher.take_batch`), an empty
   batch if none, because a lockstep receiver waits for it.

A driver decides when batches move. :func:`run_lockstep` is the in-process reference of
the original's synchronous mode: in round r each side first takes the other's batch of round
r − 1, so neither waits for a batch that has not been sent, and the result does not
depend on timing. The distributed searchers run the same schedule over the bus.

**Ending.** A side that meets stops and announces its meeting (tag 2). In lockstep the
other side learns it when it takes that round's batch; when both met in the same round,
X's meeting wins. The half paths are root → meeting node in each tree; the full path is
X's half followed by Y's half reversed.
"""


from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ConfigError
from ma2k_bus.search.astar import SearchConfig, SearchModel, StopCondition, Tree, _grown
from ma2k_bus.search.compiled import kernel
from ma2k_bus.search.outcome import SearchStats, Status

X, Y = "X", "Y"  # the two roles: from the start, from the goal

_COARSE = 32  # units: the least side of the coarse cells of the opposite index
#: the stop condition of :func:`run_lockstep` is polled every this many rounds
POLL_ROUNDS = 16


@dataclass(frozen=True, kw_only=True)
class BiConfig:
    """Parameters of a bidirectional search: the sequential ones plus K3, K4, K5.

    k3: weight of the distance to the nearest opposite node (≥ 0).
    k4: weight of the nearest opposite node's depth, g / step (≥ 0; the original's code weights
        the opposite node's *depth*, ``coste_otro``, not its g in units).
    k5: expansions between two exchanges (1..100; the original: 2..5, best 4).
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


def _coarse_grid(p: NDArray[np.float64], units_max: int) -> int:
    """Set the coarse cells' side and count per axis in ``p``; the number of cells."""
    k = kernel()
    side = max(_COARSE, -(-(units_max + 1) // 64))  # at most 64 cells per axis
    per_axis = units_max // side + 1
    p[k.PCSIDE], p[k.PCK] = side, per_axis
    return int(per_axis ** 3)


def _opposite_arrays(cap: int, cells: int) -> list[NDArray[Any]]:
    k = kernel()
    grid = np.zeros((cells, 10), dtype=np.int32)
    grid[:, 0] = -1  # no opposite node in the cell
    grid[:, 1] = -2  # no own node ever in the cell
    return [np.zeros((cap, 3)), np.zeros((cap, 3), dtype=np.int32), np.zeros((256, 4), dtype=np.int32),
            np.zeros(256), grid, np.zeros(cells), np.zeros(k.OCNT_SIZE, dtype=np.int64), np.zeros(4)]


def _grow_opposite(opp: list[NDArray[Any]], more: int) -> None:
    k = kernel()
    need = int(opp[6][k.ON_OPP]) + more
    if need > len(opp[2]):
        opp[2], opp[3] = _grown(opp[2], need), _grown(opp[3], need)


class OppositeIndex:
    """Nearest-node queries (Chebyshev) over the opposite tree's nodes: the compiled index
    of a :class:`Searcher`, on its own (for tests).

    Nodes are kept in lists per coarse cell (32 units). A query with a hint (a node likely
    to be near, whose distance bounds the answer) looks into every cell the bound admits;
    without one it looks into the occupied cells nearer than the best distance found. Ties
    go to the lower id (the older node).
    """

    def __init__(self, units_max: int = 999) -> None:
        self._k = kernel()
        self._p = np.zeros(self._k.P_SIZE)
        self._opp = _opposite_arrays(1, _coarse_grid(self._p, units_max))

    def __len__(self) -> int:
        return int(self._opp[6][self._k.ON_OPP])

    def add(self, coords: ArrayLike, g: ArrayLike) -> None:
        c = np.ascontiguousarray(np.asarray(coords).reshape(-1, 3), dtype=np.int32)
        gv = np.ascontiguousarray(np.asarray(g, dtype=np.float64).reshape(-1))
        _grow_opposite(self._opp, len(c))
        self._k.opposite_add(self._p, tuple(self._opp), c, gv)

    def coords(self, i: int) -> tuple[int, int, int]:
        row = self._opp[2][i]
        return int(row[0]), int(row[1]), int(row[2])

    def g(self, i: int) -> float:
        return float(self._opp[3][i])

    def nearest(self, q: tuple[int, int, int], hint: int = -1) -> tuple[int, int, float]:
        """(id, Chebyshev distance, g) of the node nearest to ``q``; the index must not be
        empty. ``hint`` bounds the search from the start; the answer does not depend on it."""
        i, d, g = self._k.opposite_nearest(self._p, tuple(self._opp), *(int(v) for v in q), hint)
        return int(i), int(d), float(g)


class Searcher(Tree):
    """One side of the bidirectional search (see the module doc). ``role`` is X or Y."""

    def __init__(self, role: str, root: ArrayLike, target: ArrayLike, config: BiConfig,
                 model: SearchModel) -> None:
        if role not in (X, Y):
            raise ConfigError(f"role must be {X!r} or {Y!r}, not {role!r}")
        self.role = role
        self.bi = config
        self.rounds_run = 0     # rounds started, the one that ended the search included
        self.meeting: Meeting | None = None
        super().__init__(root, target, config.search, model)

    # --- the arrays -----------------------------------------------------------------------
    def _setup_opposite(self, p: NDArray[np.float64]) -> None:
        k, cfg = self._k, self.bi
        p[k.PBI], p[k.PK3], p[k.PK4G] = 1.0, cfg.k3, cfg.k4 / cfg.search.step  # K4 weighs depths
        p[k.PMEET], p[k.PK5] = cfg.meet, cfg.k5
        self._opp = _opposite_arrays(len(self._arrays[0]), _coarse_grid(p, cfg.search.units_max))
        # the opposite root is known from the start: this tree's target, with g = 0
        k.opposite_add(p, tuple(self._opp), np.array([self._target_t], dtype=np.int32), np.zeros(1))

    def _grow_own(self, need: int) -> None:
        self._opp[0], self._opp[1] = _grown(self._opp[0], need), _grown(self._opp[1], need)

    def _grow_opposite(self, more: int) -> None:
        _grow_opposite(self._opp, more)

    @property
    def round(self) -> int:
        """Rounds completed (the round a meeting happens in)."""
        return self._count(self._k.CROUNDS)

    # --- heuristic with the opposite tree ---------------------------------------------------
    def heuristic(self, q: tuple[int, int, int]) -> float:
        """h(q) with the opposite terms: + K3·(distance to the nearest opposite node) +
        K4·(its depth)."""
        return float(self._k.node_heuristic(self.t, self.opp, *(int(v) for v in q), -1))

    def nearest_opposite(self, node: int) -> tuple[tuple[int, int, int], float, float]:
        """What ``node`` knows of the other tree: its nearest opposite node's coordinates,
        their Chebyshev distance and that node's g (as of the last batch received)."""
        b, oi, oc = self._opp[0], self._opp[1], self._opp[2]
        row = oc[oi[node, 0]]
        return (int(row[0]), int(row[1]), int(row[2])), float(b[node, 1]), float(b[node, 2])

    # --- exchange -------------------------------------------------------------------------
    def take_batch(self) -> NodeBatch:
        """The nodes generated since the last batch (possibly none)."""
        k = self._k
        counts = self._opp[6]
        first, stop = int(counts[k.OSENT]), len(self)
        counts[k.OPREV], counts[k.OSENT] = first, stop
        rows = self._arrays[0][first:stop]
        return NodeBatch(np.ascontiguousarray(rows[:, :3]), rows[:, k.DEPTH] * float(self.config.step))

    def receive(self, batch: NodeBatch) -> None:
        """Add the opposite side's new nodes; update every OPEN node's nearest opposite node
        against them, recompute h and move the changed nodes in OPEN (the compiled
        :func:`~ma2k_bus.search.kernel.receive`)."""
        if not len(batch):
            return
        self._room(0, len(batch))
        coords = np.array(batch.coords, dtype=np.int32, order="C")  # writable: one compiled signature
        g = np.array(batch.g, dtype=np.float64)
        self._k.receive(self.t, self.opp, coords, g)

    # --- one round ------------------------------------------------------------------------
    def run_round(self) -> Status | None:
        """Up to k5 expansions. Returns SOLVED when this side met the other tree (see
        :attr:`meeting`), NO_PATH when OPEN ran out, NODE_LIMIT at the node limit, else None."""
        self.rounds_run += 1
        room = 6 * self.bi.k5
        self._room(room)
        code = self._k.run_round(self.t, *self._model, self.opp, self._scratch)
        return self._outcome(int(code))

    def _outcome(self, code: int) -> Status | None:
        k = self._k
        if code == k.SOLVED:
            counts = self._opp[6]
            own, o = int(counts[k.OMEET_OWN]), int(counts[k.OMEET_OPP])
            if o == -2:  # the target region itself: the opposite root
                opposite, og = self._target_t, 0.0
            else:
                row = self._opp[2][o]
                opposite, og = (int(row[0]), int(row[1]), int(row[2])), float(self._opp[3][o])
            self.meeting = Meeting(side=self.role, own=self.coords(own), opposite=opposite,
                                   round=self.round, cost=self.config.step * int(self.depth[own]) + og)
            return Status.SOLVED
        return {k.NO_PATH: Status.NO_PATH, k.NODE_LIMIT: Status.NODE_LIMIT}.get(code)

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


def run_lockstep(start: ArrayLike, goal: ArrayLike, *, config: BiConfig, model: SearchModel,
                 should_stop: StopCondition | None = None, poll_every: int = POLL_ROUNDS) -> BiResult:
    """Both searchers in one process on the original's synchronous schedule (see module
    doc), the loop compiled.

    The reference for the distributed lockstep mode: same requests, same bytes.
    ``should_stop`` is polled every ``poll_every`` rounds (e.g.
    :func:`~ma2k_bus.search.astar.deadline`) and ends the search with the status it returns.
    """
    if isinstance(poll_every, bool) or not isinstance(poll_every, int) or poll_every < 1:
        raise ConfigError(f"poll_every must be a positive integer, not {poll_every!r}")
    k = kernel()
    sx = Searcher(X, start, goal, config, model)
    sy = Searcher(Y, goal, start, config, model)
    counts = np.zeros(3, dtype=np.int64)  # rounds, batches, batch nodes
    room = 6 * config.k5
    outcome: dict[str, Status | None] = {X: None, Y: None}
    while True:
        for side in (sx, sy):
            side._room(room, room)
        budget = poll_every - int(counts[0]) % poll_every if should_stop is not None else 1 << 62
        rx, ry = k.lockstep(sx.t, sx.opp, sx._scratch, sy.t, sy.opp, sy._scratch, *sx._model, counts, budget)
        if rx == k.NEED_ROOM:
            continue
        if rx != k.RUNNING or ry != k.RUNNING:
            outcome = {X: sx._outcome(int(rx)), Y: sy._outcome(int(ry))}
            break
        if should_stop is not None and (stop := should_stop()) is not None:
            outcome = {X: stop, Y: stop}
            break
    sx.rounds_run = sy.rounds_run = int(counts[0])
    rounds, batches, batch_nodes = (int(v) for v in counts)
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
