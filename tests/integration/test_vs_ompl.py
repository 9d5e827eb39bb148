"""The OMPL comparison runs and reports comparable numbers (OMPL is in the test extra)."""

from __future__ import annotations

from ma2k_bus.studies.bench import format_vs_ompl, vs_ompl


def test_ours_and_ompl_side_by_side_on_one_wall() -> None:
    rows = vs_ompl(scenarios=("one-wall",), seeds=3, repeats=1)
    planners = [r["planner"] for r in rows]
    assert planners[0].startswith("OMPL") and len(rows) == 6  # OMPL, ours four ways, and with the grid
    for r in rows:
        assert 0.0 <= r["success_rate"] <= 1.0 and 0.0 <= r["valid_exact"] <= 1.0
        if r["success_rate"]:
            assert r["median_time_ms"] > 0 and r["median_route_micro_steps"] > 0
    assert rows[1]["success_rate"] == 1.0            # ours solves one-wall
    assert "without the shortcut" in planners[2]
    assert rows[1]["median_route_micro_steps"] < rows[2]["median_route_micro_steps"]
    assert "polished" in planners[3] and rows[3]["success_rate"] == 1.0
    assert rows[3]["median_route_micro_steps"] <= rows[1]["median_route_micro_steps"]  # never dearer
    assert "straight" in planners[1] and "--distance grid" in planners[5] and rows[5]["success_rate"] == 1.0
    table = format_vs_ompl(rows)
    assert "time/OMPL" in table and "ours, sequential" in table


def test_ompl_gets_the_whole_arm_state_check_on_a_whole_arm_scenario() -> None:
    """OMPL's states are judged by the search's whole-arm model: every state of its route
    passes it, and so does every state of ours."""
    import numpy as np
    from ma2k_bus.planner import prepare
    from ma2k_bus.world.scenario import load_scenario
    rows = vs_ompl(scenarios=("bin-over-wall",), seeds=2, repeats=1)
    assert rows[0]["planner"].startswith("OMPL") and rows[0]["success_rate"] > 0
    assert rows[0]["valid_exact"] == rows[0]["success_rate"]   # its routes pass our exact whole-arm check
    assert all(r["success_rate"] == 1.0 for r in rows[1:])
    task = prepare(load_scenario("bin-over-wall"))
    assert type(task.states).__name__ == "WholeArmModel"
    assert task.states.free(np.array([task.start_units[:3]], float))[0]
