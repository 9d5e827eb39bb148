"""A bounded fuzz test: more than 10,000 mutated and random messages at every process's
keys — the searchers' and the robot daemons' queryables, a running plan's session keys,
the status streams — in a few seconds. After it: every query was answered, no process
died, and a plan's micro-steps are the ones before it (and during it)."""

from __future__ import annotations

import random
import time
from typing import Any

import numpy as np
import wire
from conftest import PREFIX, Rig, wait_for
from fuzz import mutants, seeds

MESSAGES = 10_500
WAVE = 250  # queries in flight at once


def flood(rig: Rig, session: str, n: int, *, seed: int = 12) -> tuple[list[wire.Answer], int]:
    """``n`` fuzzed messages at every process's keys; the queries' answers and the number
    of samples put."""
    rng = random.Random(seed)
    key = wire.Keys().public
    fams = {name: mutants(rng, family) for name, family in seeds(session, "r-plain", key).items()}
    queryables = [(f"{PREFIX}/searcher/{sid}/request", "request") for sid in ("sa", "sb")] + \
                 [(f"{PREFIX}/searcher/{sid}/status", "status") for sid in ("sa", "sb")] + \
                 [(f"{PREFIX}/robot/{rid}/command", "command") for rid in ("r-plain", "r-wall")]
    streams = [(f"{PREFIX}/session/{session}/{kind}/{role}", "session")
               for kind in ("batch", "term", "half", "request") for role in "XY"] + \
              [(f"{PREFIX}/session/{session}/result", "session")] + \
              [(f"{PREFIX}/robot/{rid}/status", "status") for rid in ("r-plain", "r-wall")]
    answers: list[wire.Answer] = []
    pending: list[Any] = []
    puts = 0
    for i in range(n):
        if i % 2 == 0:
            key_expr, family = rng.choice(queryables)
            pending.append(rig.bus.get(key_expr, payload=next(fams[family]), timeout=30.0))
            if len(pending) >= WAVE:
                answers += [wire._replies(h) for h in pending]
                pending = []
        else:
            key_expr, family = rng.choice(streams)
            rig.bus.put(key_expr, next(fams[family]))
            puts += 1
    answers += [wire._replies(h) for h in pending]
    return answers, puts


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
    import json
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
