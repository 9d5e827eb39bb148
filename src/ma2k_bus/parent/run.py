"""The parent process: find two searchers, hand them the plan, check and join their half paths.

``plan_distributed`` is what ``ma2k plan --distributed`` calls. With ``spawn`` it also
runs an embedded router (a router-mode session of its own on a free loopback port) and
two searcher subprocesses connected to it, and stops them afterwards.

Nothing a searcher sends is taken on trust:

- a half path is accepted only with a valid tag under the key this parent shares, for
  this session, with the searcher that accepted that role (:mod:`ma2k_bus.proto.auth`);
- the joined path is checked with this process's own arm and world, half by half and then
  micro-step by micro-step (:func:`~ma2k_bus.planner.route_problem`,
  :func:`~ma2k_bus.planner.finish`); a path that fails is refused naming the searcher it
  came from.

When a plan cannot finish on the pair it chose — a searcher lost, a path refused, the two
sides disagreeing — the parent tries again on another idle pair (never the searchers at
fault), and in its own process (lockstep) when no pair is left; when the router is lost
it waits for it and runs the plan again; all within the plan's time limit. Each try is
listed in the result's ``attempts``.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import zenoh

from ma2k_bus.arm.model import ArmModel
from ma2k_bus.bus import BusOptions, Inbox, Presence, open_session
from ma2k_bus.bus import secure as secure_profile
from ma2k_bus.errors import Ma2kError
from ma2k_bus.planner import (PlanOptions, PlanResult, Task, bidirectional, bidirectional_extra,
                              bidirectional_stats, finish, prepare, route_problem, side_counts)
from ma2k_bus.proto import Announce, Box, Error, HalfPath, PlanRequest, ProtocolError, decode, encode, keys
from ma2k_bus.proto import PlanResult as ResultMessage
from ma2k_bus.proto.auth import KeyPair, parent_label, verify
from ma2k_bus.search import Status
from ma2k_bus.search.bidirectional import DEFAULT_LAG, MEETING_ROUNDS, join_halves
from ma2k_bus.world.scenario import Scenario


class BusError(Ma2kError):
    """The distributed plan could not run: no searchers, a searcher lost, a refusal."""


class SearcherBusy(BusError):
    """A searcher found idle had been taken by another parent by the time it was asked
    (``searcher``: its id)."""

    def __init__(self, message: str, searcher: str = "") -> None:
        super().__init__(message)
        self.searcher = searcher


class SearcherLost(BusError):
    """A searcher of the pair disappeared mid-plan (``searcher`` names it)."""

    def __init__(self, message: str, searcher: str) -> None:
        super().__init__(message)
        self.searcher = searcher


class RouterLost(BusError):
    """This process lost its link to the router mid-plan."""


#: How long a retry looks for another idle pair before planning in this process: a
#: searcher dropped by a try that ended early may not have seen this parent's token at all,
#: and gives the request 2 s (the searcher's PARENT_GRACE_S) before it is idle again.
RETRY_FIND_S = 3.5
#: How long a searcher may take to answer its status.
STATUS_TIMEOUT_S = 1.0
#: Once one half path is in, how long the other may take (both sides end together:
#: the searchers' own end game is 10 s).
HALF_GAP_S = 12.0


@dataclass(frozen=True, kw_only=True)
class DistributedOptions:
    """k3, k4, k5: the bidirectional heuristic (the original's B: K3 = 1, K4 = 100, K5 = 4).
    mode: "lockstep" (repeatable) or "free" (poll, never wait).
    meeting, meeting_rounds, lag: how the search ends and the lockstep lag
        (:class:`~ma2k_bus.search.bidirectional.BiConfig`).
    find_timeout_s: how long to wait for two idle searchers on the bus.
    spawn: start an embedded router and two searcher subprocesses.
    secure: with ``spawn``, run that bus in the secure profile with the credentials in this
        folder (``ma2k certs``); without, ``bus`` says how to join.
    timeout_s: the plan's time limit, retries included.
    notify: called with a line for the user when the plan waits (for the router, for
        searchers), starts on a pair of searchers, or is tried again (a searcher lost, a
        path refused, the router lost).
    searchers_hint: what the user can do while the plan waits for searchers (said with the
        wait; with ``spawn``, that they are starting).
    """

    k3: float = 1.0
    k4: float = 100.0
    k5: int = 4
    mode: str = "lockstep"
    meeting: str = "best"
    meeting_rounds: int = MEETING_ROUNDS
    lag: int = DEFAULT_LAG
    bus: BusOptions = BusOptions(connect=("tcp/127.0.0.1:7447",))
    find_timeout_s: float = 10.0
    spawn: bool = False
    prefix: str = keys.DEFAULT_PREFIX
    timeout_s: float = 60.0
    secure: str | None = None
    notify: Callable[[str], None] = field(default=lambda line: None, compare=False)
    searchers_hint: str = "start `ma2k searcher` on two hosts, or use --spawn"


@dataclass(frozen=True)
class _Searcher:
    id: str
    key: bytes  # its public key, from its status


def _requests(task: Task, opts: DistributedOptions, session: str, pair: tuple[_Searcher, _Searcher],
              parent_key: bytes, timeout_s: float) -> dict[str, PlanRequest]:
    world = task.scenario.world
    boxes = tuple(Box(name=b.name, lo=b.lo, hi=b.hi) for b in world.boxes)
    cfg = task.config
    common: dict[str, Any] = dict(
        session=session, start=tuple(int(v) for v in task.start_units[:3]),
        goal=tuple(int(v) for v in task.goal_units[:3]), step=cfg.step, k1=cfg.k1, k2=cfg.k2,
        k3=opts.k3, k4=opts.k4, k5=opts.k5, repeat_tolerance=cfg.tolerance, mode=opts.mode,
        meeting=opts.meeting, meeting_rounds=opts.meeting_rounds, lag=opts.lag,
        max_nodes=cfg.max_nodes, timeout_s=timeout_s, floor_clearance=world.floor_clearance,
        boxes=boxes, arm=task.arm.source_text, parent_key=parent_key,
        collision=task.scenario.collision, padding_mm=task.scenario.padding_mm,
        distance=cfg.distance, guide_spacing=cfg.guide_spacing)
    x, y = pair
    return {"X": PlanRequest(role="X", peer=y.id, peer_key=y.key, **common),
            "Y": PlanRequest(role="Y", peer=x.id, peer_key=x.key, **common)}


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


def find_searchers(bus: zenoh.Session, opts: DistributedOptions, presence: Presence, *,
                   exclude: frozenset[str] = frozenset(), timeout_s: float | None = None,
                   later: frozenset[str] = frozenset()) -> tuple[_Searcher, _Searcher]:
    """Two idle searchers not in ``exclude``, in id order; :class:`BusError` when there are
    not two within ``timeout_s`` (default: the find timeout). The idle ones are taken in id
    order, those in ``later`` (just taken by another parent) after the others."""
    prefix_len = len(keys.searchers(opts.prefix)) - 1
    wait = opts.find_timeout_s if timeout_s is None else timeout_s
    end = time.monotonic() + wait
    told = False
    while True:
        ids = sorted((k[prefix_len:] for k in presence.alive() if "/" not in k[prefix_len:]),
                     key=lambda sid: (sid in later, sid))
        idle: list[_Searcher] = []
        # every status asked at once: one searcher slow to answer (or never) delays no other
        asked = [(sid, bus.get(keys.searcher_status(sid, opts.prefix), timeout=STATUS_TIMEOUT_S))
                 for sid in ids if sid not in exclude]
        for sid, replies in asked:
            try:
                status = _answer(keys.searcher_status(sid, opts.prefix), list(replies), STATUS_TIMEOUT_S)
            except (BusError, ProtocolError):
                continue
            # a searcher that cannot authenticate its messages (no key) cannot serve
            if status.state == "idle" and status.searcher == sid and status.key:
                idle.append(_Searcher(sid, status.key))
            if len(idle) == 2:
                x, y = sorted(idle, key=lambda found: found.id)
                opts.notify(f"planning on searchers {x.id} (X) and {y.id} (Y), {opts.mode}…")
                return x, y
        left = end - time.monotonic()
        if not told and left > 0:
            where = ", ".join(opts.bus.connect) or "the bus"
            hint = "the searchers it started are coming up" if opts.spawn else opts.searchers_hint
            opts.notify(f"waiting up to {left:.0f} s for two idle searchers on {where} ({hint})…")
            told = True
        if left <= 0:
            skipped = f", {len(exclude)} left out after a failure" if exclude else ""
            raise BusError(f"found {len(idle)} idle searcher(s) of the 2 needed within {wait:.3g} s "
                           f"(searchers up: {', '.join(sorted(ids)) or 'none'}{skipped})")
        presence.wait(lambda alive: len(alive) > len(ids), timeout=min(left, 0.5))


class Spawned:
    """An embedded router, ``searchers`` searcher subprocesses and, with ``robot``, a robot
    daemon subprocess for that robot id; all stopped on close. With ``secure`` (a folder of
    credentials) the bus is the secure profile's: TLS, a certificate per role, the
    router's access control."""

    def __init__(self, prefix: str, *, robot: str | None = None, secure: str | None = None,
                 searchers: int = 2) -> None:
        self.prefix, self.secure = prefix, secure
        self.endpoint, router = secure_profile.embedded_router(secure, prefix=prefix)
        if secure:  # the children's credentials, judged before they start
            if searchers:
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
        for _ in range(searchers):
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


def plan_distributed(scenario: Scenario, *, arm: ArmModel | None = None, options: PlanOptions | None = None,
                     distributed: DistributedOptions | None = None) -> PlanResult:
    """Plan with two searcher processes over Zenoh (``arm``: the shipped model by default; a
    user's model travels to the searchers in the request). Raises :class:`BusError` when
    the bus cannot run the plan at all (no router, not two idle searchers)."""
    opts = distributed or DistributedOptions()
    task = prepare(scenario, arm=arm, options=options)
    if isinstance(task, PlanResult):
        return task
    spawned = Spawned(opts.prefix, secure=opts.secure) if opts.spawn else None
    if spawned:
        opts.notify(f"started a router on {spawned.endpoint} and two searcher processes")
        opts = replace(opts, bus=spawned.client_options())
    where = ", ".join(opts.bus.connect) or "the endpoints of the bus configuration"
    try:
        bus = open_session(opts.bus, on_wait=lambda: opts.notify(
            f"waiting for the router at {where} (start `ma2k router` there, or use --spawn)…"))
        try:
            return _run(bus, task, opts)
        finally:
            bus.close()
    finally:
        if spawned:
            spawned.close()


@dataclass
class _Attempt:
    """One try of the plan: on which searchers, and how it ended."""

    session: str
    searchers: list[str]
    outcome: str
    blame: list[str] = field(default_factory=list)  # searchers at fault, left out after

    def to_json(self) -> dict[str, Any]:
        return {"session": self.session, "searchers": self.searchers, "outcome": self.outcome}


def _run(bus: zenoh.Session, task: Task, opts: DistributedOptions) -> PlanResult:
    # Two parents may find the same idle searchers at once; the one a searcher refuses as
    # busy gives its claim back (its token goes, so a searcher that did accept it drops the
    # plan) and tries again under a new session after a short random pause, until the find
    # timeout. Which searchers serve a plan is no part of its result, so the randomness
    # costs no repeatability.
    t0 = time.monotonic()
    end = t0 + opts.timeout_s
    find_end = t0 + opts.find_timeout_s
    pause = random.Random()
    attempts: list[_Attempt] = []
    excluded: set[str] = set()
    taken: set[str] = set()  # searchers another parent took from under this one
    while True:
        session = uuid.uuid4().hex[:12]
        left = end - time.monotonic()
        try:
            if left <= 0:
                raise BusError(f"the plan's time limit ({opts.timeout_s:g} s) passed while trying again")
            # a retry looks briefly: when no other pair is idle now, this process plans
            find_s = max(0.5, find_end - time.monotonic()) if not attempts else min(left, RETRY_FIND_S)
            result, attempt = _plan(bus, task, opts, session, exclude=frozenset(excluded), timeout_s=left,
                                    find_s=find_s, later=frozenset(taken))
        except SearcherBusy as exc:
            if time.monotonic() > find_end:
                raise
            # the next try asks the others first: the parents that lost a pair to another
            # spread over the pool instead of all waiting for the same two again
            taken.add(exc.searcher)
            time.sleep(pause.uniform(0.05, 0.3))
            continue
        except RouterLost as exc:
            attempts.append(_Attempt(session, [], f"router lost: {exc}"))
            opts.notify(f"router lost mid-plan; waiting for it to come back (up to "
                        f"{max(0.0, end - time.monotonic()):.0f} s)")
            if not _wait_for_router(bus, end):
                return _give_up(task, attempts, "the router did not come back within the plan's time limit")
            continue
        except SearcherLost as exc:
            attempts.append(_Attempt(session, [], str(exc), [exc.searcher]))
            excluded.add(exc.searcher)
            opts.notify(f"{exc}; trying again on another pair")
            continue
        except BusError as exc:
            if not attempts:
                raise  # nothing was tried: the bus cannot serve this plan at all
            opts.notify(f"no other pair of searchers ({exc}); planning in this process")
            result = bidirectional(task, k3=opts.k3, k4=opts.k4, k5=opts.k5, meeting=opts.meeting,
                                   meeting_rounds=opts.meeting_rounds, lag=opts.lag,
                                   timeout_s=max(0.001, end - time.monotonic()))
            attempts.append(_Attempt("", ["in-process"], result.status.value))
            result.extra.update(attempts=[a.to_json() for a in attempts], fallback="in-process",
                                mode_run="lockstep")
            return result
        attempts.append(attempt)
        if attempt.blame:
            excluded.update(attempt.blame)
            opts.notify(f"{attempt.outcome}; trying again without {', '.join(attempt.blame)}")
            continue
        break
    result.extra["attempts"] = [a.to_json() for a in attempts]
    e = result.extra
    bus.put(keys.result(session, opts.prefix), encode(ResultMessage(
        session=session, status=result.status.value, reason=result.reason[:4096],
        micro_steps=result.micro_steps, nodes_x=int(e.get("nodes_x", 0)), nodes_y=int(e.get("nodes_y", 0)),
        wall_time_s=result.stats.wall_time_s)))
    return result


def _give_up(task: Task, attempts: list[_Attempt], reason: str) -> PlanResult:
    result = task.failed(Status.ABORTED, reason)
    result.extra["attempts"] = [a.to_json() for a in attempts]
    return result


def _routers(bus: zenoh.Session) -> set[str]:
    """The routers this process is linked to now (a restarted router has a new id)."""
    return {str(z) for z in bus.info.routers_zid()}


def _router_changed(bus: zenoh.Session, router: set[str], settle_s: float = 0.5) -> bool:
    """Whether the link to ``router`` is gone, now or within ``settle_s``: a router's end
    shows first as tokens that go and queries that nobody answers, a moment before this
    process's own link says so."""
    end = time.monotonic() + settle_s
    while True:
        if _routers(bus) != router:
            return True
        if time.monotonic() >= end:
            return False
        time.sleep(0.05)


def _router_up(bus: zenoh.Session) -> bool:
    return bool(_routers(bus))


def _wait_for_router(bus: zenoh.Session, end: float) -> bool:
    while time.monotonic() < end:
        if _router_up(bus):
            return True
        time.sleep(0.05)
    return False


def _plan(bus: zenoh.Session, task: Task, opts: DistributedOptions, session: str, *,
          exclude: frozenset[str], timeout_s: float, find_s: float,
          later: frozenset[str] = frozenset()) -> tuple[PlanResult, _Attempt]:
    t0 = time.perf_counter()
    router = _routers(bus)  # when it changes mid-plan, the router was lost (or restarted)
    presence = Presence(bus, keys.searchers(opts.prefix))
    try:
        pair = find_searchers(bus, opts, presence, exclude=exclude, timeout_s=find_s, later=later)
        ids = (pair[0].id, pair[1].id)
        mine = KeyPair()
        shared = {role: mine.session_key(s.key, session, parent_label(role)) for role, s in zip("XY", pair)}

        def authentic(key: str, payload: bytes, attachment: bytes | None) -> bool:
            role = key.rsplit("/", 1)[-1]
            return role in shared and verify(shared[role], payload, attachment)

        def accept(msg: Any) -> str | None:
            if not isinstance(msg, HalfPath) or msg.session != session:
                return "not this session's half path"
            return None

        token = bus.liveliness().declare_token(keys.parent(session, opts.prefix))
        halves = Inbox(bus, f"{keys.session_root(session, opts.prefix)}/half/*", accept=accept,
                       verify=authentic)
        try:
            requests = _requests(task, opts, session, pair, mine.public, timeout_s)
            for role, req in requests.items():  # for recorders: the query itself is not a sample
                bus.put(keys.request(session, role, opts.prefix), encode(req))
            # both at once: each side's set-up overlaps the other's
            pending = [(sid, bus.get(keys.searcher_request(sid, opts.prefix), payload=encode(requests[role]),
                                     timeout=5.0)) for sid, role in zip(ids, ("X", "Y"))]
            for sid, replies in pending:
                try:
                    _answer(keys.searcher_request(sid, opts.prefix), list(replies), 5.0)
                except SearcherBusy as exc:
                    raise SearcherBusy(str(exc), sid) from None
                except BusError as exc:  # no answer, or a refusal of a request we made well
                    if _router_changed(bus, router):
                        raise RouterLost("the link to the router closed") from None
                    raise SearcherLost(f"searcher {sid} did not take the plan: {exc}", sid) from None
            got: dict[str, HalfPath] = {}
            tokens = {keys.searcher_token(sid, opts.prefix): sid for sid in ids}
            by_role = dict(zip("XY", ids))
            end = time.monotonic() + timeout_s + 15.0
            other_by: float | None = None  # once one half is in, when the other must be
            while len(got) < 2:
                msg = halves.get(0.05)
                if isinstance(msg, HalfPath) and msg.role not in got:  # a role's first authentic half
                    got[msg.role] = msg
                    # judged as it comes: a bad one ends the try at once (our token goes,
                    # and with it the partner's search), without waiting for the other
                    problem = _half_problem(task, msg)
                    if problem is not None:
                        sid = by_role[msg.role]
                        why = f"the half path from searcher {sid} ({msg.role}) is refused: {problem}"
                        return task.failed(Status.REJECTED, why), _Attempt(session, list(ids), why, [sid])
                    # an aborted side has stopped its peer too: its half follows at once, if at all
                    other_by = time.monotonic() + (1.0 if msg.status == "aborted" else HALF_GAP_S)
                    continue
                now = time.monotonic()
                if other_by is not None and now > other_by:
                    (missing,) = set("XY") - set(got)
                    why = (f"searcher {by_role[missing]} ({missing}) sent no half path after its peer's "
                           f"({got[next(iter(got))].status})")
                    return task.failed(Status.ABORTED, why), _Attempt(session, list(ids), why, [by_role[missing]])
                lost = [sid for key, sid in tokens.items() if key not in presence.alive()]
                if lost:
                    # when the router goes, every token goes with it: look at our own link first
                    if _router_changed(bus, router):
                        raise RouterLost("the link to the router closed")
                    raise SearcherLost(f"searcher {lost[0]} was lost mid-plan", lost[0])
                if time.monotonic() > end:
                    return (task.failed(Status.ABORTED, "the searchers did not report within the time limit"),
                            _Attempt(session, list(ids), "no report", list(ids)))
        finally:
            halves.close()
            token.undeclare()
    finally:
        presence.close()
    return _join(task, opts, session, ids, got["X"], got["Y"], t0)


def _half_problem(task: Task, half: HalfPath) -> str | None:
    """What is wrong with a solved half path on its own (None for a half that is not
    solved: it carries no path): it must begin at its side's root and be a route the
    search could have made (:func:`~ma2k_bus.planner.route_problem`)."""
    if half.status != "solved":
        return None
    root = task.start_units[:3] if half.role == "X" else task.goal_units[:3]
    return route_problem(task, half.path.astype(np.int64), first=root)


def _join(task: Task, opts: DistributedOptions, session: str, ids: tuple[str, str], hx: HalfPath,
          hy: HalfPath, t0: float) -> tuple[PlanResult, _Attempt]:
    """The plan from the two half paths, checked; the attempt says who is at fault when it
    cannot be used."""
    x, y = side_counts(hx), side_counts(hy)
    extra = {**bidirectional_extra(x=x, y=y, half_x=len(hx.path), half_y=len(hy.path)),
             "rounds": max(hx.rounds, hy.rounds),
             "messages": hx.batches_sent + hy.batches_sent, "bytes": hx.bytes_sent + hy.bytes_sent,
             "k3": opts.k3, "k4": opts.k4, "k5": opts.k5, "mode": opts.mode, "meet": opts.meeting,
             "meeting_rounds": opts.meeting_rounds, "lag": opts.lag,
             "meeting_side": hx.meeting_side, "searchers": list(ids),
             "time_split": {h.role: {"wall_s": h.wall_time_s, "search_s": h.search_s, "send_s": h.send_s,
                                     "wait_s": h.wait_s} for h in (hx, hy)}}
    stats = bidirectional_stats(x, y, path_length=0, step=task.config.step,
                                wall_time_s=time.perf_counter() - t0)
    solved = (hx.status == "solved", hy.status == "solved")
    if solved[0] != solved[1]:  # the two sides end together: one cannot have met alone
        why = (f"the searchers disagree: {ids[0]} (X) says {hx.status}, {ids[1]} (Y) says {hy.status}")
        return task.failed(Status.REJECTED, why, stats), _Attempt(session, list(ids), why, list(ids))
    if not solved[0]:
        bad = hx if hx.status != "solved" else hy
        status = Status(bad.status) if bad.status in {s.value for s in Status} else Status.ABORTED
        result = task.failed(status, f"{bad.role}: {bad.reason}", stats)
        result.extra.update(extra)
        # an abort is a fault of the pair (a peer that never came, a gap), not an outcome
        # of the search: the plan is tried again without them
        aborted = status is Status.ABORTED
        return result, _Attempt(session, list(ids), result.reason if aborted else status.value,
                                list(ids) if aborted else [])
    # each half was checked on its own as it came: now the arc where they meet
    path = join_halves(hx.path.astype(np.int64), hy.path.astype(np.int64))
    meeting = np.vstack([hx.path[-1:], hy.path[-1:]]).astype(np.int64)
    problem = route_problem(task, meeting, first=meeting[0])
    if problem is not None:
        why = f"the half paths of searchers {ids[0]} and {ids[1]} do not meet: {problem}"
        return task.failed(Status.REJECTED, why, stats), _Attempt(session, list(ids), why, list(ids))
    length = len(path) - 1
    stats = replace(stats, path_length=length, cost=float(task.config.step * length))
    result = finish(task, path, stats, extra, origin=f"searchers {ids[0]} (X) and {ids[1]} (Y)", joined=True)
    blame = list(ids) if result.status is Status.REJECTED else []
    return result, _Attempt(session, list(ids), result.status.value if not blame else result.reason, blame)
