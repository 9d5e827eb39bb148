"""Attacks on a plan through the wire: forged half paths and batches, replays, rogue
searchers, searchers tied up by hostile requests.

Each attack runs against the real processes of the rig while ``ma2k plan --distributed``
plans the reference task; what must hold is that the plan comes back solved and equal,
micro-step for micro-step, to the lockstep plan computed in this process — and, with
``--execute``, that the arm runs that plan and nothing else.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
import wire
from attack_rig import PARK, PREFIX, Rig, goto, seen, watching


class Attacker:
    """Watches plan requests on the bus (any client may subscribe to them) and, for every
    session it sees, runs ``attack(session, request)`` over and over on a thread of its
    own until closed."""

    def __init__(self, rig: Rig, attack: Any, *, prefix: str = PREFIX, period_s: float = 0.002) -> None:
        self.rig, self.attack, self.period_s = rig, attack, period_s
        self.sessions: dict[str, dict[str, Any]] = {}
        self.sent = 0
        self._stop = threading.Event()
        self._requests = wire.Samples(rig.bus, f"{prefix}/session/*/request/X")
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            for _, key, payload, _ in list(self._requests.got):
                req = wire.unpack(payload)
                self.sessions.setdefault(req["session"], req)
            for session, req in list(self.sessions.items()):
                self.sent += self.attack(session, req)
            self._stop.wait(self.period_s)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self._requests.close()


@contextmanager
def attacking(rig: Rig, attack: Any, **kw: Any) -> Iterator[Attacker]:
    a = Attacker(rig, attack, **kw)
    try:
        yield a
    finally:
        a.close()


def forgeries(rig: Rig, keys: wire.Keys, session: str, req: dict[str, Any], kind: str, role: str,
              body: dict[str, Any], prefix: str = PREFIX) -> int:
    """Put ``body`` on the session's ``kind``/``role`` key three ways: without a tag, with
    a random one, and with a real tag under a key of the attacker's own (agreed with the
    parent's public key, which the request shows everyone)."""
    payload = wire.pack(kind, body)
    key = f"{prefix}/session/{session}/{kind}/{role}"
    own = keys.shared(req["parent_key"], session, f"parent-{role}")
    for attachment in (None, os.urandom(wire.TAG_BYTES), wire.tag(own, payload)):
        wire.publish(rig.bus, key, payload, attachment)
    return 3


def assert_the_reference(code: int, out: dict[str, Any], err: str, reference: np.ndarray) -> None:
    assert code == 0 and out.get("status") == "solved", f"exit {code}: {out.get('status')}: {out.get('reason')} {err[-500:]}"
    np.testing.assert_array_equal(np.array(out["micro_steps"]), reference)


def test_forged_half_paths_on_a_running_session_are_dropped_and_the_arm_runs_the_real_plan(
        rig: Rig, plain: str, reference: np.ndarray, in_the_wall: Any) -> None:
    keys = wire.Keys()

    def forge_halves(session: str, req: dict[str, Any]) -> int:
        hx, hy = wire.forged_halves(req["start"], req["goal"], req["step"])
        n = forgeries(rig, keys, session, req, "half", "X", wire.half(session=session, role="X", path=hx,
                                                                        theirs=hy[-1]))
        return n + forgeries(rig, keys, session, req, "half", "Y", wire.half(session=session, role="Y", path=hy,
                                                                               theirs=hx[-1]))
    statuses = wire.Samples(rig.bus, f"{PREFIX}/robot/r-plain/status")
    try:
        with attacking(rig, forge_halves) as attacker:
            code, out, err = rig.plan("--execute", "--robot-id", "r-plain")
        assert len(attacker.sessions) >= 1 and attacker.sent > 0, "the attack never ran"
        assert_the_reference(code, out, err, reference)
        assert out["stats"]["executed"] is True, out["stats"]
        seen = [wire.unpack(p) for _, _, p, _ in statuses.got]
    finally:
        statuses.close()
    runs = {s["session"]: s["total"] for s in seen if s["session"].startswith("exec-")
            and not s["session"].endswith("-start")}
    assert list(runs.values()) == [len(reference)], f"the arm ran {runs}, not the plan's {len(reference)} micro-steps"
    positions = np.array([s["positions"] for s in seen])
    assert not in_the_wall(positions).any(), "the arm went into the wall"
    final = [s for s in seen if s["session"] in runs][-1]
    assert np.abs(np.array(final["positions"]) - reference[-1]).max() <= 3


def test_rogue_searchers_whose_ids_sort_first_are_refused_and_the_plan_retried_on_real_ones(
        rig: Rig, reference: np.ndarray) -> None:
    rogues = [wire.RogueSearcher(rig.bus, sid, PREFIX, "forge") for sid in ("0rogue-a", "0rogue-b")]
    try:
        rig.wait_up(*(f"{PREFIX}/searcher/{r.sid}" for r in rogues))
        code, out, err = rig.plan("--timeout", "20", "--find-timeout", "5")
    finally:
        for r in rogues:
            r.close()
    assert all(r.requests for r in rogues), "the parent did not choose the rogue searchers first"
    assert_the_reference(code, out, err, reference)
    attempts = out["stats"]["attempts"]
    assert "rejected" in attempts[0]["outcome"] or "refused" in attempts[0]["outcome"], attempts
    assert any(r.sid in attempts[0]["outcome"] for r in rogues), attempts
    assert sorted(attempts[-1]["searchers"]) == ["sa", "sb"], (attempts, err)


