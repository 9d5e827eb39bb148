"""Mutated and random messages for every key of the system (the fuzz test and the flood
measurements share them). Seeded: the same seed gives the same messages."""

from __future__ import annotations

import random
from collections.abc import Iterator
from typing import Any

import msgpack
import wire
from attack_rig import PREFIX, Rig

#: values a mutation puts in place of a field's
ODD_VALUES: list[Any] = [
    None, True, False, 0, -1, 2**31, 2**63 - 1, -(2**63), 1.5, float("nan"), float("inf"), -0.0, "", "x" * 300,
    "é" * 10, b"", b"\x00" * 25, b"\xff" * 24, [], [0] * 3, [[1, 2, 3]] * 5, {}, {"a": None}, {1: 2},
    [[[[[[[[[[[[[[[[[[[[]]]]]]]]]]]]]]]]]]]], list(range(40)),
]


def seeds(session: str, robot: str, key: bytes) -> dict[str, list[tuple[str, dict[str, Any]]]]:
    """Well-formed messages to mutate, by the key family they are sent on."""
    start, goal = [500, 167, 303], [787, 184, 45]
    hx, hy = wire.forged_halves(start, goal, 7)
    here = list(wire.ROBOT_PARK)
    return {
        "request": [("request", wire.request(session=session, role=r, peer="sb", start=start, goal=goal,
                                             parent_key=key, peer_key=key)) for r in "XY"],
        # commands that leave the arm where it is (the suite's other tests rely on where it
        # is); a motion command's checks are the robot daemon tests' business
        "command": [("robot-cmd", wire.robot_command(robot=robot, command=c, **over)) for c, over in (
            ("status", {}), ("hold", {}), ("resume", {}), ("stop", {}), ("gripper", {"closed": True}),
            ("execute", {"micro_steps": [[999, 999, 999, 999, 999, 999]], "interval_s": 0.02}),
            ("sequence", {"sequence": "MA2K-SEQUENCE 1\nEND\n"}))],
        "session": [("batch", wire.batch(session=session, role="X", seq=1, coords=[start], g=[0.0])),
                    ("term", dict(session=session, role="Y", own=goal, theirs=start, round=3, cost=7.0)),
                    ("half", wire.half(session=session, role="X", path=hx, theirs=hy[-1])),
                    ("result", dict(session=session, status="solved", reason="", micro_steps=wire.int32s([here]),
                                    nodes_x=1, nodes_y=1, wall_time_s=0.1))],
        "status": [("robot-status", dict(robot=robot, state="idle", session="", positions=here, errors=[0] * 6,
                                         powers=[0] * 6, gripper_closed=False, progress=0, total=0, fault="",
                                         dropped=0)),
                   ("announce", wire.announce(searcher="sa", state="idle", session="", key=key))],
    }


def mutants(rng: random.Random, family: list[tuple[str, dict[str, Any]]]) -> Iterator[bytes]:
    """For ever: a random message, a cut or corrupted well-formed one, or one with fields
    dropped, added or given odd values (its kind and version included)."""
    while True:
        kind, body = rng.choice(family)
        r = rng.random()
        if r < 0.1:
            yield rng.randbytes(rng.randrange(0, 80))
            continue
        packed = wire.pack(kind, body)
        if r < 0.2:
            yield packed[:rng.randrange(0, len(packed))]
            continue
        if r < 0.35:
            raw = bytearray(packed)
            for _ in range(rng.randrange(1, 5)):
                raw[rng.randrange(len(raw))] = rng.randrange(256)
            yield bytes(raw)
            continue
        m: dict[Any, Any] = {"v": wire.VERSION, "k": kind, **body}
        for _ in range(rng.randrange(1, 4)):
            op = rng.random()
            name = rng.choice(list(m))
            if op < 0.25:
                del m[name]
            elif op < 0.4:
                m[rng.choice(["extra", "x" * 70, "", "v2", 7])] = rng.choice(ODD_VALUES)
            else:
                m[name] = rng.choice(ODD_VALUES)
            if not m:
                break
        try:
            yield msgpack.packb(m, use_bin_type=True)
        except (OverflowError, ValueError, TypeError):
            yield packed[::-1]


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
