"""Golden results of the planner: every shipped scenario, the sequential search with
heuristics A/B/C and the in-process lockstep bidirectional search with the parallel
heuristics A/B/C, compared field by field with ``tests/data/search_goldens.json``.

The file was recorded before the search moved to compiled code; a difference here is a
change of the search's answers and must be explained where the goldens are updated.
Regenerate with ``python tests/integration/test_search_goldens.py --write`` (a commit of its
own that says why).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

from ma2k_bus.planner import BI_HEURISTICS, HEURISTICS, PlanOptions, plan, plan_bidirectional
from ma2k_bus.world.scenario import SHIPPED, load_scenario

GOLDENS = Path(__file__).resolve().parents[1] / "data" / "search_goldens.json"
# the original cases with the straight distance (the original thesis's heuristic, as they
# were recorded), and the same searches guided by the grid ("-grid", the distance a
# scenario file gets unless it says otherwise)
CASES = [(name, mode, label) for name in SHIPPED
         for mode in ("sequential", "lockstep", "sequential-grid", "lockstep-grid")
         for label in ("A", "B", "C")]


def compute(name: str, mode: str, label: str) -> dict[str, Any]:
    """The fields of one case that the goldens fix."""
    sc = load_scenario(name)
    distance = "grid" if mode.endswith("-grid") else "straight"
    if mode.startswith("sequential"):
        k1, k2 = HEURISTICS[label]
        r = plan(sc, options=PlanOptions(k1=k1, k2=k2, distance=distance))
        s = r.stats
        counts = {"nodes_generated": s.nodes_generated, "nodes_expanded": s.nodes_expanded,
                  "nodes_stored": s.nodes_stored, "repeats": s.repeats, "redirects": s.redirects,
                  "revised_descendants": s.revised_descendants}
    else:
        k3, k4 = BI_HEURISTICS[label]
        # the original thesis's termination and schedule, its joined path as the trees made it
        r = plan_bidirectional(sc, options=PlanOptions(k1=1.0, k2=100.0, polish=False, distance=distance),
                               k3=k3, k4=k4, k5=4,
                               meeting="first", lag=1)
        e = r.extra
        counts = {"nodes_x": e.get("nodes_x"), "nodes_y": e.get("nodes_y"),
                  "nodes_expanded": r.stats.nodes_expanded, "rounds": e.get("rounds"),
                  "messages": e.get("messages"), "batch_nodes": e.get("batch_nodes"),
                  "meeting_side": e.get("meeting_side")}
    return {"status": r.status.value, **counts, "path_length": r.stats.path_length,
            "path": r.path.tolist(), "micro_steps": r.micro_steps.tolist()}


def _key(name: str, mode: str, label: str) -> str:
    return f"{name}/{mode}/{label}"


@pytest.fixture(scope="module")
def goldens() -> dict[str, Any]:
    return json.loads(GOLDENS.read_text())


@pytest.mark.parametrize("name,mode,label", CASES, ids=[_key(*c) for c in CASES])
def test_plan_reproduces_its_golden(goldens: dict[str, Any], name: str, mode: str, label: str) -> None:
    want = goldens[_key(name, mode, label)]
    got = compute(name, mode, label)
    if want["status"] != "solved":  # a limit reached (shelf-bays with A): the counters are its golden
        assert want["status"] == "node_limit" and got == want
        return
    diffs = {k: (want[k], got.get(k)) for k in want if k not in ("path", "micro_steps") and want[k] != got.get(k)}
    assert not diffs, diffs
    assert got["path"] == want["path"]
    assert got["micro_steps"] == want["micro_steps"]


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/integration/test_search_goldens.py --write")
    out = {_key(*c): compute(*c) for c in CASES}
    GOLDENS.write_text(json.dumps(out, indent=None, separators=(",", ":")) + "\n")
    print(f"wrote {len(out)} cases to {GOLDENS}")
