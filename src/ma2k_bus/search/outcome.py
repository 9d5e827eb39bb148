"""What a search returns: a status value and its statistics."""

from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray


class Status(enum.Enum):
    """How a search ended. Only SOLVED carries a path."""

    SOLVED = "solved"
    NO_PATH = "no_path"            # OPEN exhausted: no free path on this graph
    NODE_LIMIT = "node_limit"      # nodes generated reached the limit
    TIME_LIMIT = "time_limit"      # the deadline passed
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"
    ABORTED = "aborted"            # the stop condition asked to stop
    REJECTED = "rejected"          # a path failed the planner's own final check (never run)


def branching_factor(nodes: int, length: int) -> float | None:
    """The effective branching factor B solving B + B² + … + B^L = T (the original thesis's measure).

    None when it is undefined (L = 0 or T = 0). Solved by bisection to 1e-12.
    """
    if length <= 0 or nodes <= 0:
        return None
    if nodes <= length:  # B ≤ 1: the sum is ≤ L; solve on (0, 1]
        lo, hi = 0.0, 1.0
    else:
        lo, hi = 1.0, max(2.0, float(nodes))

    def total(b: float) -> float:
        if abs(b - 1.0) < 1e-15:
            return float(length)
        # b (b^L - 1) / (b - 1), computed in logs to avoid overflow for large b
        log_sum = math.log(b) + length * math.log(b) if b > 1 else 0.0
        if b > 1 and log_sum > 700:
            return math.inf
        return b * (b ** length - 1.0) / (b - 1.0)

    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if total(mid) < nodes:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return 0.5 * (lo + hi)


@dataclass(frozen=True, kw_only=True)
class SearchStats:
    """Counters of one search. ``nodes_generated`` is the original thesis's T: successors that met the
    rules' precondition (in range, collision-free state and motion), repeats included."""

    nodes_generated: int
    nodes_expanded: int
    nodes_stored: int
    repeats: int
    redirects: int
    revised_descendants: int
    path_length: int           # L: arcs from the root to the final node
    cost: float                # g of the final node = step × L
    wall_time_s: float

    @property
    def penetration(self) -> float | None:
        """P = L / T."""
        return self.path_length / self.nodes_generated if self.nodes_generated else None

    @property
    def branching_factor(self) -> float | None:
        return branching_factor(self.nodes_generated, self.path_length)

    @property
    def nodes_per_second(self) -> float | None:
        return self.nodes_generated / self.wall_time_s if self.wall_time_s > 0 else None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["penetration"] = self.penetration
        d["branching_factor"] = self.branching_factor
        d["nodes_per_second"] = self.nodes_per_second
        return d


@dataclass(frozen=True, kw_only=True)
class SearchResult:
    """Outcome of one search. ``path`` is (L + 1, 3) integer reference units from the root
    to the final node (empty unless SOLVED); ``reason`` says in words why it ended."""

    status: Status
    path: NDArray[np.int64]
    stats: SearchStats
    reason: str = ""
    guide: dict[str, Any] | None = None  # the guide grid's spacing, clearances, sees_target (distance "grid")

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED


def parallelisation_factors(nodes_x: int, nodes_y: int, length_x: int,
                            length_y: int) -> tuple[float | None, float | None]:
    """The two parallelisation factors of a bidirectional run (after the original thesis, whose
    formulas were lost; the definitions are this project's, docs/DISTRIBUTED.md).

    - computational: ``(nodes_x + nodes_y) / (2 · max(nodes_x, nodes_y))`` — the two
      processes' parallel efficiency: 1 when each side did half the work, ½ when one side
      did it all (the run takes as long as its busier side);
    - longitudinal: ``2 · min(L_x, L_y) / (L_x + L_y)`` with L the arcs each side
      contributed to the path: 1 when each built half of it, 0 when one built it all.

    None where undefined (no nodes, no path).
    """
    computational = ((nodes_x + nodes_y) / (2.0 * max(nodes_x, nodes_y))
                     if max(nodes_x, nodes_y) > 0 else None)
    total = length_x + length_y
    longitudinal = 2.0 * min(length_x, length_y) / total if total > 0 else None
    return computational, longitudinal
