"""The parent process: find two searchers, hand them the plan, join their half paths.

``plan_distributed`` is what ``ma2k plan --distributed`` calls. With ``spawn`` it also
runs an embedded router (a router-mode session of its own on a free loopback port) and
two searcher subprocesses connected to it, and stops them afterwards.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import zenoh

from ma2k_bus.bus import BusOptions, Inbox, Presence, open_session
from ma2k_bus.bus import secure as secure_profile
from ma2k_bus.errors import Ma2kError
from ma2k_bus.planner import PlanOptions, PlanResult, Task, bidirectional_extra, finish, prepare
from ma2k_bus.proto import Announce, Box, Error, HalfPath, PlanRequest, ProtocolError, decode, encode, keys
from ma2k_bus.proto import PlanResult as ResultMessage
from ma2k_bus.search import SearchStats, Status
from ma2k_bus.search.bidirectional import join_halves
from ma2k_bus.world.scenario import Scenario


class BusError(Ma2kError):
    """The distributed plan could not run: no searchers, a searcher lost, a refusal."""


class SearcherBusy(BusError):
    """A searcher found idle had been taken by another parent by the time it was asked."""


@dataclass(frozen=True, kw_only=True)
class DistributedOptions:
    """k3, k4, k5: the bidirectional heuristic (seed: K3 = 1, K4 = 100, K5 = 4, its B).
    mode: "lockstep" (repeatable) or "free" (poll, never wait).
    find_timeout_s: how long to wait for two idle searchers on the bus.
    spawn: start an embedded router and two searcher subprocesses.
    secure: with ``spawn``, run that bus in the secure profile with the credentials in this
        folder (``ma2k certs``); without, ``bus`` says how to join.
    """

    k3: float = 1.0
    k4: float = 100.0
    k5: int = 4
    mode: str = "lockstep"
    bus: BusOptions = BusOptions(connect=("tcp/127.0.0.1:7447",))
    find_timeout_s: float = 10.0
    spawn: bool = False
    prefix: str = keys.DEFAULT_PREFIX
    timeout_s: float = 60.0
    secure: str | None = None


def _requests(task: Task, opts: DistributedOptions, session: str, ids: tuple[str, str]) -> dict[str, PlanRequest]:
    world = task.scenario.world
    boxes = tuple(Box(name=b.name, lo=b.lo, hi=b.hi) for b in world.boxes)
    cfg = task.config
    common: dict[str, Any] = dict(
        session=session, start=tuple(int(v) for v in task.start_units[:3]),
        goal=tuple(int(v) for v in task.goal_units[:3]), step=cfg.step, k1=cfg.k1, k2=cfg.k2,
        k3=opts.k3, k4=opts.k4, k5=opts.k5, repeat_tolerance=cfg.tolerance, mode=opts.mode,
        max_nodes=cfg.max_nodes, timeout_s=opts.timeout_s, floor_clearance=world.floor_clearance,
        boxes=boxes, arm="")
    return {"X": PlanRequest(role="X", peer=ids[1], **common),
            "Y": PlanRequest(role="Y", peer=ids[0], **common)}


def _ask(bus: zenoh.Session, key: str, payload: bytes, timeout: float) -> Announce:
    return _answer(key, list(bus.get(key, payload=payload, timeout=timeout)), timeout)


def _ask_all(bus: zenoh.Session, queries: list[tuple[str, bytes]], timeout: float) -> list[Announce]:
    """Several queries at once (all sent before any answer is awaited); the answers in order."""
    pending = [(key, bus.get(key, payload=payload, timeout=timeout)) for key, payload in queries]
    return [_answer(key, list(handler), timeout) for key, handler in pending]


def _answer(key: str, replies: list[Any], timeout: float) -> Announce:
    if not replies:
        raise BusError(f"no answer from {key} within {timeout:g} s")
    reply = replies[0]
    if reply.ok is not None:
        msg = decode(reply.ok.payload.to_bytes())
        if not isinstance(msg, Announce):
            raise BusError(f"{key} answered with {type(msg).__name__}")
        return msg
    try:
        err = decode(reply.err.payload.to_bytes())
    except ProtocolError as exc:
        raise BusError(f"{key} refused with an unreadable error: {exc}") from None
    if isinstance(err, Error):
        what = f" (parameter {err.parameter})" if err.parameter else ""
        kind = SearcherBusy if err.code == "busy" else BusError
        raise kind(f"{key} refused: {err.code}: {err.message}{what}")
    raise BusError(f"{key} refused")


def find_searchers(bus: zenoh.Session, opts: DistributedOptions, presence: Presence) -> tuple[str, str]:
    """Two idle searchers, in id order; :class:`BusError` when there are not two within the
    find timeout."""
    prefix_len = len(keys.searchers(opts.prefix)) - 1
    end = time.monotonic() + opts.find_timeout_s
    while True:
        ids = sorted(k[prefix_len:] for k in presence.alive() if "/" not in k[prefix_len:])
        idle = []
        for sid in ids:
            try:
                if _ask(bus, keys.searcher_status(sid, opts.prefix), b"", 2.0).state == "idle":
                    idle.append(sid)
            except (BusError, ProtocolError):
                continue
            if len(idle) == 2:
                return idle[0], idle[1]
        left = end - time.monotonic()
        if left <= 0:
            raise BusError(f"found {len(idle)} idle searcher(s) of the 2 needed within "
                           f"{opts.find_timeout_s:g} s (searchers up: {', '.join(ids) or 'none'})")
        presence.wait(lambda alive: len(alive) > len(ids), timeout=min(left, 0.5))


class Spawned:
    """An embedded router, two searcher subprocesses and, with ``robot``, a robot daemon
    subprocess for that robot id; all stopped on close. With ``secure`` (a folder of
    credentials) the bus is the secure profile's: TLS, a certificate per role, the
    router's access control."""

    def __init__(self, prefix: str, *, robot: str | None = None, secure: str | None = None) -> None:
        self.prefix, self.secure = prefix, secure
        self.endpoint, router = secure_profile.embedded_router(secure, prefix=prefix)
        if secure:  # the children's credentials, judged before they start
            secure_profile.role_files(secure, "searcher")
            if robot is not None:
                secure_profile.role_files(secure, "robotd")
        self.router = open_session(router)
        self.procs = []
        base = [sys.executable, "-m", "ma2k_bus.cli"]
        # each child's stdin is a pipe this process never writes to: when this process ends,
        # however it ends, the pipe closes and the child stops (--exit-with-parent)
        common = ["--connect", self.endpoint, "--prefix", prefix, "--exit-with-parent"]
        if secure:
            common += ["--secure", secure]
        for _ in range(2):
            sid = f"spawned-{uuid.uuid4().hex[:8]}"
            self.procs.append(subprocess.Popen(base + ["searcher", "--id", sid, "--log-level", "WARNING"] + common,
                                               stdin=subprocess.PIPE))
        if robot is not None:
            self.procs.append(subprocess.Popen(base + ["robotd", "--robot-id", robot] + common,
                                               stdin=subprocess.PIPE, stderr=subprocess.DEVNULL))

    def client_options(self, connect_timeout_s: float | None = None) -> BusOptions:
        """How a client of this process's role joins the spawned bus (as the parent)."""
        if self.secure:
            return secure_profile.bus_options(self.secure, "parent", prefix=self.prefix, connect=(self.endpoint,),
                                              connect_timeout_s=connect_timeout_s)
        return BusOptions(connect=(self.endpoint,), connect_timeout_s=connect_timeout_s)

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
            if p.stdin is not None:
                p.stdin.close()
        for p in self.procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.router.close()


