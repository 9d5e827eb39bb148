"""The robot daemon on a real router with the simulated controller in real time."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from ma2k_bus.arm import load_arm
from ma2k_bus.bus import BusOptions, free_tcp_endpoint, open_session
from ma2k_bus.proto import RobotCommand, keys
from ma2k_bus.robotd.client import RobotRefused, command, execute
from ma2k_bus.robotd.controller import RealClock, SimulatedController
from ma2k_bus.robotd.daemon import RobotBusy, RobotDaemon
from ma2k_bus.robotd.safety import Limits

PARK = (500, 500, 167, 500, 500, 500)
ARM = load_arm()


class Rig:
    def __init__(self) -> None:
        self.endpoint = free_tcp_endpoint()
        self.router = subprocess.Popen([sys.executable, "-m", "ma2k_bus.cli", "router", "--listen", self.endpoint],
                                       stdout=subprocess.DEVNULL)
        self.bus = open_session(BusOptions(connect=(self.endpoint,)))
        self.clock = RealClock()
        self.sim = SimulatedController(arm=ARM, clock=self.clock)
        self.sim.start()
        self.daemon = RobotDaemon(self.bus, robot_id="r1", link=self.sim, clock=self.clock,
                                  limits=Limits.of(ARM), prefix="rt", park=PARK)
        self.client = open_session(BusOptions(connect=(self.endpoint,)))

    def cmd(self, **kw):
        return command(self.client, RobotCommand(robot="r1", **kw), prefix="rt")

    def answering(self, timeout_s: float = 10.0) -> None:
        """Wait until a daemon started after the client answers it: the router learns of
        its queryable a moment after it is declared."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.cmd(command="status")
                return
            except RobotRefused as e:
                if "no robot daemon answers" not in str(e) or time.monotonic() > deadline:
                    raise
                time.sleep(0.05)

    def close(self) -> None:
        self.client.close()
        self.daemon.close()
        self.sim.close()
        self.bus.close()
        self.router.terminate()
        self.router.wait(timeout=10)


@pytest.fixture
def rig() -> Iterator[Rig]:
    r = Rig()
    yield r
    r.close()


def line(n: int, step: int = 7) -> np.ndarray:
    return np.array([[500 + step * k, 500, 167, 500, 500, 500] for k in range(n)])


def test_executes_a_continuous_path_and_reports_the_final_error(rig: Rig) -> None:
    steps = line(20)
    final = execute(rig.client, "r1", steps, session="t1", prefix="rt")
    assert final.state == "idle" and final.progress == final.total == 20
    assert max(abs(p - t) for p, t in zip(final.positions, steps[-1])) <= 3
    assert rig.sim.violations == 0


def test_a_second_daemon_for_the_same_robot_refuses_to_start(rig: Rig) -> None:
    with pytest.raises(RobotBusy):
        RobotDaemon(rig.client, robot_id="r1", link=rig.sim, clock=rig.clock, limits=Limits.of(ARM),
                    prefix="rt")


@pytest.mark.parametrize("steps, words", [
    (line(5) + [0, 0, 0, 0, 0, 600], "outside"),
    (np.array([[500, 500, 167, 500, 500, 500], [530, 500, 167, 500, 500, 500]]), "per-micro-step limit"),
    (line(5) + [0, 40, 0, 0, 0, 0], "move the arm to the start"),
])
def test_unsafe_plans_are_refused_with_the_reason(rig: Rig, steps, words: str) -> None:
    with pytest.raises(RobotRefused, match=words):
        rig.cmd(command="execute", micro_steps=steps)
    assert rig.cmd(command="status").state == "idle"


def test_malformed_commands_are_refused_and_the_daemon_goes_on(rig: Rig) -> None:
    replies = list(rig.client.get(keys.robot_command("r1", "rt"), payload=b"\x00garbage", timeout=5))
    assert replies and replies[0].err is not None
    from ma2k_bus.proto import Error, decode, encode
    replies = list(rig.client.get(keys.robot_command("r1", "rt"),
                                  payload=encode(RobotCommand(robot="r2", command="status")), timeout=5))
    err = decode(replies[0].err.payload.to_bytes())
    assert isinstance(err, Error) and "not a command for this robot" in err.message
    assert rig.daemon.dropped >= 2
    assert rig.cmd(command="status").state == "idle"