@pytest.mark.parametrize("behaviour", ["forge", "refuse", "silent"])
def test_one_rogue_searcher_that_sorts_first_does_not_stop_the_plan(rig: Rig, reference: np.ndarray,
                                                                    behaviour: str) -> None:
    # paired with a real searcher, a rogue that forges its half, refuses or never answers
    # must cost a retry, not the plan
    rogue = wire.RogueSearcher(rig.bus, "0rogue", PREFIX, behaviour)
    try:
        rig.wait_up(f"{PREFIX}/searcher/0rogue")
        code, out, err = rig.plan("--timeout", "20", "--find-timeout", "5")
    finally:
        rogue.close()
    assert rogue.requests, "the parent did not choose the rogue searcher"
    assert_the_reference(code, out, err, reference)
    assert sorted(out["stats"]["attempts"][-1]["searchers"]) in (["sa", "sb"], ["in-process"])


def test_a_forged_final_batch_saying_no_path_does_not_end_the_plan(rig: Rig, reference: np.ndarray) -> None:
    keys = wire.Keys()
    before = {sid: rig.searcher_status(sid)["dropped"] for sid in ("sa", "sb")}

    def no_path(session: str, req: dict[str, Any]) -> int:
        n = 0
        for role in ("X", "Y"):
            for seq in range(0, 200, 7):  # whatever batch the receiver waits for
                n += forgeries(rig, keys, session, req, "batch", role,
                               wire.batch(session=session, role=role, seq=seq, status="no_path"))
        return n
    with attacking(rig, no_path, period_s=0.01) as attacker:
        code, out, err = rig.plan()
    assert attacker.sent > 0
    assert_the_reference(code, out, err, reference)
    after = {sid: rig.searcher_status(sid)["dropped"] for sid in ("sa", "sb")}
    # the forgeries reached the searchers (a plan may end before some reach one of them)
    assert sum(after.values()) > sum(before.values()), (before, after)


def test_replayed_batches_terminations_and_half_paths_are_dropped(rig: Rig, reference: np.ndarray) -> None:
    # every authentic sample of the session is put again, tag and all, on its own key and
    # on the other role's: a replay, and a reflection
    replays = 0
    seen: set[bytes] = set()  # this client hears its own replays: each sample is replayed once

    def replay(key: str, payload: bytes, attachment: bytes | None) -> None:
        nonlocal replays
        if payload in seen:
            return
        seen.add(payload)
        other = key[:-1] + ("Y" if key.endswith("X") else "X")
        for k in (key, key, other):
            wire.publish(rig.bus, k, payload, attachment)
        replays += 3
    taps = [wire.Samples(rig.bus, f"{PREFIX}/session/*/{kind}/*", on_sample=replay) for kind in ("batch", "term", "half")]
    try:
        code, out, err = rig.plan()
    finally:
        for t in taps:
            t.close()
    assert replays > 100, replays
    assert_the_reference(code, out, err, reference)


def test_two_hostile_requests_do_not_keep_a_real_plan_from_completing(rig: Rig, reference: np.ndarray) -> None:
    # a request for a peer that does not exist, with the parent's token held by the
    # attacker: the searcher waits for that peer; one such request per searcher
    prefix = "atk-tie"
    ups = [rig.searcher(sid, prefix) for sid in ("ta", "tb")]
    rig.wait_up(*ups)
    keys = wire.Keys()
    held = []
    try:
        plan = rig.plan_async("--find-timeout", "5", prefix=prefix)
        t0 = time.monotonic()
        for sid in ("ta", "tb"):
            session = f"hostile-{sid}"
            held.append(rig.bus.liveliness().declare_token(f"{prefix}/session/{session}/parent"))
            body = wire.request(session=session, role="X", peer="ghost", start=[500, 167, 303], goal=[787, 184, 45],
                                parent_key=keys.public, peer_key=wire.Keys().public, timeout_s=86400.0)
            answer = wire.ask(rig.bus, f"{prefix}/searcher/{sid}/request", wire.pack("request", body))
            assert answer.ok, f"{sid} did not take the hostile request: {answer.replies}"
        out_text, err = plan.communicate(timeout=60)
        elapsed = time.monotonic() - t0
        out = json.loads(out_text) if out_text.strip() else {}
        assert_the_reference(plan.returncode, out, err, reference)
        assert elapsed < 5.0 + 10.0, f"the plan took {elapsed:.1f} s"
    finally:
        for token in held:
            token.undeclare()
        for sid in ("ta", "tb"):
            rig.procs[sid].stop()


def test_plan_execute_never_takes_the_arm_through_the_wall_on_its_way_to_the_start(
        rig: Rig, plain: str, task_ends: Any, reference: np.ndarray, in_the_wall: Any) -> None:
    # the arm left at the goal by some other command; the daemon has no scenario of its
    # own: the approach to the plan's start is the parent's to check (or plan)
    goto(rig, plain, [*task_ends[1][:3], *PARK[3:]])
    with watching(rig, plain) as stream:
        plan = rig.plan_async("--execute", "--robot-id", plain)
        try:  # until the plan's own micro-steps begin (or the plan ends): the approach is done
            stream.wait(lambda got: plan.poll() is not None or any(
                (s := wire.unpack(p))["session"].startswith("exec-") and not s["session"].endswith("-start")
                for _, _, p, _ in got), 60.0)
        finally:
            plan.kill()
            plan.wait()
    positions = np.array([s["positions"] for s in seen(stream)])
    assert not in_the_wall(positions).any(), "the arm went into the wall on its way to the plan's start"
