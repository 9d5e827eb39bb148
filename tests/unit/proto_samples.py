"""One sample of every message kind, the same ones the golden files pin."""

from __future__ import annotations

import math

import numpy as np

from ma2k_bus.proto import (Announce, Box, Error, HalfPath, NodeBatch, PlanRequest, PlanResult, RobotCommand,
                            RobotStatus, Termination)


def samples() -> dict[str, object]:
    return {
        "request": PlanRequest(
            session="s-0001", role="X", peer="searcher-b", start=(500, 167, 303), goal=(787, 184, 45),
            step=7, k1=1.0, k2=100.0, k3=1.0, k4=100.0, k5=4, repeat_tolerance=6, mode="lockstep",
            max_nodes=1_000_000, timeout_s=60.0, floor_clearance=50.0,
            boxes=(Box(name="wall", lo=(200.0, -math.inf, -math.inf), hi=(300.0, math.inf, 400.0)),),
            arm=""),
        "batch": NodeBatch(session="s-0001", role="Y", seq=3, expansions=16,
                           coords=np.array([[787, 184, 45], [780, 186, 49]]), g=[0.0, 7.0],
                           frontier_lo=(780, 184, 45), frontier_hi=(787, 186, 49)),
        "batch-empty": NodeBatch(session="s-0001", role="X", seq=0, expansions=0,
                                 coords=np.zeros((0, 3), dtype=np.int32), g=[],
                                 frontier_lo=(0, 0, 0), frontier_hi=(0, 0, 0), status="solved"),
        "term": Termination(session="s-0001", role="X", own=(640, 350, 230), theirs=(643, 352, 229),
                            round=41, cost=560.0),
        "half": HalfPath(session="s-0001", role="X", status="solved", reason="",
                         path=np.array([[500, 167, 303], [507, 167, 297]]),
                         meeting_own=(507, 167, 297), meeting_theirs=(510, 168, 295),
                         meeting_side="X", nodes_generated=12, nodes_expanded=2, rounds=1,
                         batches_sent=1, bytes_sent=139, wall_time_s=0.25),
        "result": PlanResult(session="s-0001", status="solved", reason="",
                             micro_steps=np.array([[500, 167, 303, 295, 250, 500],
                                                   [507, 167, 297, 296, 252, 505]]),
                             nodes_x=12, nodes_y=10, wall_time_s=0.5),
        "robot-cmd": RobotCommand(robot="ma2000", command="execute", session="s-0001",
                                  micro_steps=np.array([[500, 167, 303, 295, 250, 500]]), interval_s=0.06,
                                  closed=False, commander="ma2k/robot/ma2000/commander/abc", sequence=""),
        "robot-status": RobotStatus(robot="ma2000", state="moving", session="s-0001",
                                    positions=(500, 167, 303, 295, 250, 500), errors=(0, 1, -1, 0, 0, 0),
                                    powers=(0, 12, -9, 0, 0, 0), gripper_closed=False, progress=3, total=91,
                                    fault=""),
        "error": Error(session="s-0001", code="bad-request", message="k5 must be an integer 1..100",
                       parameter="k5"),
        "announce": Announce(searcher="searcher-a", state="idle", session="", plans_served=2, dropped=0),
    }


def samples_v2() -> dict[str, object]:
    """The samples with the fields version 2 added set (tests/data/proto_v2_golden.json)."""
    from dataclasses import replace
    out = samples()
    out["request"] = replace(out["request"], parent_key=bytes(range(32)), peer_key=bytes(range(32, 64)))
    out["half"] = replace(out["half"], nodes_stored=9, repeats=4, redirects=1, revised_descendants=2)
    out["robot-cmd-jog"] = RobotCommand(robot="ma2000", command="jog", increments=(5, -5, 0, 0, 0, 10),
                                        commander="ma2k/robot/ma2000/commander/abc")
    out["robot-status"] = replace(out["robot-status"], dropped=3)
    out["announce"] = replace(out["announce"], key=bytes(range(64, 96)))
    return out


def samples_v3() -> dict[str, object]:
    """The samples with the fields version 3 added set (tests/data/proto_v3_golden.json)."""
    from dataclasses import replace
    out = samples_v2()
    out["request"] = replace(out["request"], collision="whole-arm", padding_mm=32.5,
                             meeting="best", meeting_rounds=33, lag=2)
    out["batch"] = replace(out["batch"], met=2)
    out["half"] = replace(out["half"], search_s=0.125, send_s=0.0625, wait_s=0.03125)
    return out


def samples_v4() -> dict[str, object]:
    """The samples with the fields version 4 added set (tests/data/proto_v4_golden.json)."""
    from dataclasses import replace
    out = samples_v3()
    out["batch"] = replace(out["batch"], counts=(0, 2))  # two rounds: none in the first
    return out


def samples_v5() -> dict[str, object]:
    """The samples with the fields version 5 added set (tests/data/proto_v5_golden.json)."""
    from dataclasses import replace
    out = samples_v4()
    out["request"] = replace(out["request"], distance="grid", guide_spacing=40)
    return out
