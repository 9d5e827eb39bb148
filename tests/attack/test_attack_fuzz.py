"""A bounded fuzz test: more than 10,000 mutated and random messages at every process's
keys — the searchers' and the robot daemons' queryables, a running plan's session keys,
the status streams — in a few seconds. After it: every query was answered, no process
died, and a plan's micro-steps are the ones before it (and during it)."""

from __future__ import annotations

import json
import time

import numpy as np
import wire
from attack_rig import PREFIX, Rig, wait_for
from fuzz import flood

MESSAGES = 10_500


def test_a_fuzz_of_ten_thousand_messages_changes_no_plan_and_kills_no_process(rig: Rig,
                                                                             reference: np.ndarray) -> None:
    code, before, err = rig.plan()
    assert code == 0, err
    requests = wire.Samples(rig.bus, f"{PREFIX}/session/*/request/X")
    try:
        during = rig.plan_async()
        assert requests.wait(lambda got: bool(got), 30.0), "the plan under fuzz never sent its request"
        session = wire.unpack(requests.got[0][2])["session"]
        t0 = time.monotonic()
        answers, puts = flood(rig, session, MESSAGES)
        took = time.monotonic() - t0
        out, err = during.communicate(timeout=120)
    finally:
        requests.close()
    unanswered = sum(not a.answered for a in answers)
    assert unanswered == 0, f"{unanswered} of {len(answers)} queries got no answer"
    assert len(answers) + puts >= 10_000
    dead = [name for name, p in [("router", rig.router), *rig.procs.items()] if not p.alive()
            and name in ("router", "sa", "sb", "r-plain", "r-wall")]
    assert not dead, f"died: {dead}"
    assert during.returncode == 0, err[-500:]
    for rid in ("r-plain", "r-wall"):  # whatever the fuzz set moving
        rig.robot(rid, "stop")
    for sid in ("sa", "sb"):  # a fuzzed request may have been well formed: it ends without its parent
        wait_for(lambda: rig.searcher_status(sid)["state"] == "idle", 20.0, f"{sid} idle again", poll=0.1)
    code, after, err = rig.plan()
    assert code == 0, err
    for got in (before, json.loads(out), after):
        np.testing.assert_array_equal(np.array(got["micro_steps"]), reference)
    print(f"fuzz: {len(answers)} queries and {puts} samples in {took:.2f} s")
