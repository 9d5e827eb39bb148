"""The attack suite's figures, measured on the rig's real processes (not asserted: the
tests assert what must hold; this says how well it holds).

    .venv/bin/python tests/attack/measure.py [--json]

- hold under a flood: 0, 200 and 1,000 status queries sent, then a hold, during a motion;
  from the hold's sending to its answer, and how far the arm moved after the answer; the
  hold sent as the project's client sends it (the hold key, real-time priority) and, for
  comparison, on the command key behind the queries (the daemon still sorts it first there,
  but the queries ahead of it on the link are delivered first);
- resident memory of every process before and after floods of 10,500 fuzzed messages
  (after a plan, so that lazy imports and caches are warm), and again a few seconds later;
- what the fuzz cost: the queries refused and accepted, the drops counted, the log written;
- executed clearance: the reference plan run on the simulated arm, how close the plan and
  the arm itself come to the wall (the servo's tracking error against the plan's margin);
- fault recovery: a searcher killed mid-plan (from the kill to the plan's answer), the
  router restarted mid-plan (from its return to the plan's answer), a robot daemon killed
  mid-execution (from the kill to the plan's exit).

Timings depend on what else the machine runs.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402
import wire  # noqa: E402
import zenoh  # noqa: E402
from attack_rig import PARK, PREFIX, Proc, Rig, along_waist, settle, wait_for  # noqa: E402
from fuzz import flood  # noqa: E402

PROCESSES = ("router", "sa", "sb", "r-plain", "r-wall")


def proc(rig: Rig, name: str) -> Proc:
    return rig.router if name == "router" else rig.procs[name]


def hold_under_flood(rig: Rig, tries: int = 5, queries: int = 1000, on: str = "hold") -> dict[str, Any]:
    rid, key = "r-plain", f"{PREFIX}/robot/r-plain/command"
    hold_key = f"{PREFIX}/robot/r-plain/{on}"
    urgent = {"priority": zenoh.Priority.REAL_TIME, "express": True} if on == "hold" else {}
    status = wire.pack("robot-cmd", wire.robot_command(robot=rid, command="status"))
    hold = wire.pack("robot-cmd", wire.robot_command(robot=rid, command="hold"))
    answered, moved = [], []
    for _ in range(tries):
        rig.robot(rid, "stop")
        rig.robot(rid, "move", micro_steps=[list(PARK)])
        settle(rig, rid)
        assert rig.robot(rid, "execute", micro_steps=along_waist(PARK, 40)).ok
        wait_for(lambda: rig.robot_status(rid)["progress"] >= 3, 5.0, "moving")
        pending = [rig.bus.get(key, payload=status, timeout=30.0) for _ in range(queries)]
        t0 = time.perf_counter()
        reply = wire._replies(rig.bus.get(hold_key, payload=hold, timeout=30.0, **urgent))
        answered.append((time.perf_counter() - t0) * 1000)
        for h in pending:
            wire._replies(h)
        time.sleep(0.3)
        later = rig.robot_status(rid)["positions"]
        moved.append(max(abs(a - b) for a, b in zip(later, reply.body["positions"])))
    rig.robot(rid, "stop")
    return {"hold_key": on, "queries_before_hold": queries, "tries": tries,
            "hold_answered_ms_median": round(statistics.median(answered), 1),
            "hold_answered_ms_max": round(max(answered), 1), "arm_moved_after_hold_units_max": max(moved)}


def memory_under_flood(rig: Rig, floods: int = 3, settle_s: float = 5.0) -> dict[str, Any]:
    code, _, err = rig.plan()
    assert code == 0, err
    before = {n: proc(rig, n).rss_kib() for n in PROCESSES}
    logs = {n: proc(rig, n).log_bytes() for n in PROCESSES}
    dropped = {sid: rig.searcher_status(sid)["dropped"] for sid in ("sa", "sb")} | \
              {rid: rig.robot_status(rid)["dropped"] for rid in ("r-plain", "r-wall")}
    rows = []
    sent = answered = accepted = 0
    for k in range(floods):
        t0 = time.monotonic()
        answers, puts = flood(rig, f"flood{k}", 10_500, seed=100 + k)
        took = time.monotonic() - t0
        sent += len(answers) + puts
        answered += sum(a.answered for a in answers)
        accepted += sum(a.ok for a in answers)
        for rid in ("r-plain", "r-wall"):
            rig.robot(rid, "stop")
        right_after = {n: proc(rig, n).rss_kib() for n in PROCESSES}
        time.sleep(settle_s)
        later = {n: proc(rig, n).rss_kib() for n in PROCESSES}
        rows.append({"flood": k + 1, "seconds": round(took, 2), "rss_mib_right_after": _mib(right_after),
                     f"rss_mib_{settle_s:g}s_later": _mib(later)})
    dropped_after = {sid: rig.searcher_status(sid)["dropped"] for sid in ("sa", "sb")} | \
                    {rid: rig.robot_status(rid)["dropped"] for rid in ("r-plain", "r-wall")}
    return {"rss_mib_before": _mib(before), "floods": rows, "messages": sent, "queries_answered": answered,
            "queries_accepted": accepted,
            "drops_counted": {n: dropped_after[n] - dropped[n] for n in dropped},
            "log_bytes_written": {n: proc(rig, n).log_bytes() - logs[n] for n in PROCESSES}}


def _mib(kib: dict[str, int]) -> dict[str, float]:
    return {n: round(v / 1024, 1) for n, v in kib.items()}


def searcher_lost(rig: Rig) -> dict[str, Any]:
    """Kill one of a pair mid-plan with a third searcher idle: from the kill to the answer."""
    rig.wait_up(rig.searcher("sc"))
    plan = subprocess.Popen(rig.plan_args("--heuristic", "A", "--k5", "1", scenario="three-obstacles"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    victim = wait_for(lambda: next((s for s in ("sa", "sb", "sc") if rig.searcher_status(s)["state"] == "busy"),
                                   None), 30.0, "a busy searcher")
    os.kill(rig.procs[victim].pid, signal.SIGKILL)
    t0 = time.monotonic()
    out, err = plan.communicate(timeout=120)
    took = time.monotonic() - t0
    result = json.loads(out) if out.strip() else {}
    del rig.procs[victim]
    rig.wait_up(rig.searcher(victim))
    return {"killed": victim, "status": result.get("status"), "seconds_from_kill_to_answer": round(took, 2),
            "attempts": result.get("stats", {}).get("attempts")}


def router_restart(rig: Rig) -> dict[str, Any]:
    """Kill the router mid-plan, start it again on the same endpoint: from its return to
    the plan's answer."""
    plan = subprocess.Popen(rig.plan_args("--heuristic", "A", "--k5", "1", "--timeout", "60",
                                          scenario="three-obstacles"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: rig.searcher_status("sa")["state"] == "busy", 30.0, "the plan to start")
    rig.router.popen.kill()
    rig.router.popen.wait()
    time.sleep(1.0)  # the outage
    rig.router = Proc("router", ["router", "--listen", rig.endpoint], rig.logs)
    back = time.monotonic()
    out, err = plan.communicate(timeout=120)
    took = time.monotonic() - back
    result = json.loads(out) if out.strip() else {}
    return {"outage_s": 1.0, "status": result.get("status"), "seconds_from_return_to_answer": round(took, 2),
            "notes": [line for line in err.splitlines() if "router" in line][:3]}


def robot_lost(rig: Rig) -> dict[str, Any]:
    rig.wait_up(rig.robotd("r-kill"))
    statuses = wire.Samples(rig.bus, f"{PREFIX}/robot/r-kill/status")
    plan = subprocess.Popen(rig.plan_args("--execute", "--robot-id", "r-kill"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        statuses.wait(lambda got: any((s := wire.unpack(p))["state"] == "moving" and s["session"].startswith("exec-")
                                      and not s["session"].endswith("-start") for _, _, p, _ in got), 60.0)
        os.kill(rig.procs["r-kill"].pid, signal.SIGKILL)
        t0 = time.monotonic()
        _, err = plan.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        statuses.close()
    return {"exit": plan.returncode, "seconds_from_kill_to_exit": round(took, 2),
            "message": err.strip().splitlines()[-1][:200] if err.strip() else ""}


def executed_clearance(rig: Rig, runs: int = 3) -> dict[str, Any]:
    """The reference plan executed from the park pose: how close its micro-steps and the
    arm itself (the daemon's status stream) come to the wall, by the project's model."""
    from ma2k_bus.planner import prepare
    from ma2k_bus.world import load_scenario
    states = prepare(load_scenario("one-wall")).states
    rows = []
    for _ in range(runs):
        rig.robot("r-plain", "stop")
        rig.robot("r-plain", "park")
        settle(rig, "r-plain")
        stream = wire.Samples(rig.bus, f"{PREFIX}/robot/r-plain/status")
        code, out, err = rig.plan("--execute", "--robot-id", "r-plain")
        stream.close()
        assert code == 0, err
        arm = np.array([wire.unpack(p)["positions"][:3] for _, _, p, _ in stream.got], dtype=np.float64)
        mm = states.clearance_mm(arm)
        inside = arm[mm < 0]
        rows.append({"plan_min_clearance_mm": round(float(states.clearance_mm(
            np.array(out["micro_steps"], dtype=np.float64)[:, :3]).min()), 2),
            "arm_samples": len(arm), "arm_samples_inside": int((mm < 0).sum()),
            "arm_inside_at": inside[:2].astype(int).tolist(),
            "wrist_centre_mm": states.wrist_centres(inside[:2]).round(1).tolist()})
    return {"runs": rows}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--only", choices=("hold",), help="measure the hold under a flood alone")
    args = ap.parse_args()
    rig = Rig(Path(tempfile.mkdtemp(prefix="attack-measure-")))
    try:
        rig.wait_up(rig.searcher("sa"), rig.searcher("sb"), rig.robotd("r-plain"),
                    rig.robotd("r-wall", "--scenario", "one-wall"))
        figures: dict[str, Any] = {"hold_under_flood": [hold_under_flood(rig, queries=n, on=on)
                                                        for on in ("hold", "command") for n in (0, 200, 1000)]}
        if args.only is None:
            figures |= {"memory_under_flood": memory_under_flood(rig),
                        "robot_lost": robot_lost(rig), "searcher_lost": searcher_lost(rig),
                        "router_restart": router_restart(rig), "executed_clearance": executed_clearance(rig)}
    finally:
        rig.close()
    print(json.dumps(figures, indent=None if args.json else 1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
