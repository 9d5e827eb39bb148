"""The search core: the graph search of the original thesis, compiled (numba) on its hot
path; no I/O, no bus. numba is imported when a search first runs."""

from ma2k_bus.search.astar import RepeatIndex, SearchConfig, SearchModel, Tree, arc_points, deadline, search
from ma2k_bus.search.outcome import SearchResult, SearchStats, Status, branching_factor

__all__ = ["RepeatIndex", "SearchConfig", "SearchModel", "SearchResult", "SearchStats", "Status", "Tree",
           "arc_points", "branching_factor", "deadline", "search"]
