"""``ma2k robotd``: the daemon that owns one robot's controller and moves it on request.

One daemon per robot id: a second one for the same id sees the first one's liveliness
token and refuses to start. Commands arrive on a queryable and are each accepted (the
answer is the daemon's status) or refused with an Error saying why — never accepted and
then dropped; the status streams on the status key ten times a second and at every
change of state.

**Hold first.** The queryable's callback only decodes and sorts: ``hold`` and ``stop`` go
to a queue of their own, served by a thread that does nothing else; ``status`` is answered
at once from the last snapshot of the controller (no RAM access); every other command
waits its turn on another thread. So a hold is never behind other messages: it takes one
RAM access (references = positions) as soon as the controller releases the RAM.

**Every motion is checked** before any of it is sent, whatever command brought it —
execute, move, park, jog, or each step of a sequence — by
:func:`~ma2k_bus.robotd.safety.check_continuous_path` (ranges, the per-micro-step
increment limit, speed, the distance from where the arm is, the longest command, and
with ``--scenario`` the obstacles), from where the arm is.

Motion runs in a worker thread: references are written under one lock with the hold
flag, so after a hold no reference of the motion reaches the controller until resume.
The watchdog (expected duration × 1.1 + 0.5 s, restarted after a hold) holds the arm and
reports a fault. If the command's commander token disappears mid-motion the arm holds
(state ``holding``, fault "commander lost"); the motion then has no commander, and goes on
at ``resume`` (whose own commander, if it names one, is watched from then on) or gives
way to a new command. ``stop`` ends the motion where the arm is (state ``idle``).
Policies: docs/ROBOTD.md.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from ma2k_bus.bus import Drops, Presence, publisher
from ma2k_bus.errors import Ma2kError
from ma2k_bus.proto import Error, ProtocolError, RobotCommand, RobotStatus, decode, encode, keys
from ma2k_bus.robotd.controller import TICK_S, Clock, ControllerLink
from ma2k_bus.robotd.host import ControllerError, MotionRefused, Robot, Snapshot
from ma2k_bus.robotd.safety import NOMINAL_INTERVAL_S, SETTLE_S, Limits, check_continuous_path, watchdog_s

log = logging.getLogger("ma2k.robotd")

URGENT = ("hold", "stop")
COMMANDER_GRACE_S = 2.0  # how long a commander's token may take to be seen
QUEUED_COMMANDS = 64   # commands waiting their turn; beyond, a command is refused at once


class RobotBusy(Ma2kError):
    """Another daemon already owns this robot."""


class _Cancelled(Exception):
    """The motion was stopped or replaced (inside a sequence's waits)."""


@dataclass
class _Job:
    """One command's motion: references to send one every ``interval`` (or a sequence)."""

    rows: list[tuple[int, ...]]
    interval: float
    commander: str
    session: str
    program: Any = None      # a Sequence, for the "sequence" command
    progress: int = 0
    cancelled: bool = False
    ends_by: float = float("inf")  # (clock time) a sequence may run until then, waits included
    commander_seen: bool = False   # its token has been seen: from then on, its end is a loss
    commander_by: float = 0.0      # (monotonic) a token not seen by then is lost all the same
    holds_seen: int = 0            # the daemon's hold count when this job last came back from one


class _GuardedClock:
    """The daemon's clock as a sequence's robot layer sees it: every wait is cut into
    ticks; while the daemon holds (or the commander is gone) time stands still for the
    sequence, and a stopped or replaced motion ends at its next wait."""

    def __init__(self, daemon: RobotDaemon, job: _Job) -> None:
        self.daemon, self.job = daemon, job

    def now(self) -> float:
        return self.daemon.clock.now()

    def sleep_until(self, t: float) -> None:
        d = self.daemon
        while True:
            d._watch_commander(self.job)
            if self.job.cancelled:
                raise _Cancelled()
            if d.clock.now() > self.job.ends_by:
                raise MotionRefused(f"the sequence ran longer than one command may ({d.limits.max_command_s:g} s)")
            if d._held(self.job):
                start = d.clock.now()
                d._wait_while_held(self.job)
                t += d.clock.now() - start  # the sequence's own timing resumes
                continue
            now = d.clock.now()
            if now >= t or d._closed:
                return
            d.clock.sleep_until(min(t, now + TICK_S))


class _GuardedIo:
    """The I/O layer as one job's robot layer sees it: the daemon's own, except that a
    reference is written only while the daemon does not hold and the job has not ended
    (the hold wins; the sequence's next wait holds too)."""

    def __init__(self, daemon: RobotDaemon, job: _Job) -> None:
        self._daemon, self._job = daemon, job

    def __getattr__(self, name: str) -> Any:
        return getattr(self._daemon.robot.io, name)

    def put_references(self, refs: Any) -> None:
        self._daemon._put(self._job, tuple(int(v) for v in refs))


def _guarded_robot(daemon: RobotDaemon, job: _Job) -> Robot:
    """The robot layer for one job: its waits through :class:`_GuardedClock`, its
    references through :class:`_GuardedIo`, every motion through the daemon's checks."""
    base = daemon.robot
    robot = Robot(base.io.io.link, _GuardedClock(daemon, job), park=base.park_units, max_speed=base.max_speed)
    robot.io = _GuardedIo(daemon, job)  # type: ignore[assignment]
    robot.check_motion = daemon._check_or_raise
    return robot


class RobotDaemon:
    """The daemon's body: token, command queryable, status stream, the hold server, the
    command server and the motion worker."""

    def __init__(self, bus: zenoh.Session, *, robot_id: str, link: ControllerLink, clock: Clock,
                 limits: Limits, prefix: str = keys.DEFAULT_PREFIX,
                 park: tuple[int, ...] = (500, 500, 167, 500, 500, 500),
                 motion_free: Any = None, hold_bus: zenoh.Session | None = None) -> None:
        """``hold_bus``: a second session (a link of its own to the router) for the hold key;
        None serves it on ``bus``."""
        self.bus, self.id, self.prefix, self.clock = bus, robot_id, prefix, clock
        token_key = keys.robot_token(robot_id, prefix)
        if list(bus.liveliness().get(token_key, timeout=1.0)):
            raise RobotBusy(f"robot {robot_id} is already owned by a running daemon")
        self.limits = limits
        self.motion_free = motion_free
        self.robot = Robot(link, clock, park=park, max_speed=limits.speed)
        self._lock = threading.RLock()          # the state below
        self._wake = threading.Condition(self._lock)
        self._ref_lock = threading.Lock()       # a reference write and the hold flag, together
        self.state = "idle"
        self.session = ""
        self.fault = ""
        self.progress = self.total = 0
        self._hold = False
        self._holds = 0                         # holds so far: one the job thread did not see is still one
        self._job: _Job | None = None
        self._closed = False
        self._drops = Drops(log, "command")
        self.robot.init()
        self._snap: Snapshot = self.robot.io.snapshot()
        self._changed = threading.Event()
        self._urgent: queue.SimpleQueue[tuple[zenoh.Query, RobotCommand]] = queue.SimpleQueue()
        self._queued: queue.Queue[tuple[zenoh.Query, RobotCommand]] = queue.Queue(QUEUED_COMMANDS)
        self._status_pub = publisher(bus, keys.robot_status(robot_id, prefix))
        self._presence = Presence(bus, keys.robot_commanders(robot_id, prefix))
        self._threads = [threading.Thread(target=body, name=f"robotd-{name}", daemon=True)
                         for name, body in (("urgent", self._serve_urgent), ("commands", self._serve_commands),
                                            ("motion", self._work), ("status", self._stream))]
        for t in self._threads:
            t.start()
        self._queryable = bus.declare_queryable(keys.robot_command(robot_id, prefix), self._on_command)
        self._hold_queryable = (hold_bus or bus).declare_queryable(keys.robot_hold(robot_id, prefix),
                                                                   self._on_hold)
        self._token = bus.liveliness().declare_token(token_key)

    @property
    def dropped(self) -> int:
        return self._drops.count

    # --- status ---------------------------------------------------------------------------
    def status(self) -> RobotStatus:
        """The status from the last snapshot of the controller (no RAM access)."""
        snap = self._snap
        with self._lock:
            return RobotStatus(robot=self.id, state=self.state, session=self.session[:4096],
                               positions=snap.positions, errors=tuple(max(-999, min(999, e)) for e in snap.errors),
                               powers=snap.powers, gripper_closed=snap.gripper_closed, progress=self.progress,
                               total=self.total, fault=self.fault[:4096], dropped=self.dropped)

    def _stream(self) -> None:
        while not self._closed:
            try:
                self._snap = self.robot.io.snapshot()
                self._status_pub.put(encode(self.status()))
            except Exception as exc:  # the bus going away at shutdown, a controller hiccup
                log.debug("status not published: %s", exc)
            self._changed.wait(0.1)
            self._changed.clear()

    def _set(self, **fields: Any) -> None:
        """Change the state (with the lock held) and have the status published now."""
        for name, value in fields.items():
            setattr(self, name, value)
        self._changed.set()

    # --- commands -------------------------------------------------------------------------
    def _refuse(self, query: zenoh.Query, message: str, parameter: str = "") -> None:
        query.reply_err(encode(Error(session="", code="rejected", message=message[:400], parameter=parameter[:64])))

    def _on_command(self, query: zenoh.Query) -> None:
        """Decode and sort only: nothing here waits for the controller."""
        try:
            cmd = decode(query.payload.to_bytes() if query.payload is not None else b"")
        except ProtocolError as exc:
            self._drops(str(query.key_expr), f"malformed: {exc}")
            return self._refuse(query, f"malformed command: {exc}", exc.field or "")
        if not isinstance(cmd, RobotCommand) or cmd.robot != self.id:
            self._drops(str(query.key_expr), f"not a command for this robot: {type(cmd).__name__}")
            return self._refuse(query, "not a command for this robot")
        if cmd.command in URGENT:
            self._urgent.put((query, cmd))
        elif cmd.command == "status":
            query.reply(query.key_expr, encode(self.status()))
        else:
            try:
                self._queued.put_nowait((query, cmd))
            except queue.Full:
                self._refuse(query, f"busy: {QUEUED_COMMANDS} commands are already waiting")

    def _on_hold(self, query: zenoh.Query) -> None:
        """The hold key: hold and stop only, straight to their queue."""
        try:
            cmd = decode(query.payload.to_bytes() if query.payload is not None else b"")
        except ProtocolError as exc:
            self._drops(str(query.key_expr), f"malformed: {exc}")
            return self._refuse(query, f"malformed command: {exc}", exc.field or "")
        if not isinstance(cmd, RobotCommand) or cmd.robot != self.id or cmd.command not in URGENT:
            self._drops(str(query.key_expr), "not a hold or stop for this robot")
            return self._refuse(query, "this key takes hold and stop for this robot only")
        self._urgent.put((query, cmd))

    def _serve_urgent(self) -> None:
        while not self._closed:
            try:
                query, cmd = self._urgent.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                self.hold(stop=cmd.command == "stop")
                query.reply(query.key_expr, encode(self.status()))
            except Exception as exc:  # a controller error: say so, keep serving
                self._refuse(query, f"{cmd.command} failed: {exc}")
            finally:
                query.drop()  # the answer is complete: the asker stops waiting now

    def _serve_commands(self) -> None:
        while not self._closed:
            try:
                query, cmd = self._queued.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                reason = self._apply(cmd)
            except (ControllerError, ValueError) as exc:
                reason = str(exc)
            try:
                if reason is not None:
                    self._refuse(query, reason)
                else:
                    query.reply(query.key_expr, encode(self.status()))
            finally:
                query.drop()  # the answer is complete: the asker stops waiting now

    def hold(self, *, stop: bool = False) -> None:
        """Stop where the arm is, now: references = positions in one RAM access. With
        ``stop`` the motion also ends (state idle); without it, ``resume`` goes on."""
        with self._ref_lock:
            with self._lock:
                job = self._job
                if stop:
                    if job is not None:
                        job.cancelled = True
                    self._job = None
                    self._set(_hold=False, state="idle" if self.state != "fault" else "fault",
                              fault="" if self.state != "fault" else self.fault)
                else:
                    self._hold = True
                    self._holds += 1
                    if self.state == "moving":
                        self._set(state="holding")
                self._wake.notify_all()
            here = self.robot.io.hold_here()
        self._snap = Snapshot(references=here, errors=(0,) * 6, positions=here, powers=self._snap.powers,
                              gripper_closed=self._snap.gripper_closed)

    def _commander_problem(self, commander: str) -> str | None:
        """Why ``commander`` cannot be watched, or None ("" names no commander)."""
        if not commander:
            return None
        base = keys.robot_commanders(self.id, self.prefix)[:-1]  # ".../commander/"
        name = commander[len(base):] if commander.startswith(base) else ""
        try:
            if name and keys.robot_commander(self.id, name, self.prefix) == commander:
                return None
        except ProtocolError:
            pass
        return f"the commander must be a liveliness token {base}NAME, not {commander[:80]!r}"

    def _apply(self, cmd: RobotCommand) -> str | None:
        why = self._commander_problem(cmd.commander)
        if why is not None:
            return why
        if cmd.command == "resume":
            with self._lock:
                if self.state == "fault":
                    return f"the robot is in fault ({self.fault}); send a new command"
                if self._job is not None and cmd.commander:
                    self._job.commander = cmd.commander  # the resumer's token is watched now
                    self._job.commander_seen, self._job.commander_by = False, time.monotonic() + COMMANDER_GRACE_S
                self._set(_hold=False, state="moving" if self._job is not None else "idle",
                          fault="" if self.fault == "commander lost" else self.fault)
                self._wake.notify_all()
            return None
        with self._lock:
            if self.state == "moving":
                return (f"busy: moving ({self.progress}/{self.total} of session {self.session or '-'}); "
                        "hold or stop it first")
        if cmd.command == "gripper":
            with self._lock:
                if self.state == "holding":
                    return "the arm is holding a motion: stop it before the gripper changes"
            self.robot.io.gripper(cmd.closed)
            self._changed.set()
            return None
        snap = self.robot.io.snapshot()  # fresh: where the arm is now
        here = snap.positions
        if cmd.command == "sequence":
            return self._start_sequence(cmd, here)
        if cmd.command == "execute":
            rows = [tuple(int(v) for v in row) for row in cmd.micro_steps.tolist()]
            interval = cmd.interval_s
        else:
            target = self._target(cmd, snap)
            if isinstance(target, str):
                return target
            rows, interval = self._ptp_rows(snap.references, target), NOMINAL_INTERVAL_S
        why = self._check(rows, interval, here)
        if why is not None:
            return why
        self._start(_Job(rows=rows, interval=interval, commander=cmd.commander, session=cmd.session))
        return None

    def _target(self, cmd: RobotCommand, snap: Snapshot) -> tuple[int, ...] | str:
        """Where a move, park or jog goes; a string says why it cannot."""
        if cmd.command == "park":
            target = tuple(self.robot.park_units)
        elif cmd.command == "move":
            if len(cmd.micro_steps) != 1:
                return "move takes exactly one target configuration"
            target = tuple(int(v) for v in cmd.micro_steps[0])
        else:  # jog: from where the arm is commanded to be
            target = tuple(r + d for r, d in zip(snap.references, cmd.increments))
        if any(not lo <= t <= hi for t, lo, hi in zip(target, self.limits.lo, self.limits.hi)):
            return f"target {list(target)} is outside the joint limits"
        return target

    def _ptp_rows(self, here: tuple[int, ...], target: tuple[int, ...]) -> list[tuple[int, ...]]:
        """A straight joint motion from ``here`` to ``target``, one row per nominal interval,
        at 90 % of the per-micro-step limit; the first row is ``here`` itself (so the
        start-distance check judges where the motion begins, not its first step)."""
        start, goal = np.array(here), np.array(target)
        per_step = np.maximum(1, np.floor(self.limits.max_increment * 0.9))
        n = max(1, int(np.ceil((np.abs(goal - start) / per_step).max())))
        return [tuple(int(v) for v in np.floor(start + (goal - start) * k / n + 0.5)) for k in range(n + 1)]

    def _check(self, rows: list[tuple[int, ...]], interval: float, here: tuple[int, ...]) -> str | None:
        return check_continuous_path(np.array(rows, dtype=np.int64).reshape(-1, 6), current=here,
                                     interval_s=interval, limits=self.limits, motion_free=self.motion_free)

    def _check_or_raise(self, rows: list[tuple[int, ...]], interval: float) -> None:
        """The same checks for a sequence's step, from where the arm is now."""
        why = self._check(rows, interval, self.robot.io.positions())
        if why is not None:
            raise MotionRefused(why)

    def _start_sequence(self, cmd: RobotCommand, here: tuple[int, ...]) -> str | None:
        from ma2k_bus.sequence import loads
        try:
            program = loads(cmd.sequence)
        except Ma2kError as exc:
            return f"bad sequence: {str(exc)[:300]}"
        # what can be told before moving: every absolute target inside the limits and free
        for k, step in enumerate(program.steps):
            if step.mode != 2:
                continue
            targets = [step.joints, *step.micro_steps]
            for t in targets:
                if any(not lo <= v <= hi for v, lo, hi in zip(t, self.limits.lo, self.limits.hi)):
                    return f"sequence step {k}: {list(t)} is outside the joint limits"
            if self.motion_free is not None:
                pts = np.array([t[:6] for t in targets], dtype=np.float64)
                if not self.motion_free(pts, pts).all():
                    return f"sequence step {k} goes into a known obstacle"
        self._start(_Job(rows=[], interval=NOMINAL_INTERVAL_S, commander=cmd.commander, session=cmd.session,
                         program=program))
        with self._lock:
            self.total = len(program.steps)
        return None

    def _start(self, job: _Job) -> None:
        job.commander_by = time.monotonic() + COMMANDER_GRACE_S
        with self._lock:
            job.holds_seen = self._holds
            old = self._job
            if old is not None:  # a held motion gives way to the new one
                old.cancelled = True
            self._job = job
            self._set(session=job.session, progress=0, total=len(job.rows), fault="", _hold=False,
                      state="moving")
            self._wake.notify_all()

    # --- motion ---------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self._lock:
                while not self._closed and (self._job is None or self.state != "moving"):
                    self._wake.wait(0.1)
                if self._closed:
                    return
                job = self._job
            assert job is not None
            try:
                if job.program is not None:
                    self._run_program(job)
                else:
                    self._run(job)
            except _Cancelled:
                pass
            except Ma2kError as exc:  # a controller error mid-motion: hold, say so
                self._fault(job, f"{exc}")
            with self._lock:
                if self._job is job and not job.cancelled and self.state == "moving":
                    self._job = None  # (a finished job ends itself; this is a defect's net)
                    self._set(state="idle")

    def _fault(self, job: _Job, why: str) -> None:
        with self._ref_lock:
            if not job.cancelled:
                self.robot.io.hold_here()
        self._snap = self.robot.io.snapshot()  # the status that says so says where the arm is
        with self._lock:
            if self._job is job:
                self._job = None
                self._set(state="fault", fault=why[:4096])

    def _finish(self, job: _Job, state: str, fault: str = "") -> None:
        self._snap = self.robot.io.snapshot()  # the status that says so says where the arm is
        with self._lock:
            if self._job is job and not job.cancelled:
                self._job = None
                self._set(state=state, fault=fault)

    def _watch_commander(self, job: _Job) -> None:
        """Hold when the job's commander token is gone; the job then has no commander. A
        command may overtake its commander's token on the way here: a token not seen yet
        counts as gone only after :data:`COMMANDER_GRACE_S`."""
        if not job.commander:
            return
        if job.commander in self._presence.alive():
            job.commander_seen = True
            return
        if not job.commander_seen and time.monotonic() < job.commander_by:
            return
        with self._lock:
            if self._job is job and self.state == "moving":
                job.commander = ""
                self._set(state="holding", fault="commander lost")
        if self._job is job:
            self.hold()

    def _held(self, job: _Job) -> bool:
        """Whether the arm holds, or has held since ``job`` last came back from a hold: a
        hold and its resume both between two of the job's looks (a busy machine) have still
        put the references where the arm stopped, and the job must come back from there."""
        return self._hold or job.holds_seen != self._holds

    def _wait_while_held(self, job: _Job) -> None:
        with self._lock:
            while self._hold and not self._closed and not job.cancelled:
                self._wake.wait(0.05)
            job.holds_seen = self._holds
        if job.cancelled:
            raise _Cancelled()

    def _put(self, job: _Job, refs: tuple[int, ...]) -> bool:
        """Write ``refs`` unless the arm holds or the job ended; whether it was written."""
        with self._ref_lock:
            if self._held(job) or job.cancelled or self._closed:
                return False
            self.robot.io.put_references(refs)
            return True

    def _approach(self, job: _Job, target: tuple[int, ...]) -> None:
        """After a hold: back to ``target`` from where the arm stopped, within the limits."""
        here = self.robot.io.positions()
        rows = self._ptp_rows(here, target)[1:-1]
        why = self._check([here, *rows, target], NOMINAL_INTERVAL_S, here)
        if why is not None:
            raise MotionRefused(f"cannot resume: {why}")
        for row in rows:
            if not self._put(job, row):
                return
            self._sleep(job, self.clock.now() + NOMINAL_INTERVAL_S)

    def _sleep(self, job: _Job, until: float) -> None:
        """Wait until ``until`` tick by tick; returns early on a hold or the job's end."""
        while self.clock.now() < until and not self._held(job) and not job.cancelled and not self._closed:
            self.clock.sleep_until(min(until, self.clock.now() + TICK_S))

    def _run(self, job: _Job) -> None:
        steps, interval = job.rows, job.interval
        deadline = self.clock.now() + watchdog_s(len(steps), interval)
        k, resumed = job.progress, False
        while k < len(steps):
            if job.cancelled or self._closed:
                return
            self._watch_commander(job)
            if self._held(job):
                self._wait_while_held(job)
                resumed = True
                continue
            if resumed:
                self._approach(job, steps[k])
                deadline = self.clock.now() + watchdog_s(len(steps) - k, interval)
                resumed = False
                continue
            if not self._put(job, steps[k]):
                continue
            self._sleep(job, self.clock.now() + interval)
            if self._held(job) or job.cancelled:
                continue  # steps[k] again after resume: the hold may have cut it short
            k += 1
            with self._lock:
                job.progress = k
                if self._job is job:
                    self.progress = k
            if self.clock.now() > deadline:
                self._fault(job, "watchdog: the motion overran its deadline")
                return
        self._await_arrival(job, steps[-1], deadline, interval)

    def _await_arrival(self, job: _Job, target: tuple[int, ...], deadline: float, interval: float,
                       tolerance: int = 3) -> None:
        """Wait for the arm to arrive (holding when told, going back to the target after a
        resume); past the watchdog's deadline, and at least :data:`SETTLE_S` after the
        last reference was written, hold it and fault."""
        deadline = max(deadline, self.clock.now() + SETTLE_S)
        while True:
            if job.cancelled or self._closed:
                return
            self._watch_commander(job)
            if self._held(job):
                self._wait_while_held(job)
                self._approach(job, target)
                self._put(job, target)
                deadline = self.clock.now() + max(watchdog_s(1, interval), SETTLE_S)
                continue
            pos = self.robot.io.positions()
            if max(abs(p - t) for p, t in zip(pos, target)) <= tolerance:
                return self._finish(job, "idle")
            if self.clock.now() > deadline:
                return self._fault(job, f"watchdog: the motion overran its deadline, the arm did not reach "
                                        f"{list(target)} (at {list(pos)})")
            self.clock.sleep_until(self.clock.now() + TICK_S)

    def _run_program(self, job: _Job) -> None:
        """Run a sequence: every motion checked, a hold (or a lost commander) stops it
        within a tick, a stop ends it (every wait goes through :class:`_GuardedClock`)."""
        job.ends_by = self.clock.now() + self.limits.max_command_s

        def step_done(k: int) -> None:
            with self._lock:
                job.progress = k
                if self._job is job:
                    self.progress = k
            self._changed.set()
        done = _guarded_robot(self, job).run_sequence(job.program, on_step=step_done)
        with self._lock:
            if self._job is job:
                self.progress = len(done)
        self._finish(job, "idle")

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._wake.notify_all()
        self._changed.set()
        self._token.undeclare()
        self._queryable.undeclare()
        self._hold_queryable.undeclare()
        for t in self._threads:
            t.join(timeout=2)
        self._presence.close()
        self._status_pub.undeclare()

    def __enter__(self) -> RobotDaemon:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
