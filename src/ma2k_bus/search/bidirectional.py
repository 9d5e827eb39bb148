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
r − lag (lag 1 is the original's schedule), so neither waits for a batch that has not been
sent, and the result does not depend on timing. The distributed searchers run the same
schedule over the bus.

**Ending.** With meeting "first" (the original's) a side that meets stops and announces its
meeting (tag 2); with "best" it notes the meeting and searches on until the round
:func:`stop_round` names, then joins its tree to the opposite nodes it has and announces
the cheapest meeting. The other side learns that a side ended when it takes that side's
last batch, and stops. :func:`winner` picks the meeting both agree on. The half paths are
root → meeting node in each tree; the full path is X's half followed by Y's half reversed.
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
from ma2k_bus.search.kernel_layout import MAX_LAG
from ma2k_bus.search.outcome import SearchStats, Status

X, Y = "X", "Y"  # the two roles: from the start, from the goal
#: how a search ends: at the first meeting (the original thesis's), or the cheapest one found
#: in MEETING_ROUNDS rounds more
MEETINGS = ("best", "first")
#: meeting "best": the rounds after the first meeting, in percent of the rounds before it
#: (docs/DISTRIBUTED.md, "Where the trees meet")
MEETING_ROUNDS = 33
#: the lockstep lag (docs/DISTRIBUTED.md, "The lag")
DEFAULT_LAG = 4


def stop_round(first_met: int, percent: int, lag: int) -> int:
    """Meeting "best": the last round a side runs when the earliest first meeting it knows
    of was in round ``first_met``: ``first_met + max(lag − 1, ⌈percent · first_met / 100⌉)``.
    Never less than lag − 1 rounds after it, so that a side learns of the other's earlier
    first meeting (lag rounds later) before its own stop round has passed: both stop after
    the same round."""
    return first_met + max(lag - 1, (first_met * percent + 99) // 100)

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
    meeting: "best" (default) searches on for ``meeting_rounds`` rounds after the first
        meeting either side finds and joins the cheapest meeting of the two trees;
        "first" ends at the first meeting (the original thesis's termination).
    meeting_rounds: with "best", the rounds searched on after the first meeting, in percent
        of the rounds before it (0..1000; at least lag − 1 rounds: :func:`stop_round`;
        docs/DISTRIBUTED.md has the measurement that chose the default).
    lag: in lockstep, round r takes in the other side's batch of round r − lag (1..64;
        1 is the original thesis's schedule; the default, 4, was chosen by wall time:
        docs/DISTRIBUTED.md, "The lag").
    """

    search: SearchConfig = field(default_factory=SearchConfig)
    k3: float = 1.0
    k4: float = 100.0
    k5: int = 4
    meet_tolerance: int | None = None
    meeting: str = "best"
    meeting_rounds: int = MEETING_ROUNDS
    lag: int = DEFAULT_LAG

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
        if self.meeting not in MEETINGS:
            raise ConfigError(f"meeting must be one of {', '.join(MEETINGS)}, not {self.meeting!r}")
        if isinstance(self.lag, bool) or not isinstance(self.lag, int) or not 1 <= self.lag <= MAX_LAG:
            raise ConfigError(f"lag must be an integer 1..{MAX_LAG}, not {self.lag!r}")
        m = self.meeting_rounds
        if isinstance(m, bool) or not isinstance(m, int) or not 0 <= m <= 1000:
            raise ConfigError(f"meeting_rounds must be an integer 0..1000 (percent), not {m!r}")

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


def _coarse_grid(p: NDArray[np.float64], units_max: int) -> None:
    """Set the coarse cells' side and count per axis in ``p``."""
    k = kernel()
    side = max(_COARSE, -(-(units_max + 1) // 64))  # at most 64 cells per axis
    side = -(-side // 4) * 4  # 4 x 4 x 4 fine cells in each
    per_axis = units_max // side + 1
    p[k.PCSIDE], p[k.PCK] = side, per_axis


def _opposite_arrays(cap: int, p: NDArray[np.float64]) -> list[NDArray[Any]]:
    """The bidirectional state of a tree of ``cap`` nodes (the coarse grid set in ``p``)."""
    per_axis = int(p[kernel().PCK])
    cells = per_axis ** 3
    supers = (-(-per_axis // 4)) ** 3  # 4 x 4 x 4 coarse cells each
    # the cells start all zeros (the kernel's "none"), so only the pages the search
    # reaches are ever touched (the cells of 64 ** 3 are 16 MiB: filling in another
    # "none" took about 5 ms a searcher)
    return [np.zeros((cap, 3)), np.zeros((cap, 3), dtype=np.int32), np.zeros((256, 4), dtype=np.int32),
            np.zeros(256), np.zeros((cells, 16), dtype=np.int32), np.zeros(cells), _counts(),
            np.zeros(4), _sub_words(p, supers, _RECORDS)]


#: the occupied coarse cells SUB has records for at first (it grows by doubling)
_RECORDS = 64


def _sub_words(p: NDArray[np.float64], supers: int, records: int) -> NDArray[np.int64]:
    """The opposite index's SUB (kernel doc): per super cell a mask, a list entry (4) and a
    box (6, empty: high x -1 below low x 0), then room for ``records`` occupied coarse
    cells' records."""
    sub = np.zeros(kernel().sub_words(p, records), dtype=np.int64)
    boxes = 5 * supers
    sub[boxes + 3:boxes + 6 * supers:6] = -1
    return sub


def _counts() -> NDArray[np.int64]:
    k = kernel()
    counts = np.zeros(k.OCNT_SIZE, dtype=np.int64)
    counts[k.OFIRST] = counts[k.OBEST_OWN] = counts[k.OBEST_OPP] = -1
    return counts


def _grow_opposite(opp: list[NDArray[Any]], more: int, p: NDArray[np.float64]) -> None:
    """Room for ``more`` opposite nodes: in OC and OG, and in SUB for as many new occupied
    coarse cells (the coarse grid set in ``p``)."""
    k = kernel()
    need = int(opp[6][k.ON_OPP]) + more
    if need > len(opp[2]):
        opp[2], opp[3] = _grown(opp[2], need), _grown(opp[3], need)
    words = int(k.sub_words(p, int(opp[6][k.ON_OCC_OPP]) + more))
    if words > len(opp[8]):
        opp[8] = _grown(opp[8], words)


class OppositeIndex:
    """Nearest-node queries (Chebyshev) over the opposite tree's nodes: the compiled index
    of a :class:`Searcher`, on its own (for tests).

    Nodes are kept in lists per fine cell, with the bounding box of each coarse cell's and
    each super cell's nodes (the kernel's layout). A query with a hint (a node likely to be
    near, whose distance bounds the answer) looks into the cells whose boxes the bound
    reaches, nearest box first; without one the bound starts unlimited. Ties go to the
    lower id (the older node).
    """

    def __init__(self, units_max: int = 999) -> None:
        self._k = kernel()
        self._p = np.zeros(self._k.P_SIZE)
        _coarse_grid(self._p, units_max)
        self._opp = _opposite_arrays(1, self._p)

    def __len__(self) -> int:
        return int(self._opp[6][self._k.ON_OPP])

    def add(self, coords: ArrayLike, g: ArrayLike) -> None:
        c = np.ascontiguousarray(np.asarray(coords).reshape(-1, 3), dtype=np.int32)
        gv = np.ascontiguousarray(np.asarray(g, dtype=np.float64).reshape(-1))
        _grow_opposite(self._opp, len(c), self._p)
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
        _coarse_grid(p, cfg.search.units_max)
        self._opp = _opposite_arrays(len(self._arrays[0]), p)
        self._opp[6][k.OMODE] = 1 if cfg.meeting == "best" else 0
        # the opposite root is known from the start: this tree's target, with g = 0
        k.opposite_add(p, tuple(self._opp), np.array([self._target_t], dtype=np.int32), np.zeros(1))

    def _grow_own(self, need: int) -> None:
        self._opp[0], self._opp[1] = _grown(self._opp[0], need), _grown(self._opp[1], need)

    def _grow_opposite(self, more: int) -> None:
        _grow_opposite(self._opp, more, self._arrays[4])

    @property
    def round(self) -> int:
        """Rounds completed (the round a meeting happens in)."""
        return self._count(self._k.CROUNDS)

    @property
    def first_met(self) -> int:
        """The round of this side's first meeting with meeting "best" (−1: none yet)."""
        return int(self._opp[6][self._k.OFIRST])

    def best_meeting(self) -> Meeting | None:
        """Meeting "best" at the end: the cheapest meeting of this tree with the opposite
        nodes received (the compiled :func:`~ma2k_bus.search.kernel.best_meeting`), None
        when there is none; its round is this side's first meeting's."""
        k = self._k
        if not k.best_meeting(self.t, *self._model, self.opp):
            return None
        meeting = self._meeting()
        return Meeting(side=meeting.side, own=meeting.own, opposite=meeting.opposite,
                       round=max(0, self.first_met), cost=float(self._opp[6][k.OBEST_COST]))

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
        # the wire allows any reference up to 65535, the index this arm's range only: nodes
        # outside it are refused before the kernel indexes anything with them
        top = self.config.units_max
        lo, hi = int(np.min(batch.coords)), int(np.max(batch.coords))
        if lo < 0 or hi > top:
            raise ConfigError(f"a batch of the opposite tree has nodes outside this arm's range 0..{top} "
                              f"(from {lo} to {hi})")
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
            self.meeting = self._meeting()
            return Status.SOLVED
        return {k.NO_PATH: Status.NO_PATH, k.NODE_LIMIT: Status.NODE_LIMIT}.get(code)

    def _meeting(self) -> Meeting:
        """The meeting in OCNT[OMEET_OWN], OCNT[OMEET_OPP] (cost: the two g)."""
        k, counts = self._k, self._opp[6]
        own, o = int(counts[k.OMEET_OWN]), int(counts[k.OMEET_OPP])
        if o == -2:  # the target region itself: the opposite root
            opposite, og = self._target_t, 0.0
        else:
            row = self._opp[2][o]
            opposite, og = (int(row[0]), int(row[1]), int(row[2])), float(self._opp[3][o])
        return Meeting(side=self.role, own=self.coords(own), opposite=opposite,
                       round=self.round, cost=self.config.step * int(self.depth[own]) + og)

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
    guide_x: dict[str, Any] | None = None  # each side's guide grid (distance "grid")
    guide_y: dict[str, Any] | None = None


def join_halves(half_x: NDArray[np.int64], half_y: NDArray[np.int64]) -> NDArray[np.int64]:
    """X's half (start → meeting) followed by Y's half reversed (meeting → goal); a
    meeting point shared by both halves appears once."""
    tail = half_y[::-1]
    if len(half_x) and len(tail) and np.array_equal(half_x[-1], tail[0]):
        tail = tail[1:]
    return np.vstack([half_x, tail]) if len(tail) else half_x.copy()


def winner(meeting: str, x: Meeting | None, y: Meeting | None) -> Meeting | None:
    """The meeting the two sides agree on: the one found; when both found one, with meeting
    "first" the earlier round's, with "best" the cheaper; X's on a tie."""
    if x is None or y is None:
        return x or y
    if meeting == "first":
        return y if y.round < x.round else x
    return y if y.cost < x.cost else x


def run_lockstep(start: ArrayLike, goal: ArrayLike, *, config: BiConfig, model: SearchModel,
                 should_stop: StopCondition | None = None, poll_every: int = POLL_ROUNDS) -> BiResult:
    """Both searchers in one process on the lockstep schedule with ``config.lag`` (see
    module doc and :func:`~ma2k_bus.search.kernel.lockstep`), the loop compiled.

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
    ctl = np.zeros(k.LS_SIZE, dtype=np.int64)
    ctl[k.LS_LAG] = config.lag
    ctl[k.LS_MROUNDS] = config.meeting_rounds if config.meeting == "best" else -1
    ctl[k.LS_SIDE], ctl[k.LS_SIDE + 3] = -1, -1
    hist = np.zeros((2, k.LS_HISTORY), dtype=np.int64)
    sent_g = [np.zeros(len(s._arrays[0])) for s in (sx, sy)]  # each node's g as its batch carried it
    room = 6 * config.k5 + 1  # a round's nodes; batch 0 carries the root besides (the kernel's room)
    stopped: Status | None = None
    while True:
        for i, side in enumerate((sx, sy)):
            side._room(room, room)
            if len(sent_g[i]) < len(side._arrays[0]):
                sent_g[i] = _grown(sent_g[i], len(side._arrays[0]))
        budget = poll_every - int(counts[0]) % poll_every if should_stop is not None else 1 << 62
        rx, _ = k.lockstep(sx.t, sx.opp, sx._scratch, sent_g[0], sy.t, sy.opp, sy._scratch, sent_g[1],
                           *sx._model, counts, ctl, hist, budget)
        if rx == k.NEED_ROOM:
            continue
        if rx == k.SOLVED:  # both sides have ended
            break
        if should_stop is not None and (stopped := should_stop()) is not None:
            break
    sx.rounds_run, sy.rounds_run = int(ctl[k.LS_SIDE + 1]), int(ctl[k.LS_SIDE + 4])
    rounds, batches, batch_nodes = (int(v) for v in counts)
    found: dict[str, Meeting | None] = {}
    ends: dict[str, Status | None] = {}
    for side, code in ((sx, int(ctl[k.LS_SIDE])), (sy, int(ctl[k.LS_SIDE + 3]))):
        if stopped is not None:
            found[side.role], ends[side.role] = (side.best_meeting() if config.meeting == "best" else None), stopped
        elif config.meeting == "best":
            found[side.role], ends[side.role] = side.best_meeting(), side._outcome(code)
        else:
            ends[side.role] = side._outcome(code)
            found[side.role] = side.meeting if ends[side.role] is Status.SOLVED else None
    meeting = winner(config.meeting, found[X], found[Y])
    empty = np.zeros((0, 3), dtype=np.int64)
    common = dict(nodes_x=sx.generated, nodes_y=sy.generated, expanded_x=sx.expanded,
                  expanded_y=sy.expanded, rounds=rounds, batches=batches, batch_nodes=batch_nodes,
                  stats_x=sx.stats(None, 0.0), stats_y=sy.stats(None, 0.0),
                  guide_x=sx.guide_info(), guide_y=sy.guide_info())
    if meeting is None:
        status = stopped or ends[X] or ends[Y] or Status.NO_PATH
        return BiResult(status=status, reason=f"{status.value} in round {rounds}", path=empty,
                        half_x=empty, half_y=empty, meeting=None, **common)
    win, loser = (sx, sy) if meeting.side == X else (sy, sx)
    own_half = win.half_path(meeting.own)
    if meeting.opposite == loser.root_t:
        other_half = loser.path_to_root(0)[::-1].copy()
    else:
        other_half = loser.half_path(meeting.opposite)
    # the winner's own node and the loser's named node are joined by the meeting arc
    half_x, half_y = (own_half, other_half) if win is sx else (other_half, own_half)
    path = join_halves(half_x, half_y)
    return BiResult(status=Status.SOLVED, reason="", path=path, half_x=half_x, half_y=half_y,
                    meeting=meeting, **common)