def plan_distributed(scenario: Scenario, *, options: PlanOptions | None = None,
                     distributed: DistributedOptions | None = None) -> PlanResult:
    """Plan with two searcher processes over Zenoh. Raises :class:`BusError` when the bus
    cannot run the plan (no searchers, a searcher lost or refusing)."""
    opts = distributed or DistributedOptions()
    task = prepare(scenario, options=options)
    if isinstance(task, PlanResult):
        return task
    spawned = Spawned(opts.prefix, secure=opts.secure) if opts.spawn else None
    bus_opts = spawned.client_options() if spawned else opts.bus
    try:
        bus = open_session(bus_opts)
        try:
            return _run(bus, task, opts)
        finally:
            bus.close()
    finally:
        if spawned:
            spawned.close()


def _run(bus: zenoh.Session, task: Task, opts: DistributedOptions) -> PlanResult:
    # Two parents may find the same idle searchers at once; the one a searcher refuses as
    # busy gives its claim back (its token goes, so a searcher that did accept it drops the
    # plan) and tries again under a new session after a short random pause, until the find
    # timeout. Which searchers serve a plan is no part of its result, so the randomness
    # costs no repeatability.
    end = time.monotonic() + opts.find_timeout_s
    pause = random.Random()
    while True:
        session = uuid.uuid4().hex[:12]
        try:
            result = _plan(bus, task, replace(opts, find_timeout_s=max(0.5, end - time.monotonic())), session)
            break
        except SearcherBusy:
            if time.monotonic() > end:
                raise
            time.sleep(pause.uniform(0.05, 0.3))
    e = result.extra
    bus.put(keys.result(session, opts.prefix), encode(ResultMessage(
        session=session, status=result.status.value, reason=result.reason[:4096],
        micro_steps=result.micro_steps, nodes_x=int(e.get("nodes_x", 0)), nodes_y=int(e.get("nodes_y", 0)),
        wall_time_s=result.stats.wall_time_s)))
    return result