def test_hold_stops_within_a_tick_and_resume_finishes(rig: Rig) -> None:
    steps = line(60, step=5)
    rig.cmd(command="execute", micro_steps=steps, session="h")
    time.sleep(0.6)  # let it move for a while (real time: the simulator runs at 50 Hz)
    reply = rig.cmd(command="hold")
    held_at = rig.clock.now()
    assert reply.state == "holding"
    # by the time the hold is answered the references are where the arm is: the errors
    # the controller reports at its next tick (20 ms) are at most the one tick the waist
    # could still travel at full speed (166 units/s × 20 ms = 3.3 units) plus rounding
    time.sleep(0.025)
    a = rig.cmd(command="status")
    assert a.state == "holding" and max(abs(e) for e in a.errors) <= 5, a
    time.sleep(0.5)
    b = rig.cmd(command="status")
    assert abs(b.positions[0] - a.positions[0]) <= 3 and b.progress == a.progress
    assert rig.clock.now() - held_at >= 0.5
    rig.cmd(command="resume")
    deadline = time.monotonic() + 15
    while (st := rig.cmd(command="status")).state != "idle":
        assert time.monotonic() < deadline, st
        time.sleep(0.1)
    assert st.progress == 60


def test_the_arm_holds_when_its_commander_disappears(rig: Rig) -> None:
    commander = "rt/robot/r1/commander/gone"
    token = rig.client.liveliness().declare_token(commander)
    time.sleep(0.1)
    rig.cmd(command="execute", micro_steps=line(60, step=5), session="c", commander=commander)
    time.sleep(0.4)
    token.undeclare()
    deadline = time.monotonic() + 5
    while (st := rig.cmd(command="status")).state != "holding":
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert st.fault == "commander lost" and st.progress < 60


