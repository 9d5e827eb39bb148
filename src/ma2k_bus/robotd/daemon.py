"""``ma2k robotd``: the daemon that owns one robot's controller and moves it on request.

One daemon per robot id: a second one for the same id sees the first one's liveliness
token and refuses to start. Commands arrive on a queryable and are each accepted (the
answer is the daemon's status) or refused with an Error saying why; the status streams
on the status key ten times a second and at every change of state.

Motion runs in a worker thread, tick by tick (20 ms): a *hold* takes effect within one
tick — the references are set to where the arm is — and *resume* goes on from there.
Policies (docs/ROBOTD.md): a continuous-path step is refused unless it passes
:func:`~ma2k_bus.robotd.safety.check_continuous_path`; the watchdog (expected duration
× 1.1 + 0.5 s) holds the arm and reports a fault; if the command's commander token
disappears mid-motion the arm holds (state ``holding``, fault "commander lost").
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np
import zenoh

from ma2k_bus.bus import Presence, publisher
from ma2k_bus.errors import Ma2kError
from ma2k_bus.proto import Error, ProtocolError, RobotCommand, RobotStatus, decode, encode, keys
from ma2k_bus.robotd.controller import TICK_S, Clock, ControllerLink
from ma2k_bus.robotd.host import ControllerError, Robot  # noqa: F401  (ControllerError: _on_command)
from ma2k_bus.robotd.safety import Limits, check_continuous_path, watchdog_s

log = logging.getLogger("ma2k.robotd")


class RobotBusy(Ma2kError):
    """Another daemon already owns this robot."""


class _HoldingClock:
    """The daemon's clock as the robot layer sees it while running a sequence: every wait
    is cut into ticks, and while the daemon holds (or the commander is gone) time stands
    still for the sequence — the arm is held where it is."""

    def __init__(self, daemon: RobotDaemon, commander: str) -> None:
        self.daemon, self.commander = daemon, commander

    def now(self) -> float:
        return self.daemon.clock.now()

    def sleep_until(self, t: float) -> None:
        d = self.daemon
        while True:
            with d._lock:
                if self.commander and self.commander not in d._presence.alive() and d.state == "moving":
                    d.state, d.fault, d._hold = "holding", "commander lost", True
                if d._hold:
                    d._hold_here()
                    start = d.clock.now()
                    while d._hold and not d._closed:
                        d._wake.wait(0.05)
                    t += d.clock.now() - start  # the sequence's own timing resumes
            now = d.clock.now()
            if now >= t or d._closed:
                return
            d.clock.sleep_until(min(t, now + TICK_S))


class RobotDaemon:
    """The daemon's body: token, command queryable, status stream, motion worker."""

    def __init__(self, bus: zenoh.Session, *, robot_id: str, link: ControllerLink, clock: Clock,
                 limits: Limits, prefix: str = keys.DEFAULT_PREFIX,
                 park: tuple[int, ...] = (500, 500, 167, 500, 500, 500),
                 motion_free: Any = None) -> None:
        self.bus, self.id, self.prefix, self.clock = bus, robot_id, prefix, clock
        token_key = keys.robot_token(robot_id, prefix)
        if list(bus.liveliness().get(token_key, timeout=1.0)):
            raise RobotBusy(f"robot {robot_id} is already owned by a running daemon")
        self.limits = limits
        self.motion_free = motion_free
        self.robot = Robot(link, clock, park=park, max_speed=limits.speed)
        self._lock = threading.RLock()
        self._wake = threading.Condition(self._lock)
        self.state = "idle"
        self.session = ""
        self.fault = ""
        self.progress = self.total = 0
        self._hold = False
        self._job: list[tuple[int, ...]] | None = None
        self._interval = 0.06
        self._commander = ""
        self._program: Any = None  # a Sequence to run, for the "sequence" command
        self._closed = False
        self.dropped = 0
        self.robot.init()
        self._status_pub = publisher(bus, keys.robot_status(robot_id, prefix))
        self._presence = Presence(bus, keys.robot_commanders(robot_id, prefix))
        self._worker = threading.Thread(target=self._work, name=f"robotd-{robot_id}", daemon=True)
        self._worker.start()
        self._ticker = threading.Thread(target=self._stream, name="robotd-status", daemon=True)
        self._ticker.start()
        self._queryable = bus.declare_queryable(keys.robot_command(robot_id, prefix), self._on_command)
        self._token = bus.liveliness().declare_token(token_key)

    # --- status ---------------------------------------------------------------------------
    def status(self) -> RobotStatus:
        with self._lock:
            pos = self.robot.io.positions()
            err = self.robot.io.position_errors()
            pwr = self.robot.io.motor_powers()
            ev = self.robot.io.events()
            return RobotStatus(robot=self.id, state=self.state, session=self.session, positions=pos,
                               errors=tuple(max(-999, min(999, e)) for e in err), powers=pwr,
                               gripper_closed=ev.gripper_closed, progress=self.progress,
                               total=self.total, fault=self.fault)

    def _publish_status(self) -> None:
        try:
            self._status_pub.put(encode(self.status()))
        except Exception as exc:  # the bus going away at shutdown
            log.debug("status not published: %s", exc)

    def _stream(self) -> None:
        stop = threading.Event()
        while not self._closed:
            self._publish_status()
            stop.wait(0.1)

    # --- commands -------------------------------------------------------------------------
    def _refuse(self, query: zenoh.Query, message: str, parameter: str = "") -> None:
        query.reply_err(encode(Error(session="", code="rejected", message=message, parameter=parameter)))

    def _on_command(self, query: zenoh.Query) -> None:
        try:
            cmd = decode(query.payload.to_bytes() if query.payload is not None else b"")
        except ProtocolError as exc:
            with self._lock:
                self.dropped += 1
            return self._refuse(query, f"malformed command: {exc}", exc.field or "")
        if not isinstance(cmd, RobotCommand) or cmd.robot != self.id:
            with self._lock:
                self.dropped += 1
            return self._refuse(query, "not a command for this robot")
        try:
            reason = self._apply(cmd)
        except (ControllerError, ValueError) as exc:
            reason = str(exc)
        if reason is not None:
            return self._refuse(query, reason)
        query.reply(query.key_expr, encode(self.status()))

    def _apply(self, cmd: RobotCommand) -> str | None:
        with self._lock:
            if cmd.command == "status":
                return None
            if cmd.command == "hold":
                self._hold = True
                if self.state == "moving":
                    self.state = "holding"
                self._hold_here()  # now, not at the worker's next tick
                return None
            if cmd.command == "resume":
                if self.state == "fault":
                    return f"the robot is in fault ({self.fault}); send a new command"
                self._hold = False
                if self.state == "holding":
                    self.state = "moving" if self._job else "idle"
                self._wake.notify_all()
                return None
            if self.state in ("moving", "holding") and self._job:
                return f"busy: {self.state} ({self.progress}/{self.total} of session {self.session or '-'})"
            if cmd.command == "gripper":
                self.robot.io.gripper(cmd.closed)
                return None
            if cmd.command == "sequence":
                from ma2k_bus.sequence import loads
                try:
                    program = loads(cmd.sequence)
                except Ma2kError as exc:
                    return f"bad sequence: {exc}"
                self._program = program
                self._job, self._commander, self.session = [], cmd.commander, cmd.session
                self.progress, self.total, self.fault, self._hold = 0, len(program.steps), "", False
                self.state = "moving"
                self._wake.notify_all()
                return None
            if cmd.command in ("park", "move"):
                if cmd.command == "move" and len(cmd.micro_steps) != 1:
                    return "move takes exactly one target configuration"
                target = self.robot.park_units if cmd.command == "park" else \
                    tuple(int(v) for v in cmd.micro_steps[0])
                if any(not lo <= t <= hi for t, lo, hi in zip(target, self.limits.lo, self.limits.hi)):
                    return f"target {list(target)} is outside the joint limits"
                steps = self._ptp_steps(target, cmd.interval_s)
            else:
                steps = [tuple(int(v) for v in row) for row in cmd.micro_steps.tolist()]
                why = check_continuous_path(np.array(steps, dtype=np.int64).reshape(-1, 6),
                                            current=self.robot.io.positions(), interval_s=cmd.interval_s,
                                            limits=self.limits, motion_free=self.motion_free)
                if why is not None:
                    return why
            self._job, self._interval = steps, cmd.interval_s
            self._commander, self.session = cmd.commander, cmd.session
            self.progress, self.total, self.fault, self._hold = 0, len(steps), "", False
            self.state = "moving"
            self._wake.notify_all()
        return None

    def _ptp_steps(self, target: tuple[int, ...], interval_s: float) -> list[tuple[int, ...]]:
        here = np.array(self.robot.io.references())
        goal = np.array(target)
        per_step = np.array(self.limits.speed) * interval_s * 0.9
        n = max(1, int(np.ceil((np.abs(goal - here) / per_step).max())))
        return [tuple(int(v) for v in np.round(here + (goal - here) * k / n)) for k in range(1, n + 1)]

    # --- motion ---------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self._lock:
                while not self._closed and (self._job is None or self.state != "moving"):
                    self._wake.wait(0.1)
                if self._closed:
                    return
                steps, interval, commander = self._job, self._interval, self._commander
            assert steps is not None
            if self._program is not None:
                self._run_program(commander)
            else:
                self._run(steps, interval, commander)

    def _run_program(self, commander: str) -> None:
        """Run a sequence; a hold (or a lost commander) stops it within a tick, since every
        wait of the robot layer goes through :class:`_HoldingClock`."""
        program, self._program = self._program, None
        robot = Robot(self.robot.io.io.link, _HoldingClock(self, commander), park=self.robot.park_units,
                      max_speed=self.robot.max_speed)
        robot.io = self.robot.io  # the same I/O layer, so RAM sessions stay serialised
        try:
            done = robot.run_sequence(program)
            state, fault = "idle", ""
            with self._lock:
                self.progress = len(done)
        except Ma2kError as exc:
            state, fault = "fault", str(exc)
            with self._lock:
                self._hold_here()
        with self._lock:
            self.state, self.fault, self._job = state, fault, None
        self._publish_status()

    def _hold_here(self) -> None:
        """Stop where the arm is: references = positions, within this tick."""
        self.robot.io.put_references(self.robot.io.positions())

    def _run(self, steps: list[tuple[int, ...]], interval: float, commander: str) -> None:
        deadline = self.clock.now() + watchdog_s(len(steps), interval)
        due = self.clock.now()  # when the next micro-step is sent: on a fixed schedule
        k = self.progress
        while k < len(steps):
            with self._lock:
                if self._closed:
                    return
                if commander and commander not in self._presence.alive() and self.state == "moving":
                    self.state, self.fault, self._hold = "holding", "commander lost", True
                if self._hold:
                    self._hold_here()
                    while self._hold and not self._closed:
                        self._wake.wait(0.05)
                    due = self.clock.now()
                    deadline = due + watchdog_s(len(steps) - k, interval)
                    continue
                self.robot.io.put_references(steps[k])
            due += interval
            while self.clock.now() < due and not self._hold:  # react to hold within one tick
                self.clock.sleep_until(min(due, self.clock.now() + TICK_S))
            if self._hold:
                continue
            k += 1
            with self._lock:
                self.progress = k
            if self.clock.now() > deadline:
                with self._lock:
                    self._hold_here()
                    self.state, self.fault = "fault", "watchdog: the motion overran its deadline"
                    self._job = None
                self._publish_status()
                return
        final_state, fault = self._await_arrival(steps[-1], deadline)
        with self._lock:
            self.state, self.fault, self._job = final_state, fault, None
        self._publish_status()

    def _await_arrival(self, target: tuple[int, ...], deadline: float,
                       tolerance: int = 3) -> tuple[str, str]:
        """Wait for the arm to arrive; past the watchdog's deadline hold it and fault."""
        while True:
            with self._lock:
                pos = self.robot.io.positions()
            if max(abs(p - t) for p, t in zip(pos, target)) <= tolerance:
                return "idle", ""
            if self.clock.now() > deadline:
                with self._lock:
                    self._hold_here()
                return "fault", (f"watchdog: the motion overran its deadline, the arm did not reach "
                                 f"{list(target)} (at {list(pos)})")
            self.clock.sleep_until(self.clock.now() + TICK_S)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._wake.notify_all()
        self._token.undeclare()
        self._queryable.undeclare()
        self._worker.join(timeout=2)
        self._ticker.join(timeout=2)
        self._presence.close()
        self._status_pub.undeclare()

    def __enter__(self) -> RobotDaemon:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
