"""Polishing a joined path: short searches between its vertices (beyond the original thesis).

Two trees that meet far from the straight line leave a joined path that goes round an
obstacle the long way; the shortcut (:mod:`ma2k_bus.search.shortcut`) straightens a path
inside its corridor but cannot take it to the other side of an obstacle. :func:`polish`
does that locally: between two vertices of the route it runs the sequential search
(:func:`~ma2k_bus.search.astar.search`, the task's own heuristic weights and collision
model) with a small node budget, shortcuts what it finds, and splices it in where it costs
fewer micro-steps than the part of the route it replaces.

**Order.** Pairs of vertices are tried widest first (the first pair is the route's two
ends), and among pairs of one width from the start onwards; after a splice the route is
shortcut again and the order starts over on the new route. Everything here is a function
of the route and the task, with no clock and no random draw, so the same joined path is
polished into the same route in every process (the distributed plan still equals the
in-process one).

**Budget.** Each search may generate at most ``window_nodes`` nodes, the polish as a whole
``total_nodes`` (a search started near the end of the total gets what is left); a search
that runs out is a pair left as it was. So the polish costs at most ``total_nodes`` nodes
of search plus the shortcut passes, however long the route.

**Asked again.** After a splice the order starts over, and the pairs of vertices the splice
left in place are asked again: a search between the same two vertices with a budget it
has already been run with (or, having found its path, with a budget that path fits in)
is not run again; its answer, and its count of nodes, are the ones it gave (the same
search gives the same answer, so the polish's result and its statistics are as if it
had been run).

**Safety.** A splice is made of arcs the search certified and the shortcut checked; the
planner checks the plan's micro-steps whole afterwards, as it does every plan.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.search.astar import SearchConfig, SearchModel, search
from ma2k_bus.search.shortcut import ArcChecker, path_cost, shortcut

#: nodes one search between two vertices may generate, and the whole polish
WINDOW_NODES = 1000
TOTAL_NODES = 10000


@dataclass(frozen=True)
class PolishStats:
    searches: int            # searches run between two vertices
    nodes: int               # nodes they generated, in all
    splices: int             # how many replaced part of the route
    cost_before: int         # the route's micro-steps before, and after
    cost_after: int


def polish(route: ArrayLike, *, config: SearchConfig, model: SearchModel, motions: ArcChecker,
           window_nodes: int = WINDOW_NODES, total_nodes: int = TOTAL_NODES
           ) -> tuple[NDArray[np.int64], PolishStats]:
    """A route (k, 3) from ``route[0]`` to ``route[-1]`` costing no more micro-steps than
    ``route`` (whose arcs must be free), and what the polish did. See the module doc."""
    best = np.asarray(route, dtype=np.int64).reshape(-1, 3)
    step = config.step
    before = cost = path_cost(best, step)
    searches = nodes = splices = 0
    # (from, to) -> (budget, nodes generated, the shortcut path or None): see "Asked again"
    asked: dict[tuple[tuple[int, ...], tuple[int, ...]], tuple[int, int, NDArray[np.int64] | None]] = {}
    while nodes < total_nodes:
        spliced = False
        n = len(best)
        for span in range(n - 1, 1, -1):
            for i in range(n - span):
                left = total_nodes - nodes
                if left <= 0:
                    break
                j = i + span
                budget = min(window_nodes, left)
                pair = (tuple(best[i].tolist()), tuple(best[j].tolist()))
                known = asked.get(pair)
                if known is not None and (known[0] == budget or (known[2] is not None and known[1] <= budget)):
                    used, sub = known[1], known[2]
                else:
                    found = search(best[i], best[j], config=replace(config, max_nodes=budget, distance="straight"),
                                   model=model)
                    used, sub = found.stats.nodes_generated, None
                    if found.solved:
                        sub = found.path
                        if not np.array_equal(sub[-1], best[j]):  # the search ends near its goal
                            sub = np.vstack([sub, best[j][None]])
                        sub = shortcut(sub, step=step, motions=motions)
                    asked[pair] = (budget, used, sub)
                searches += 1
                nodes += used
                if sub is None:
                    continue
                if path_cost(sub, step) >= path_cost(best[i:j + 1], step):
                    continue
                joined = shortcut(np.vstack([best[:i], sub, best[j + 1:]]), step=step, motions=motions)
                joined_cost = path_cost(joined, step)
                if joined_cost < cost:
                    best, cost, spliced = joined, joined_cost, True
                    splices += 1
                    break
            if spliced or nodes >= total_nodes:
                break
        if not spliced:
            break
    return best, PolishStats(searches=searches, nodes=nodes, splices=splices, cost_before=before, cost_after=cost)
