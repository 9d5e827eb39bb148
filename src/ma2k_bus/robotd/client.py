"""Asking a robot daemon to execute a plan, and following it to the end."""

from __future__ import annotations

import sys
import time
import uuid
from collections.abc import Callable

import numpy as np
import zenoh

from ma2k_bus.bus import Inbox, Presence
from ma2k_bus.errors import Ma2kError
from ma2k_bus.proto import Error, RobotCommand, RobotStatus, decode, encode, keys


class RobotRefused(Ma2kError):
    """The robot daemon refused the command (the message says why), or is not there."""


class RobotLost(RobotRefused):
    """The robot daemon disappeared (or went silent) while it was moving for us."""


#: A daemon streams its status ten times a second: this long without one, it is lost.
SILENCE_S = 1.0


def progress_bar(status: RobotStatus) -> None:
    """A one-line progress bar on stderr."""
    width = 30
    done = int(width * status.progress / status.total) if status.total else width
    sys.stderr.write(f"\r  executing [{'#' * done}{'.' * (width - done)}] "
                     f"{status.progress}/{status.total} {status.state:8}")
    sys.stderr.flush()


def command(bus: zenoh.Session, cmd: RobotCommand, *, prefix: str = keys.DEFAULT_PREFIX,
            timeout_s: float = 5.0) -> RobotStatus:
    """Send one command; the daemon's status on acceptance, :class:`RobotRefused` otherwise.
    ``hold`` and ``stop`` go to the daemon's hold key (served on a link of its own) at
    Zenoh's real-time priority, sent at once (not batched)."""
    urgent = cmd.command in ("hold", "stop")  # to the daemon's own link for them (keys.robot_hold)
    key = keys.robot_hold(cmd.robot, prefix) if urgent else keys.robot_command(cmd.robot, prefix)
    replies = list(bus.get(key, payload=encode(cmd), timeout=timeout_s,
                           priority=zenoh.Priority.REAL_TIME if urgent else None, express=urgent or None))
    if not replies:
        raise RobotRefused(f"no robot daemon answers for robot {cmd.robot}")
    reply = replies[0]
    if reply.ok is not None:
        status = decode(reply.ok.payload.to_bytes())
        assert isinstance(status, RobotStatus)
        return status
    err = decode(reply.err.payload.to_bytes())
    raise RobotRefused(err.message if isinstance(err, Error) else "refused")


def execute(bus: zenoh.Session, robot: str, micro_steps: np.ndarray, *, session: str = "",
            prefix: str = keys.DEFAULT_PREFIX, interval_s: float = 0.06,
            on_progress: Callable[[RobotStatus], None] | None = None,
            approach: Callable[[tuple[int, ...], np.ndarray], str | None] | None = None) -> RobotStatus:
    """Move ``robot`` point to point to the first micro-step, then run the continuous-path
    step, waiting for each to end; the final status ("idle" when the arm arrived).
    ``approach(here, start)`` judges the move to the start from where the arm is: a reason
    it returns refuses the whole execution (:class:`RobotRefused`) before anything moves."""
    if approach is not None:
        here = command(bus, RobotCommand(robot=robot, command="status"), prefix=prefix).positions
        why = approach(here, np.asarray(micro_steps)[0])
        if why is not None:
            raise RobotRefused(why)
    first = _run(bus, robot, "move", np.asarray(micro_steps)[:1], f"{session}-start" if session else "start",
                 prefix, interval_s, None)
    if first.state != "idle":
        return first
    return _run(bus, robot, "execute", np.asarray(micro_steps), session, prefix, interval_s, on_progress)


def _run(bus: zenoh.Session, robot: str, what: str, micro_steps: np.ndarray, session: str, prefix: str,
         interval_s: float, on_progress: Callable[[RobotStatus], None] | None) -> RobotStatus:
    commander = keys.robot_commander(robot, uuid.uuid4().hex[:12], prefix)
    token = bus.liveliness().declare_token(commander)
    daemon = keys.robot_token(robot, prefix)
    presence = Presence(bus, daemon)
    statuses = Inbox(bus, keys.robot_status(robot, prefix),
                     accept=lambda m: None if isinstance(m, RobotStatus) else "not a status")
    try:
        accepted = command(bus, RobotCommand(robot=robot, command=what, session=session,
                                             micro_steps=micro_steps, interval_s=interval_s,
                                             commander=commander), prefix=prefix)
        total = max(len(micro_steps), accepted.total)
        deadline = time.monotonic() + total * interval_s * 1.1 + 30.0
        heard = time.monotonic()
        while time.monotonic() < deadline:
            msg = statuses.get(0.05)
            now = time.monotonic()
            if msg is not None:
                heard = now
            # its token goes within milliseconds of its end; a frozen daemon stops talking
            if daemon not in presence.alive() or now - heard > SILENCE_S:
                why = "its liveliness token is gone" if daemon not in presence.alive() else \
                    f"no status for {now - heard:.1f} s"
                raise RobotLost(f"robot daemon {robot} was lost mid-{what} ({why}): the arm's state is unknown")
            if not isinstance(msg, RobotStatus) or msg.session != session:
                continue
            if on_progress:
                on_progress(msg)
            if msg.state == "idle" and msg.progress == msg.total:
                return msg
            if msg.state == "fault" or (msg.state == "holding" and msg.fault):
                return msg
        raise RobotRefused(f"robot {robot} did not finish within the expected time")
    finally:
        statuses.close()
        presence.close()
        token.undeclare()
