"""The pure search core: numpy and the standard library only, no I/O, no bus."""

from ma2k_bus.search.astar import RepeatIndex, SearchConfig, Tree, arc_points, deadline, search
from ma2k_bus.search.outcome import SearchResult, SearchStats, Status, branching_factor

__all__ = ["RepeatIndex", "SearchConfig", "SearchResult", "SearchStats", "Status", "Tree", "arc_points",
           "branching_factor", "deadline", "search"]
