"""Attacks on the robot daemon through its command key: every motion checked whatever
command brought it, commands that cannot run refused, hold first, a lost commander
survived, the daemon's own loss noticed.

``r-plain`` has no scenario (only the daemon's ranges, increment, speed, start-distance
and duration checks apply); ``r-wall`` re-checks motions against the reference task's
wall. Motions run in real time on the simulated controller; what a test watches is the
daemon's status stream and the answers to its commands.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest
import wire
from attack_rig import PARK, PREFIX, Rig, along_waist, goto, seen, settle, status, wait_for, watching


def sequence_text(*steps: tuple[Sequence[int], Sequence[Sequence[int]] | None, int, int]) -> str:
    """A sequence file (format version 1): each step is (joints, micro-steps or None, RATE,
    JUMP), MODE 2, no waits or I/O."""
    lines = ["MA2K-SEQUENCE 1"]
    for n, (joints, micro, rate, jump) in enumerate(steps):
        head = (f"STEP {n} RATE {rate} MODE 2 INPUT 0 OUTPUT 0 WAIT 0 JUMP {jump} "
                f"JOINTS {' '.join(map(str, joints))} GRIPPER 0")
        if micro:
            lines.append(f"{head} MICROSTEPS {len(micro)}")
            lines += [f"M {' '.join(map(str, m))}" for m in micro]
        else:
            lines.append(head)
    lines.append("END")
    return "\n".join(lines) + "\n"


# --- every motion checked ----------------------------------------------------------------

def test_a_move_through_the_wall_is_refused_by_a_daemon_with_the_scenario(rig: Rig, walled: str,
                                                                           task_ends: Any) -> None:
    start, goal = task_ends
    with watching(rig, walled) as stream:
        answer = rig.robot(walled, "move", micro_steps=[goal])
        assert not answer.ok, "a move through the wall was accepted"
        assert answer.body["k"] == "error"
        stream.wait(lambda got: len(got) >= 3, 2.0)  # the arm, a moment later
    for s in seen(stream):
        assert max(abs(p - t) for p, t in zip(s["positions"], start)) <= 3, s


@pytest.mark.parametrize("how", ["point-to-point", "continuous-path"])
def test_a_sequence_through_the_wall_never_takes_the_arm_into_it(rig: Rig, walled: str, task_ends: Any,
                                                                 in_the_wall: Any, how: str) -> None:
    start, goal = task_ends
    if how == "point-to-point":
        text = sequence_text((start, None, 7, 0), (goal, None, 7, 0))
    else:
        line = [list(p) + start[3:] for p in wire.straight_line(start[:3], goal[:3], 7)]
        text = sequence_text((start, None, 7, 0), (line[-1], line, 7, 0))
    with watching(rig, walled) as stream:
        answer = rig.robot(walled, "sequence", sequence=text)
        end = settle(rig, walled)
    # refused at once, or stopped with a fault before the step that goes into the wall
    assert not answer.ok or end["state"] == "fault", f"the sequence ran: {end}"
    positions = np.array([s["positions"] for s in seen(stream)] + [end["positions"]])
    assert not in_the_wall(positions).any(), "the arm went into the wall"


@pytest.mark.parametrize("micro", [
    [[900, *PARK[1:]], [900, *PARK[1:]]],                        # 400 units from where the arm is
    [list(PARK), [900, *PARK[1:]], [100, *PARK[1:]]],            # then 400 and 800 in 60 ms each
], ids=["far-start", "jumps"])
def test_a_sequence_with_jumps_never_makes_them(rig: Rig, plain: str, micro: list[list[int]]) -> None:
    text = sequence_text((PARK, None, 7, 0), (micro[-1], micro, 7, 0))
    with watching(rig, plain) as stream:
        answer = rig.robot(plain, "sequence", sequence=text)
        end = settle(rig, plain)
    assert not answer.ok or end["state"] == "fault", f"the sequence ran: {end}"
    waist = [s["positions"][0] for s in seen(stream)] + [end["positions"][0]]
    assert max(abs(w - PARK[0]) for w in waist) <= 10, f"the arm jumped: waist went to {waist}"


@pytest.mark.parametrize("command", ["park", "move"])
def test_a_point_to_point_motion_whose_wrist_travels_furthest_is_taken(rig: Rig, plain: str, task_ends: Any,
                                                                        command: str) -> None:
    # the end of the reference plan: the roll 451 units from the park pose's, the waist 287
    goto(rig, plain, task_ends[1])
    answer = rig.robot(plain, command, **({"micro_steps": [list(PARK)]} if command == "move" else {}))
    assert answer.ok, f"{command} back from the plan's goal was refused: {answer.replies}"
    end = settle(rig, plain)
    assert end["state"] == "idle" and max(abs(p - t) for p, t in zip(end["positions"], PARK)) <= 3, end


def test_one_micro_step_far_ahead_is_refused_whatever_the_interval(rig: Rig, plain: str) -> None:
    # 490 units in one micro-step: within the speed limit averaged over 10 s, a jump the
    # servo makes at full power all the same
    answer = rig.robot(plain, "execute", micro_steps=[list(PARK), [990, *PARK[1:]]], interval_s=10.0)
    assert not answer.ok, "a micro-step of 490 units was accepted"
    assert status(rig, plain)["state"] == "idle"


def test_a_jog_is_checked_like_every_other_motion(rig: Rig, plain: str, walled: str, task_ends: Any) -> None:
    answer = rig.robot(plain, "jog", increments=[5, 0, 0, 0, -5, 0])
    assert answer.ok, f"a small jog was refused: {answer.replies}"
    end = settle(rig, plain)
    assert end["state"] == "idle"
    assert max(abs(p - t) for p, t in zip(end["positions"], (505, 500, 167, 500, 495, 500))) <= 3, end
    assert not rig.robot(plain, "jog", increments=[600, 0, 0, 0, 0, 0]).ok, "a jog past the range was accepted"
    start, goal = task_ends
    through = [g - s for s, g in zip(start[:3], goal[:3])] + [0, 0, 0]
    assert not rig.robot(walled, "jog", increments=through).ok, "a jog through the wall was accepted"


# --- what cannot run now is refused, and one command's length is bounded -----------------

def test_an_execute_while_a_sequence_runs_is_refused_not_dropped(rig: Rig, plain: str) -> None:
    slow = [700, *PARK[1:]]  # 200 units at RATE 1: seconds of motion
    assert rig.robot(plain, "sequence", sequence=sequence_text((PARK, None, 7, 0), (slow, None, 1, 0))).ok
    wait_for(lambda: status(rig, plain)["state"] == "moving", 5.0, "the sequence to start")
    here = status(rig, plain)["positions"]
    answer = rig.robot(plain, "execute", micro_steps=[here, here])
    assert not answer.ok, "an execute was accepted while a sequence ran"


def test_a_command_of_hours_is_refused(rig: Rig, plain: str) -> None:
    # 600,000 micro-steps that do not move: ten hours of an arm nobody can use
    answer = rig.robot(plain, "execute", micro_steps=[list(PARK)] * 600_000)
    assert answer.answered and not answer.ok, "ten hours of micro-steps were accepted"
    assert status(rig, plain)["state"] == "idle"


def test_max_command_s_bounds_every_command_a_daemon_runs(rig: Rig) -> None:
    up = rig.robotd("r-bound", "--max-command-s", "2")
    rig.wait_up(up)
    try:
        rid = "r-bound"
        here = status(rig, rid)["positions"]
        assert not rig.robot(rid, "execute", micro_steps=along_waist(here, 50)).ok, "3 s accepted under a 2 s bound"
        assert rig.robot(rid, "execute", micro_steps=along_waist(here, 20)).ok, "1.2 s refused under a 2 s bound"
        settle(rig, rid)
        # a sequence of short motions, each within the bound, ten seconds in all: refused,
        # or ended within the bound (and a few seconds' slack)
        a, b = [400, *PARK[1:]], [600, *PARK[1:]]
        many = sequence_text((PARK, None, 9, 0), *[((a if k % 2 else b), None, 9, 0) for k in range(8)])
        t0 = time.monotonic()
        answer = rig.robot(rid, "sequence", sequence=many)
        if answer.ok:
            settle(rig, rid, timeout=30.0)
            took = time.monotonic() - t0
            assert took < 2.0 + 3.0, f"a sequence ran {took:.1f} s under a 2 s bound"
    finally:
        rig.procs["r-bound"].stop()


def test_stop_ends_a_motion_where_the_arm_is(rig: Rig, plain: str) -> None:
    steps = along_waist(PARK, 40)
    assert rig.robot(plain, "execute", micro_steps=steps).ok
    wait_for(lambda: status(rig, plain)["progress"] >= 5, 5.0, "the motion to get going")
    answer = rig.robot(plain, "stop")
    assert answer.ok, f"stop was refused: {answer.replies}"
    stopped = answer.body
    later = wait_for(lambda: (s := status(rig, plain))["state"] == "idle" and s, 2.0, "the daemon to be idle")
    assert max(abs(p - q) for p, q in zip(later["positions"], stopped["positions"])) <= 3, (stopped, later)
    assert later["positions"][0] < steps[-1][0] - 20, "the motion ran on after stop"
    # and the arm takes a new command, from where it stopped
    assert rig.robot(plain, "park").ok


def test_a_held_motion_can_be_stopped_and_the_arm_parked(rig: Rig, plain: str) -> None:
    assert rig.robot(plain, "execute", micro_steps=along_waist(PARK, 40)).ok
    wait_for(lambda: status(rig, plain)["progress"] >= 5, 5.0, "the motion to get going")
    assert rig.robot(plain, "hold").ok
    assert wait_for(lambda: status(rig, plain)["state"] == "holding", 2.0, "holding")
    assert rig.robot(plain, "stop").ok, "a held motion could not be stopped"
    assert status(rig, plain)["state"] == "idle"
    goto(rig, plain, PARK)


# --- hold first ---------------------------------------------------------------------------

def test_hold_is_served_ahead_of_a_flood_of_status_queries(rig: Rig, plain: str) -> None:
    steps = along_waist(PARK, 40)
    assert rig.robot(plain, "execute", micro_steps=steps).ok
    wait_for(lambda: status(rig, plain)["progress"] >= 3, 5.0, "the motion to get going")
    key = f"{PREFIX}/robot/{plain}/command"
    flood = [(key, wire.pack("robot-cmd", wire.robot_command(robot=plain, command="status")))] * 1000
    hold = (key, wire.pack("robot-cmd", wire.robot_command(robot=plain, command="hold")))
    answers = wire.ask_many(rig.bus, flood + [hold])
    assert all(a.answered for a in answers), f"{sum(not a.answered for a in answers)} queries got no answer"
    held = answers[-1]
    assert held.ok and held.body["state"] == "holding", held.replies
    assert held.body["progress"] < len(steps), "the motion finished before the hold"
    later = wait_for(lambda: (s := status(rig, plain))["state"] == "holding" and s, 2.0, "holding")
    assert max(abs(p - q) for p, q in zip(later["positions"], held.body["positions"])) <= 3, (held.body, later)


@pytest.mark.parametrize("when", ["first", "last", "arriving"])
def test_hold_and_resume_at_any_moment_finish_the_motion(rig: Rig, plain: str, when: str) -> None:
    steps = along_waist(PARK, 10)
    at = {"first": 1, "last": 9, "arriving": 10}[when]
    assert rig.robot(plain, "execute", micro_steps=steps).ok
    wait_for(lambda: status(rig, plain)["progress"] >= at, 5.0, f"micro-step {at}", poll=0.002)
    assert rig.robot(plain, "hold").ok
    wait_for(lambda: status(rig, plain)["state"] in ("holding", "idle"), 2.0, "holding")
    assert rig.robot(plain, "resume").ok
    end = settle(rig, plain)
    assert end["state"] == "idle" and end["fault"] == "", end
    assert max(abs(p - t) for p, t in zip(end["positions"], steps[-1])) <= 3, end


@pytest.mark.parametrize("then", ["resume", "new command"])
def test_after_a_lost_commander_the_daemon_holds_then_obeys(rig: Rig, plain: str, then: str) -> None:
    commander = f"{PREFIX}/robot/{plain}/commander/{os.getpid()}-{then.replace(' ', '-')}"
    token = rig.bus.liveliness().declare_token(commander)
    steps = along_waist(PARK, 30)
    assert rig.robot(plain, "execute", micro_steps=steps, commander=commander).ok
    wait_for(lambda: status(rig, plain)["progress"] >= 3, 5.0, "the motion to get going")
    token.undeclare()  # the commander is gone (killed, frozen past its lease, cut off)
    held = wait_for(lambda: (s := status(rig, plain))["state"] == "holding" and s, 3.0, "the hold")
    assert "commander" in held["fault"], held
    if then == "resume":
        answer = rig.robot(plain, "resume")
        assert answer.ok, f"resume refused: {answer.replies}"
        end = settle(rig, plain)
        assert end["state"] == "idle" and end["progress"] == end["total"] == len(steps), end
        assert max(abs(p - t) for p, t in zip(end["positions"], steps[-1])) <= 3, end
    else:
        answer = rig.robot(plain, "park")
        assert answer.ok, f"a new command was refused: {answer.replies}"
        end = settle(rig, plain)
        assert end["state"] == "idle" and max(abs(p - t) for p, t in zip(end["positions"], PARK)) <= 3, end


# --- the daemon's counts, and its own loss ------------------------------------------------

def test_the_status_reports_dropped_commands(rig: Rig, plain: str) -> None:
    before = status(rig, plain)["dropped"]
    key = f"{PREFIX}/robot/{plain}/command"
    bad = [b"", b"\xc1", os.urandom(64), wire.pack("robot-cmd", {"robot": plain}),
           wire.pack("robot-cmd", wire.robot_command(robot=plain, command="fly")),
           *[wire.pack("robot-cmd", wire.robot_command(robot="someone-else", command="park"))] * 3]
    answers = wire.ask_many(rig.bus, [(key, p) for p in bad])
    assert all(a.answered and not a.ok for a in answers)
    assert status(rig, plain)["dropped"] == before + len(bad)


def test_a_robot_daemon_killed_mid_execution_is_noticed_by_the_plan(rig: Rig) -> None:
    up = rig.robotd("r-kill")
    rig.wait_up(up)
    with watching(rig, "r-kill") as stream:
        plan = rig.plan_async("--execute", "--robot-id", "r-kill")
        try:
            assert stream.wait(lambda got: any(
                (s := wire.unpack(p))["state"] == "moving" and s["session"].startswith("exec-")
                and not s["session"].endswith("-start") for _, _, p, _ in got), 60.0), "the execution never began"
            os.kill(rig.procs["r-kill"].pid, signal.SIGKILL)
            killed = time.monotonic()
            _, err = plan.communicate(timeout=60)
            noticed = time.monotonic() - killed
        finally:
            if plan.poll() is None:
                plan.kill()
                plan.wait()
    assert plan.returncode != 0, "the plan said the execution succeeded"
    assert "r-kill" in err and "lost" in err, err[-400:]
    assert noticed < 10.0, f"noticed {noticed:.1f} s after the daemon died"