def test_the_watchdog_holds_an_overrunning_motion_and_reports_a_fault() -> None:
    endpoint = free_tcp_endpoint()
    router = subprocess.Popen([sys.executable, "-m", "ma2k_bus.cli", "router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL)
    bus = open_session(BusOptions(connect=(endpoint,)))
    sim = SimulatedController(arm=ARM, clock=RealClock())
    sim.start()
    try:
        with RobotDaemon(bus, robot_id="w1", link=sim, clock=RealClock(), limits=Limits.of(ARM),
                         prefix="wd", park=PARK) as daemon:
            command(bus, RobotCommand(robot="w1", command="execute", micro_steps=line(30, step=5)), prefix="wd")
            time.sleep(0.3)
            sim.jammed.add(0)  # the waist jams: it cannot follow its references any more
            deadline = time.monotonic() + 20
            while daemon.state != "fault":
                assert time.monotonic() < deadline, daemon.state
                time.sleep(0.05)
            assert "watchdog" in daemon.fault
            # 30 micro-steps of 60 ms: expected 1.8 s, so the deadline is 1.8 × 1.1 + 0.5 s
    finally:
        sim.close()
        bus.close()
        router.terminate()
        router.wait(timeout=10)


def test_runs_a_sequence_and_refuses_a_broken_one(rig: Rig) -> None:
    from ma2k_bus.sequence import Sequence, Step, dumps, park_step
    program = Sequence(steps=(park_step(PARK), Step(joints=(560, 500, 167, 500, 500, 500), rate=9, output=1),
                              Step(joints=PARK, rate=9, gripper=1)))
    rig.cmd(command="sequence", sequence=dumps(program), session="seq")
    deadline = time.monotonic() + 20
    while (st := rig.cmd(command="status")).state != "idle" or st.session != "seq":
        assert time.monotonic() < deadline, st
        time.sleep(0.1)
    assert st.progress == 3 and st.gripper_closed and rig.sim.outputs == 0b0001
    with pytest.raises(RobotRefused, match="bad sequence"):
        rig.cmd(command="sequence", sequence="MA2K-SEQUENCE 1\nSTEP 0 RATE 12\nEND\n")


def test_a_daemon_lost_mid_execution_is_noticed_within_a_second(rig: Rig) -> None:

    from ma2k_bus.robotd.client import RobotLost
    outcome: dict[str, object] = {}

    def run() -> None:
        try:
            outcome["final"] = execute(rig.client, "r1", line(60, step=5), session="lost", prefix="rt")
        except RobotLost as exc:
            outcome["lost"] = (exc, time.monotonic())
    t = threading.Thread(target=run)
    t.start()
    deadline = time.monotonic() + 10
    while rig.cmd(command="status").state != "moving" or rig.cmd(command="status").session != "lost":
        assert time.monotonic() < deadline
        time.sleep(0.05)
    rig.daemon.close()  # its token goes, its status stops
    gone = time.monotonic()
    t.join(timeout=10)
    exc, when = outcome["lost"]  # type: ignore[misc]
    assert "robot daemon r1 was lost mid-execute" in str(exc)
    assert when - gone < 1.0


def test_hold_and_resume_at_the_last_micro_step_arrive_without_a_fault(rig: Rig) -> None:
    steps = line(12, step=7)
    rig.cmd(command="execute", micro_steps=steps, session="last")
    deadline = time.monotonic() + 10
    while rig.cmd(command="status").progress < 12:  # every micro-step sent: the arm still lags
        assert time.monotonic() < deadline
        time.sleep(0.005)
    assert rig.cmd(command="hold").state == "holding"
    time.sleep(0.3)
    rig.cmd(command="resume")
    deadline = time.monotonic() + 10
    while (st := rig.cmd(command="status")).state != "idle":
        assert st.state != "fault", st
        assert time.monotonic() < deadline, st
        time.sleep(0.05)
    assert max(abs(p - t) for p, t in zip(st.positions, steps[-1])) <= 3 and not st.fault


def test_an_arm_slow_to_settle_after_a_resume_is_given_the_settle_time() -> None:
    """After a hold on the last micro-step the arm settles on it within SETTLE_S (the
    watchdog's margin alone, 0.5 s, is too close to a loaded machine's settle), and a
    stuck arm still faults after that."""
    from ma2k_bus.robotd.safety import SETTLE_S
    for jam_s, fault in ((0.6, False), (SETTLE_S + 0.5, True)):
        rig = Rig()
        try:
            steps = line(12, step=7)
            rig.cmd(command="execute", micro_steps=steps, session="slow")
            deadline = time.monotonic() + 10
            while rig.cmd(command="status").progress < 12:
                assert time.monotonic() < deadline
                time.sleep(0.005)
            assert rig.cmd(command="hold").state == "holding"
            rig.sim.jammed.add(0)  # the waist sticks for jam_s once the arm goes on
            rig.cmd(command="resume")
            time.sleep(jam_s)
            rig.sim.jammed.discard(0)
            deadline = time.monotonic() + 10
            while (st := rig.cmd(command="status")).state == "moving":
                assert time.monotonic() < deadline, st
                time.sleep(0.05)
            if fault:
                assert st.state == "fault" and "watchdog" in st.fault, st
            else:
                assert st.state == "idle" and not st.fault, st
                assert max(abs(p - t) for p, t in zip(st.positions, steps[-1])) <= 3, st
        finally:
            rig.close()


class _GatedClock:
    """The real clock, except that the daemon's motion thread stops in its next wait while
    the gate is shut: a busy machine's way of keeping that thread from running."""

    def __init__(self, clock: RealClock) -> None:
        self.clock = clock
        self.open = threading.Event()
        self.open.set()
        self.parked = threading.Event()

    def now(self) -> float:
        return self.clock.now()

    def sleep_until(self, t: float) -> None:
        if threading.current_thread().name == "robotd-motion" and not self.open.is_set():
            self.parked.set()
            self.open.wait(10)
        self.clock.sleep_until(t)


@pytest.mark.parametrize("at", ["mid-motion", "last step"])
def test_a_hold_and_resume_the_motion_thread_did_not_see_are_still_come_back_from(at: str) -> None:
    """A hold and its resume both while the motion thread is not running: the hold has put
    the references where the arm stopped, and the motion comes back from there (the
    approach within the limits) and ends on its last step, not a watchdog fault on the
    hold's reference."""
    rig = Rig()
    gated = _GatedClock(rig.clock)
    rig.daemon.clock = gated
    written: list[tuple[int, ...]] = []  # every reference the daemon writes, the hold's too
    held_at: list[int] = []  # where in ``written`` the hold's references (where the arm is) are
    io = rig.daemon.robot.io
    put, hold_here = io.put_references, io.hold_here

    def put_logged(refs):  # type: ignore[no-untyped-def]
        written.append(tuple(int(v) for v in refs))
        return put(refs)

    def hold_logged():  # type: ignore[no-untyped-def]
        here = hold_here()
        held_at.append(len(written))
        written.append(tuple(int(v) for v in here))
        return here
    io.put_references, io.hold_here = put_logged, hold_logged
    try:
        steps = line(40 if at == "mid-motion" else 12, step=7)
        rig.cmd(command="execute", micro_steps=steps, session="unseen")
        deadline = time.monotonic() + 10
        while rig.cmd(command="status").progress < (15 if at == "mid-motion" else 12):
            assert time.monotonic() < deadline
            time.sleep(0.005)
        gated.open.clear()
        assert gated.parked.wait(5)  # the motion thread waits in the gate
        assert rig.cmd(command="hold").state == "holding"
        time.sleep(0.3)  # the arm stops where the hold put its references
        rig.cmd(command="resume")
        gated.open.set()
        deadline = time.monotonic() + 15
        while (st := rig.cmd(command="status")).state == "moving":
            assert time.monotonic() < deadline, st
            time.sleep(0.05)
        assert st.state == "idle" and not st.fault, st
        assert max(abs(p - t) for p, t in zip(st.positions, steps[-1])) <= 3, st
        # from where the hold stopped the arm on, no reference was more than a micro-step's
        # limit from the one before it
        assert len(held_at) == 1
        jumps = np.abs(np.diff(np.array(written[held_at[0]:]), axis=0)).max(axis=0)
        assert (jumps <= np.array(rig.daemon.limits.max_increment)).all(), (jumps, written[held_at[0]:])
    finally:
        gated.open.set()
        rig.close()


def test_stop_ends_the_motion_and_a_new_command_is_taken(rig: Rig) -> None:
    rig.cmd(command="execute", micro_steps=line(60, step=5), session="long")
    time.sleep(0.3)
    with pytest.raises(RobotRefused, match="busy: moving"):  # one motion at a time, refused not dropped
        rig.cmd(command="execute", micro_steps=line(3), session="other")
    st = rig.cmd(command="stop")
    assert st.state == "idle"
    time.sleep(0.3)
    here = rig.cmd(command="status").positions
    assert rig.cmd(command="status").state == "idle" and rig.cmd(command="status").progress < 60
    final = execute(rig.client, "r1", np.array([here]), session="after", prefix="rt")
    assert final.state == "idle"


def test_after_a_lost_commander_resume_goes_on_and_a_new_command_is_taken(rig: Rig) -> None:
    token = rig.client.liveliness().declare_token("rt/robot/r1/commander/gone")
    rig.cmd(command="execute", micro_steps=line(40, step=5), session="c", commander="rt/robot/r1/commander/gone")
    time.sleep(0.3)
    token.undeclare()
    deadline = time.monotonic() + 5
    while (st := rig.cmd(command="status")).state != "holding":
        assert time.monotonic() < deadline, st
        time.sleep(0.02)
    assert st.fault == "commander lost"
    rig.cmd(command="resume")  # it goes on: the lost commander does not hold it again
    deadline = time.monotonic() + 15
    while (st := rig.cmd(command="status")).state != "idle":
        assert st.state == "moving" and time.monotonic() < deadline, st
        time.sleep(0.05)
    assert st.progress == 40 and not st.fault
    # and held again, a new command takes its place
    token = rig.client.liveliness().declare_token("rt/robot/r1/commander/gone2")
    rig.cmd(command="execute", micro_steps=line(40, step=-5) + [195, 0, 0, 0, 0, 0], session="d",
            commander="rt/robot/r1/commander/gone2")
    time.sleep(0.2)
    token.undeclare()
    deadline = time.monotonic() + 5
    while rig.cmd(command="status").state != "holding":
        assert time.monotonic() < deadline
        time.sleep(0.02)
    rig.cmd(command="park")
    deadline = time.monotonic() + 20
    while (st := rig.cmd(command="status")).state != "idle":
        assert st.state == "moving" and time.monotonic() < deadline, st
        time.sleep(0.05)
    assert max(abs(p - t) for p, t in zip(st.positions, PARK)) <= 3


def test_every_motion_is_checked_whatever_command_brings_it() -> None:
    from ma2k_bus.world import CertifiedMotionValidator, WristCentreModel, load_scenario
    r = Rig()
    try:
        r.daemon.close()  # the same rig, its daemon re-checking the wall of one-wall
        states = WristCentreModel(ARM, load_scenario("one-wall").world)
        r.daemon = RobotDaemon(r.bus, robot_id="r1", link=r.sim, clock=r.clock, limits=Limits.of(ARM),
                               prefix="rt", park=PARK, motion_free=CertifiedMotionValidator(states).free)
        r.answering()
        inside = [460, 200, 140, 500, 500, 500]  # its wrist centre is inside the wall
        with pytest.raises(RobotRefused, match="collides with a known obstacle"):
            r.cmd(command="move", micro_steps=np.array([inside]))
        with pytest.raises(RobotRefused, match="outside the joint limits"):
            r.cmd(command="jog", increments=(600, 0, 0, 0, 0, 0))
        from ma2k_bus.sequence import Sequence, Step, dumps, park_step
        program = Sequence(steps=(park_step(PARK), Step(joints=tuple(inside))))
        with pytest.raises(RobotRefused, match="sequence step 1 goes into a known obstacle"):
            r.cmd(command="sequence", sequence=dumps(program))
        assert r.cmd(command="status").state == "idle"
        st = r.cmd(command="jog", increments=(14, 0, 0, 0, 0, 0))
        deadline = time.monotonic() + 10
        while (st := r.cmd(command="status")).state != "idle":
            assert time.monotonic() < deadline, st
            time.sleep(0.05)
        assert abs(st.positions[0] - 514) <= 3
    finally:
        r.close()


def test_a_commander_the_daemon_cannot_watch_is_refused_before_anything_moves(rig: Rig) -> None:
    for bad in ("somewhere/else", "rt/robot/r2/commander/x", "rt/robot/r1/commander/a/b"):
        with pytest.raises(RobotRefused, match="the commander must be a liveliness token rt/robot/r1/commander/"):
            rig.cmd(command="execute", micro_steps=line(3), commander=bad)
    assert rig.cmd(command="status").state == "idle"


def test_a_move_after_an_execute_starts_from_where_the_arm_is_commanded(rig: Rig) -> None:
    # the wrist joints' steps of a point-to-point motion (27 units) are larger than the
    # start tolerance (10): the motion's start is judged, not its first step
    steps = line(10) + [0, 0, 0, 0, 0, 0]
    steps[:, 5] += np.arange(10) * 7  # the roll moves too
    assert execute(rig.client, "r1", steps, session="there", prefix="rt").state == "idle"
    for target in (PARK, (560, 520, 200, 450, 560, 400)):
        rig.cmd(command="move", micro_steps=np.array([target]), session="back")
        deadline = time.monotonic() + 20
        while (st := rig.cmd(command="status")).state != "idle":
            assert st.state == "moving" and time.monotonic() < deadline, st
            time.sleep(0.05)
        assert max(abs(p - t) for p, t in zip(st.positions, target)) <= 3


def test_a_hold_is_served_while_other_commands_wait(rig: Rig) -> None:
    # the command server is stuck on a slow command and more wait behind it: hold and stop
    # have a queue and a thread of their own (and, on the hold key, a link of their own)
    steps = line(60, step=5)
    rig.cmd(command="execute", micro_steps=steps, session="busy")
    release = threading.Event()
    slow = rig.daemon._apply
    rig.daemon._apply = lambda cmd: (release.wait(10), slow(cmd))[1]  # type: ignore[method-assign]
    def queued() -> None:  # what becomes of them is not the point: that they wait is
        try:
            rig.cmd(command="jog", increments=(1, 0, 0, 0, 0, 0))
        except RobotRefused:
            pass
    waiting = [threading.Thread(target=queued) for _ in range(5)]
    for t in waiting:
        t.start()
    try:
        held = command(rig.client, RobotCommand(robot="r1", command="hold"), prefix="rt")
        assert held.state == "holding" and not release.is_set()  # while the command server waits
        assert command(rig.client, RobotCommand(robot="r1", command="stop"), prefix="rt").state == "idle"
    finally:
        release.set()
        for t in waiting:
            t.join(timeout=10)
        rig.daemon._apply = slow  # type: ignore[method-assign]