def _plan(bus: zenoh.Session, task: Task, opts: DistributedOptions, session: str) -> PlanResult:
    t0 = time.perf_counter()
    presence = Presence(bus, keys.searchers(opts.prefix))
    try:
        ids = find_searchers(bus, opts, presence)
        token = bus.liveliness().declare_token(keys.parent(session, opts.prefix))
        halves = Inbox(bus, f"{keys.session_root(session, opts.prefix)}/half/*",
                       accept=lambda m: None if getattr(m, "session", None) == session else "other session")
        try:
            requests = _requests(task, opts, session, ids)
            for role, req in requests.items():  # for recorders: the query itself is not a sample
                bus.put(keys.request(session, role, opts.prefix), encode(req))
            # both at once: each side's set-up overlaps the other's
            _ask_all(bus, [(keys.searcher_request(sid, opts.prefix), encode(requests[role]))
                           for sid, role in zip(ids, ("X", "Y"))], 5.0)
            got: dict[str, HalfPath] = {}
            tokens = {keys.searcher_token(sid, opts.prefix): sid for sid in ids}
            end = time.monotonic() + opts.timeout_s + 15.0
            while len(got) < 2:
                msg = halves.get(0.05)
                if isinstance(msg, HalfPath):
                    got[msg.role] = msg
                    continue
                lost = [sid for key, sid in tokens.items() if key not in presence.alive()]
                if lost:
                    raise BusError(f"searcher {lost[0]} was lost mid-plan")
                if time.monotonic() > end:
                    raise BusError("the searchers did not report within the time limit")
        finally:
            halves.close()
            token.undeclare()
    finally:
        presence.close()
    hx, hy = got["X"], got["Y"]
    extra = {**bidirectional_extra(nodes_x=hx.nodes_generated, nodes_y=hy.nodes_generated,
                                   half_x=len(hx.path), half_y=len(hy.path)),
             "rounds": max(hx.rounds, hy.rounds),
             "messages": hx.batches_sent + hy.batches_sent, "bytes": hx.bytes_sent + hy.bytes_sent,
             "k3": opts.k3, "k4": opts.k4, "k5": opts.k5, "mode": opts.mode,
             "meeting_side": hx.meeting_side, "searchers": list(ids)}
    stats = SearchStats(nodes_generated=hx.nodes_generated + hy.nodes_generated,
                        nodes_expanded=hx.nodes_expanded + hy.nodes_expanded, nodes_stored=0,
                        repeats=0, redirects=0, revised_descendants=0, path_length=0, cost=0.0,
                        wall_time_s=time.perf_counter() - t0)
    if hx.status != "solved" or hy.status != "solved":
        bad = hx if hx.status != "solved" else hy
        status = Status(bad.status) if bad.status in {s.value for s in Status} else Status.ABORTED
        return task.failed(status, f"{bad.role}: {bad.reason}", stats)
    path = join_halves(hx.path.astype(np.int64), hy.path.astype(np.int64))
    length = len(path) - 1
    stats = replace(stats, path_length=length, cost=float(task.config.step * length))
    return finish(task, path, stats, extra)
