"""``ma2k searcher``: a long-running searcher process on the bus.

It announces itself with a liveliness token, answers its status, and takes plan requests
on a queryable (each accepted or refused with an :class:`~ma2k_bus.proto.Error` naming
the parameter). A plan runs in a worker thread: the role's
:class:`~ma2k_bus.search.bidirectional.Searcher` exchanging node batches with the peer
searcher, then the half path to the parent. It serves plan after plan.

The exchange protocol (docs/DISTRIBUTED.md):

- before the first batch each side declares its session *ready* token and waits for the
  peer's, so no batch is published before its subscriber exists;
- round r: (lockstep) wait for the peer's nodes of round r − lag — (free) take whatever
  batches have arrived — re-evaluate OPEN, run up to K5 expansions, publish its nodes
  (lockstep: held until a batch holds :func:`group_rounds` rounds, one round at lag 1);
- a side that ends publishes a Termination (if it met the other tree) and then its last
  batch with its status; on the peer's last batch a side stops, publishes its own last
  batch, and both agree on the meeting (X's when both met in the same round);
- each sends its half path (root → its node of the meeting) to the parent.

Every batch and termination carries a tag under the key the two searchers share for the
session, and the half path one under the key this searcher shares with the parent
(:mod:`ma2k_bus.proto.auth`); a message on the session's keys without a valid tag is
dropped and counted, whatever it says. A request without the keys is refused.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from ma2k_bus.arm.model import arm_from_dict, load_arm
from ma2k_bus.bus import Drops, Inbox, Presence, publisher
from ma2k_bus.errors import ConfigError, Ma2kError
from ma2k_bus.proto import (Announce, Error, HalfPath, Message, NodeBatch, PlanRequest, ProtocolError,
                            Termination, decode, encode, keys)
from ma2k_bus.proto.messages import encode_batch
from ma2k_bus.proto.auth import PEERS, KeyPair, parent_label, tag, verify
from ma2k_bus.search import SearchConfig, Status
from ma2k_bus.search.bidirectional import BiConfig, Meeting, Searcher, X, Y, stop_round, winner
from ma2k_bus.search.bidirectional import NodeBatch as CoreBatch
from ma2k_bus.world.collision import CertifiedMotionValidator, WholeArmModel, WristCentreModel
from ma2k_bus.world.geometry import Box, World

log = logging.getLogger("ma2k.searcher")

#: How often a searching side looks whether its peer and its parent are still up (a look
#: at every round cost more than a round of a few expansions; a wait looks at every slice).
LOOK_EVERY_S = 0.02
#: How long a side waits for the peer's last batch and termination once it has ended.
ENDGAME_S = 10.0
#: How long a searcher that accepted a request waits to see the parent's token.
PARENT_GRACE_S = 2.0
#: How long it waits for its peer to be ready (both got their requests at once).
PEER_GRACE_S = 3.0
_SLICE_S = 0.05


class PeerLost(Exception):
    """The peer searcher or the parent disappeared, or the plan's deadline passed."""


@dataclass
class _Outcome:
    status: str
    reason: str
    meeting: Meeting | None


def _collision_model(req: PlanRequest) -> tuple[WristCentreModel | WholeArmModel, CertifiedMotionValidator]:
    if req.arm:
        import tomllib
        try:
            data = tomllib.loads(req.arm)
        except tomllib.TOMLDecodeError as exc:
            raise ProtocolError(f"arm is not a TOML arm model: {str(exc)[:200]}", field="arm") from None
        arm = arm_from_dict(data, source="request.arm")
    else:
        arm = load_arm()
    world = World(boxes=tuple(Box(name=b.name, lo=b.lo, hi=b.hi) for b in req.boxes),
                  floor_clearance=req.floor_clearance)
    states: WristCentreModel | WholeArmModel
    if req.collision == "whole-arm":
        try:
            states = WholeArmModel(arm, world, padding_mm=req.padding_mm)
        except ConfigError as exc:
            raise ProtocolError(f"collision: {exc}", field="collision") from None
    else:
        states = WristCentreModel(arm, world)
    return states, CertifiedMotionValidator(states)


def searcher_for(req: PlanRequest,
                 model: tuple[WristCentreModel | WholeArmModel, CertifiedMotionValidator] | None = None) -> Searcher:
    """The search core a request asks for (its role, its parameters, its world);
    ``model`` is the request's collision model when it is already built."""
    states, motions = model if model is not None else _collision_model(req)
    cfg = BiConfig(search=SearchConfig(step=req.step, k1=req.k1, k2=req.k2,
                                       repeat_tolerance=req.repeat_tolerance, max_nodes=req.max_nodes,
                                       distance=req.distance, guide_spacing=req.guide_spacing),
                   k3=req.k3, k4=req.k4, k5=req.k5, meeting=req.meeting, meeting_rounds=req.meeting_rounds,
                   lag=req.lag)
    root, target = (req.start, req.goal) if req.role == X else (req.goal, req.start)
    return Searcher(req.role, root, target, cfg, states)


def group_rounds(lag: int) -> int:
    """How many rounds' nodes a lockstep side with lag ``lag`` sends in one batch: half
    the lag (at least one). A side waits for the peer's round r − lag, which a batch of
    g rounds brings at most g − 1 rounds after it was searched: with g ≤ lag neither side
    can wait for the other at once, and half the lag keeps half of the slack the lag
    gives for the batches' trips (measured in docs/DISTRIBUTED.md)."""
    return max(1, lag // 2)


@dataclass(frozen=True)
class PeerRound:
    """The peer's nodes of one round, as a batch brought them."""

    seq: int
    coords: np.ndarray
    g: np.ndarray
    met: int  # the peer's first meeting, when it was in this round or before (else -1)
    status: str  # the batch's status, in its last round (else "")

    @property
    def final(self) -> bool:
        return self.status != ""

    @staticmethod
    def of(batch: NodeBatch) -> list[PeerRound]:
        parts = batch.round_nodes()
        last = len(parts) - 1
        return [PeerRound(seq=batch.seq + i, coords=c, g=g,
                          met=batch.met if 0 <= batch.met <= batch.seq + i else -1,
                          status=batch.status if i == last else "")
                for i, (c, g) in enumerate(parts)]


class PlanRun:
    """One plan, one role, on one bus session (the worker thread's body)."""

    def __init__(self, bus: zenoh.Session, req: PlanRequest, prefix: str, on_drop: Any, *,
                 to_peer: bytes, to_parent: bytes,
                 model: tuple[WristCentreModel | WholeArmModel, CertifiedMotionValidator] | None = None) -> None:
        """``to_peer`` and ``to_parent`` are the session keys this searcher shares with its
        peer and with the parent (:mod:`ma2k_bus.proto.auth`)."""
        self.bus, self.req, self.prefix = bus, req, prefix
        self.model = model
        self._to_peer, self._to_parent = to_peer, to_parent
        self.role = req.role
        self.peer_role = Y if req.role == X else X
        self.t0 = time.perf_counter()
        self.deadline = time.monotonic() + req.timeout_s
        s = req.session
        accept = self._accept
        from_peer = lambda key, payload, attachment: verify(to_peer, payload, attachment)  # noqa: E731
        self.batches = Inbox(bus, keys.batch(s, self.peer_role, prefix), accept=accept, on_drop=on_drop,
                             verify=from_peer)
        self.terms = Inbox(bus, keys.term(s, self.peer_role, prefix), accept=accept, on_drop=on_drop,
                           verify=from_peer)
        self._on_drop = on_drop
        self.pub_batch = publisher(bus, keys.batch(s, self.role, prefix))
        self.pub_term = publisher(bus, keys.term(s, self.role, prefix))
        self.pub_half = publisher(bus, keys.half(s, self.role, prefix))
        self.presence = Presence(bus, f"{keys.session_root(s, prefix)}/**")
        self.ready_token = bus.liveliness().declare_token(keys.ready(s, self.role, prefix))
        self.peer_ready = keys.ready(s, self.peer_role, prefix)
        self.parent_key = keys.parent(s, prefix)
        # the parent's token may reach us a moment after its request did; a request with
        # no parent behind it (anyone may send one on an open bus) holds us no longer
        self._parent_grace = time.monotonic() + PARENT_GRACE_S
        self._parent_seen = False
        self.batches_sent = 0
        self.bytes_sent = 0
        # where the time went: its search (its tree and guide grid, its rounds and taking in the
        # peer's batches), sending its batches, waiting for the peer's
        self.search_s = self.send_s = self.wait_s = 0.0
        self._next_look = 0.0  # when a round next looks whether the peer and the parent are up
        self.seq = 0  # the round of the next own round's nodes, and of the peer's expected
        self.expect = 0
        # a lockstep with lag D sends the nodes of group_rounds(D) rounds in one batch
        self.group = group_rounds(req.lag) if req.mode == "lockstep" else 1
        self._held: list[CoreBatch] = []
        self._rounds_in: deque[PeerRound] = deque()
        self._lo: np.ndarray | None = None
        self._hi: np.ndarray | None = None

    def _accept(self, msg: Message) -> str | None:
        if getattr(msg, "session", None) != self.req.session:
            return "message for another session"
        if getattr(msg, "role", None) != self.peer_role:
            return "message from the wrong role"
        return None

    def close(self) -> None:
        for thing in (self.batches, self.terms, self.presence):
            thing.close()
        for pub in (self.pub_batch, self.pub_term, self.pub_half):
            pub.undeclare()
        self.ready_token.undeclare()

    # --- waiting with eyes open ---------------------------------------------------------
    def _check_alive(self, *, peer: bool = True) -> None:
        alive = self.presence.alive()
        if self.parent_key in alive:
            self._parent_seen = True
        elif self._parent_seen or time.monotonic() > self._parent_grace:
            raise PeerLost("the parent disappeared")
        if peer and self.peer_ready not in alive:
            raise PeerLost(f"searcher {self.peer_role} disappeared")
        if time.monotonic() > self.deadline + ENDGAME_S:  # the search itself ends at the deadline
            raise PeerLost("the plan's time limit passed long ago and the peer did not end")

    def _next_batch(self, *, wait: bool) -> PeerRound | None:
        """The peer's next round in sequence; with ``wait`` block for it."""
        t0 = time.perf_counter()
        try:
            return self._next_batch_in(wait=wait)
        finally:
            self.wait_s += time.perf_counter() - t0

    def _next_batch_in(self, *, wait: bool) -> PeerRound | None:
        while not self._rounds_in:
            msg = self.batches.get(_SLICE_S) if wait else self.batches.poll()
            if msg is None:
                if not wait:
                    return None
                self._check_alive()
                continue
            assert isinstance(msg, NodeBatch)
            if msg.seq < self.expect:  # an authentic batch again (a replay): nothing new
                self._on_drop(keys.batch(self.req.session, self.peer_role, self.prefix),
                              f"duplicate: batch {msg.seq} again (expected {self.expect})")
                continue
            if msg.seq != self.expect:
                raise PeerLost(f"batch sequence gap: expected {self.expect}, got {msg.seq}")
            self.expect += msg.rounds
            self._rounds_in.extend(PeerRound.of(msg))
        return self._rounds_in.popleft()

    def _publish(self, pub: zenoh.Publisher, msg: Message, key: bytes) -> None:
        self._put(pub, encode(msg), key)

    def _put(self, pub: zenoh.Publisher, data: bytes, key: bytes) -> None:
        pub.put(data, attachment=tag(key, data))
        self.bytes_sent += len(data)

    def _send_batch(self, core: Searcher, status: str = "") -> None:
        """This round's nodes to the peer: held until :attr:`group` rounds are, or this
        is the last (``status``), then sent as one batch."""
        t0 = time.perf_counter()
        batch = core.take_batch()
        self._held.append(batch)
        if status or len(self._held) >= self.group:
            self._flush(core, status)
        self.send_s += time.perf_counter() - t0

    def _flush(self, core: Searcher, status: str) -> None:
        held, self._held = self._held, []
        if len(held) == 1:
            coords, g, counts = held[0].coords, held[0].g, ()
        else:
            coords = np.concatenate([b.coords for b in held])
            g = np.concatenate([b.g for b in held])
            counts = tuple(len(b) for b in held)
        if len(coords):  # the bounds of the tree so far, kept up to date batch by batch
            lo, hi = coords.min(axis=0), coords.max(axis=0)
            self._lo = np.minimum(self._lo, lo) if self._lo is not None else lo
            self._hi = np.maximum(self._hi, hi) if self._hi is not None else hi
        lo = tuple(int(v) for v in self._lo) if self._lo is not None else (0, 0, 0)
        hi = tuple(int(v) for v in self._hi) if self._hi is not None else (0, 0, 0)
        # the wire bytes straight from the arrays (no message object per round)
        data = encode_batch(session=self.req.session, role=self.role, seq=self.seq, expansions=core.expanded,
                            coords=coords, g=g, frontier_lo=lo, frontier_hi=hi,  # type: ignore[arg-type]
                            status=status, met=core.first_met if self.req.meeting == "best" else -1,
                            counts=counts)
        self._put(self.pub_batch, data, self._to_peer)
        self.seq += len(held)
        self.batches_sent += 1

    # --- the plan -----------------------------------------------------------------------
    def run(self) -> None:
        req = self.req
        core: Searcher | None = None
        try:
            t0 = time.perf_counter()
            core = searcher_for(req, self.model)
            self.search_s += time.perf_counter() - t0  # its tree and guide grid are its search's work
            guide = core.guide_info()
            if guide is not None and not guide["sees_target"]:
                log.warning("session %s: the guide grid (spacing %d) sees no route to %s's target; "
                            "this side orders its nodes by the straight distance", req.session,
                            guide["spacing"], req.role)
            # wait for the peer's ready token; give up with the parent, or when the peer does
            # not come (a request naming a peer that never asked for us holds us no longer)
            peer_end = time.monotonic() + PEER_GRACE_S
            while not self.presence.wait(lambda alive: self.peer_ready in alive, timeout=_SLICE_S):
                self._check_alive(peer=False)
                if time.monotonic() > peer_end:
                    raise PeerLost(f"searcher {self.req.peer} ({self.peer_role}) never became ready "
                                   f"within {PEER_GRACE_S:g} s")
            outcome = self._search(core)
        except PeerLost as exc:
            outcome = _Outcome("aborted", str(exc), None)
        except Ma2kError as exc:
            outcome = _Outcome("aborted", f"bad plan: {exc}", None)
        self._report(core, outcome)

    def _search(self, core: Searcher) -> _Outcome:
        """The rounds, as :func:`~ma2k_bus.search.kernel.lockstep` runs them in one process:
        round r takes in the peer's nodes of round r − lag (free-running: whatever has
        arrived); a side stops before round r when that batch is the peer's last, or (meeting
        "best") when r is past the stop round of the earliest first meeting it knows of; it
        ends in a round when it meets (meeting "first"), runs out of nodes or of time."""
        req = self.req
        lockstep = req.mode == "lockstep"
        best = req.meeting == "best"
        mine: Status | None = None
        peer_last: PeerRound | None = None
        peer_met = -1
        r = 0
        while True:
            due = r - req.lag if lockstep else r - 1
            if due >= 0:  # take in what the peer sent
                got: list[PeerRound] = []
                while True:
                    batch = self._next_batch(wait=lockstep)
                    if batch is None:
                        break
                    got.append(batch)
                    if batch.met >= 0 and peer_met < 0:
                        peer_met = batch.met
                    if batch.final:
                        peer_last = batch
                        break
                    if lockstep:
                        break
                t0 = time.perf_counter()
                if got:  # several at once (free-running) as one: the same nearest nodes, one reorder
                    core.receive(CoreBatch(np.concatenate([b.coords for b in got]),
                                           np.concatenate([b.g for b in got])))
                self.search_s += time.perf_counter() - t0
                if peer_last is not None:
                    break
            if best:
                known = [m for m in (core.first_met, peer_met) if m >= 0]
                if known and r > stop_round(min(known), req.meeting_rounds, req.lag):
                    break
            if time.monotonic() >= self._next_look:  # between rounds, not at every one
                self._check_alive()
                self._next_look = time.monotonic() + LOOK_EVERY_S
            t0 = time.perf_counter()
            mine = core.run_round()
            self.search_s += time.perf_counter() - t0
            if mine is None and time.monotonic() > self.deadline:
                mine = Status.TIME_LIMIT  # ends like a node limit: the last batch says so
            if mine is not None:
                break
            self._send_batch(core)
            r += 1
        meeting: Meeting | None = None
        if best:
            meeting = core.best_meeting()
        elif mine is Status.SOLVED:
            meeting = core.meeting
        if meeting is not None:
            self._publish(self.pub_term, Termination(session=req.session, role=self.role, own=meeting.own,
                                                     theirs=meeting.opposite, round=meeting.round,
                                                     cost=meeting.cost), self._to_peer)
        if meeting is not None:
            status = "solved"
        elif mine is not None and mine is not Status.SOLVED:
            status = mine.value
        else:
            status = "stopped"
        self._send_batch(core, status)  # its last batch: the nodes of its last round, if it ran one
        while peer_last is None:  # wait for the peer's last batch
            batch = self._next_batch(wait=True)
            assert batch is not None
            if batch.final:
                peer_last = batch
        theirs = None
        if peer_last.status == "solved":
            end = time.monotonic() + ENDGAME_S
            while theirs is None:
                msg = self.terms.get(_SLICE_S)
                if msg is not None:
                    theirs = msg
                elif time.monotonic() > end:
                    raise PeerLost("the peer said it met our tree but sent no termination")
        return self._agree(meeting, mine, theirs, peer_last.status)

    def _agree(self, own: Meeting | None, mine: Status | None, theirs: Message | None,
               peer_status: str) -> _Outcome:
        other = None
        if isinstance(theirs, Termination):
            other = Meeting(side=self.peer_role, own=theirs.own, opposite=theirs.theirs,
                            round=theirs.round, cost=theirs.cost)
        x, y = (own, other) if self.role == X else (other, own)
        chosen = winner(self.req.meeting, x, y)
        if chosen is not None:
            return _Outcome("solved", "", chosen)
        status = mine.value if mine is not None else peer_status
        return _Outcome(status, f"{status} (X and Y searched without meeting)", None)

    def _report(self, core: Searcher | None, outcome: _Outcome) -> None:
        path = np.zeros((0, 3), dtype=np.int32)
        m = outcome.meeting
        status, reason = outcome.status, outcome.reason
        if m is not None and core is not None:
            node = m.own if m.side == self.role else m.opposite
            try:
                path = core.half_path(node).astype(np.int32)
            except Ma2kError as exc:
                status, reason = "aborted", f"the meeting node is not in this tree: {exc}"
        counts = core.stats(None, 0.0) if core is not None else None
        msg = HalfPath(session=self.req.session, role=self.role, status=status, reason=reason[:4096], path=path,
                       meeting_own=m.own if m else None, meeting_theirs=m.opposite if m else None,
                       meeting_side=m.side if m else None,
                       nodes_generated=core.generated if core else 0,
                       nodes_expanded=core.expanded if core else 0,
                       rounds=core.rounds_run if core else 0, batches_sent=self.batches_sent,
                       bytes_sent=self.bytes_sent, wall_time_s=time.perf_counter() - self.t0,
                       nodes_stored=counts.nodes_stored if counts else 0, repeats=counts.repeats if counts else 0,
                       redirects=counts.redirects if counts else 0,
                       revised_descendants=counts.revised_descendants if counts else 0,
                       search_s=self.search_s, send_s=self.send_s, wait_s=self.wait_s)
        try:
            self._publish(self.pub_half, msg, self._to_parent)
        except Exception as exc:  # the bus may be going away with the parent
            log.warning("could not send the half path: %s", exc)



class SearcherIdTaken(Ma2kError):
    """Another running searcher already has this id (two would answer the same requests)."""


class SearcherService:
    """The searcher process's body: token, status and request queryables, worker thread."""

    def __init__(self, bus: zenoh.Session, *, searcher_id: str | None = None,
                 prefix: str = keys.DEFAULT_PREFIX) -> None:
        self.bus = bus
        self.id = searcher_id or f"searcher-{uuid.uuid4().hex[:8]}"
        self.prefix = prefix
        if list(bus.liveliness().get(keys.searcher_token(self.id, prefix), timeout=1.0)):
            raise SearcherIdTaken(f"searcher {self.id} is already running on this bus; give this one "
                                  "another --id")
        self._lock = threading.Lock()
        self._worker: threading.Thread | None = None
        self.session = ""
        self.plans_served = 0
        self._drops = Drops(log, "message")
        self.keys = KeyPair()  # this process's: its public half is in every Announce
        self._closed = False
        self._status_q = bus.declare_queryable(keys.searcher_status(self.id, prefix), self._on_status)
        self._request_q = bus.declare_queryable(keys.searcher_request(self.id, prefix), self._on_request)
        # declared last: once the token is seen, the queryables answer
        self._token = bus.liveliness().declare_token(keys.searcher_token(self.id, prefix))

    @property
    def dropped(self) -> int:
        return self._drops.count

    def _drop(self, key: str, why: str) -> None:
        self._drops(key, why)

    def announce(self) -> Announce:
        with self._lock:
            return self._announce(self._worker is not None and self._worker.is_alive())

    def _announce(self, busy: bool) -> Announce:  # with the lock held
        return Announce(searcher=self.id, state="busy" if busy else "idle",
                        session=self.session if busy else "", plans_served=self.plans_served,
                        dropped=self.dropped, key=self.keys.public)

    def _on_status(self, query: zenoh.Query) -> None:
        query.reply(query.key_expr, encode(self.announce()))

    def _refuse(self, query: zenoh.Query, session: str, code: str, message: str, parameter: str = "") -> None:
        query.reply_err(encode(Error(session=session[:64], code=code, message=message[:400],
                                     parameter=parameter[:64])))

    def _on_request(self, query: zenoh.Query) -> None:
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            req = decode(payload)
        except ProtocolError as exc:
            self._drop(str(query.key_expr), str(exc))
            return self._refuse(query, "", "bad-request", str(exc), exc.field or "")
        if not isinstance(req, PlanRequest):
            self._drop(str(query.key_expr), f"not a plan request: {type(req).__name__}")
            return self._refuse(query, "", "bad-request", "expected a plan request")
        if not req.parent_key or not req.peer_key:
            self._drop(str(query.key_expr), "a plan request without session keys")
            return self._refuse(query, req.session, "bad-request", "the request carries no session keys "
                                "(parent_key, peer_key): this searcher needs protocol version 2 or later", "parent_key")
        try:
            to_parent = self.keys.session_key(req.parent_key, req.session, parent_label(req.role))
            to_peer = self.keys.session_key(req.peer_key, req.session, PEERS)
        except ValueError:
            return self._refuse(query, req.session, "bad-request", "a session key is not a valid public key",
                                "peer_key")
        try:
            model = _collision_model(req)  # checks the arm and the world; the plan uses it
        except ProtocolError as exc:
            return self._refuse(query, req.session, "bad-request", str(exc), exc.field or "arm")
        except Ma2kError as exc:
            return self._refuse(query, req.session, "bad-request", str(exc), "arm")
        except Exception as exc:  # the TOML reader's own limits (a deeply nested value: RecursionError)
            self._drop(str(query.key_expr), f"arm: unreadable: {type(exc).__name__}")
            return self._refuse(query, req.session, "bad-request",
                                f"arm is not a TOML arm model that can be read ({type(exc).__name__})", "arm")
        with self._lock:
            if self._closed:
                return self._refuse(query, req.session, "closing", "the searcher is stopping")
            if self._worker is not None and self._worker.is_alive():
                return self._refuse(query, req.session, "busy", f"serving session {self.session}")
            run = PlanRun(self.bus, req, self.prefix, self._drop, to_peer=to_peer, to_parent=to_parent,
                          model=model)
            self.session = req.session
            self._worker = threading.Thread(target=self._serve, args=(run,), name=f"plan-{req.session}",
                                            daemon=True)
            # answer first: once started, the worker holds the interpreter for its set-up
            query.reply(query.key_expr, encode(self._announce(busy=True)))
            self._worker.start()

    def _serve(self, run: PlanRun) -> None:
        try:
            run.run()
        except Exception:  # a defect: log it, keep serving
            log.exception("plan %s failed", run.req.session)
        finally:
            run.close()
            with self._lock:
                self.plans_served += 1

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            worker = self._worker
        self._token.undeclare()
        self._request_q.undeclare()
        self._status_q.undeclare()
        if worker is not None:
            worker.join(timeout=5.0)

    def __enter__(self) -> SearcherService:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
