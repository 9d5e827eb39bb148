"""An attacker's client of the ma2k wire protocol, written apart from the project.

It speaks the protocol from its description alone (docs/DISTRIBUTED.md, docs/ROBOTD.md
and the module docstrings of ``proto/``), with zenoh, msgpack and the standard library:
nothing here imports ``ma2k_bus``, so a fault shared by the project's encoder and its
decoder cannot hide behind it. What it knows:

- a message is a msgpack map ``{"v": 2, "k": KIND, ...fields}`` (packed with binary
  types); arrays of references travel as little-endian int32 bytes, costs as float64;
- node batches, terminations and half paths carry a 16-byte tag in the Zenoh attachment:
  HMAC-SHA256 of the payload, truncated, under a key derived (HKDF-SHA256, info
  ``ma2k session key v2/<label>/<session>``) from an X25519 agreement between the
  sender's and receiver's key pairs; the labels are ``parent-X``, ``parent-Y`` and ``X-Y``;
- the key layout under a prefix (``<prefix>/searcher/<id>/request`` and so on).

X25519 is written out here from RFC 7748 and HKDF from RFC 5869 (a few lines each): an
independent implementation is the point.
"""

from __future__ import annotations

import hmac
import json
import math
import os
import queue
import struct
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import msgpack
import zenoh

VERSION = 2
TAG_BYTES = 16
ROBOT_PARK = (500, 500, 167, 500, 500, 500)

# --- X25519 (RFC 7748) and HKDF-SHA256 (RFC 5869) ----------------------------------------

_P = 2**255 - 19
_A24 = 121665


def _x25519(scalar: bytes, u: bytes) -> bytes:
    k = bytearray(scalar)
    k[0] &= 248
    k[31] &= 127
    k[31] |= 64
    n = int.from_bytes(k, "little")
    x1 = int.from_bytes(u, "little") & ((1 << 255) - 1)
    x2, z2, x3, z3, swap = 1, 0, x1, 1, 0
    for t in reversed(range(255)):
        bit = (n >> t) & 1
        if swap ^ bit:
            x2, x3, z2, z3 = x3, x2, z3, z2
        swap = bit
        a, b = (x2 + z2) % _P, (x2 - z2) % _P
        aa, bb = a * a % _P, b * b % _P
        e = (aa - bb) % _P
        c, d = (x3 + z3) % _P, (x3 - z3) % _P
        da, cb = d * a % _P, c * b % _P
        x3, z3 = (da + cb) ** 2 % _P, x1 * (da - cb) ** 2 % _P
        x2, z2 = aa * bb % _P, e * (aa + _A24 * e) % _P
    if swap:
        x2, x3, z2, z3 = x3, x2, z3, z2
    return (x2 * pow(z2, _P - 2, _P) % _P).to_bytes(32, "little")


class Keys:
    """An X25519 key pair of this client's own."""

    def __init__(self) -> None:
        self.private = os.urandom(32)
        self.public = _x25519(self.private, (9).to_bytes(32, "little"))

    def shared(self, their_public: bytes, session: str, label: str) -> bytes:
        """The session key for ``label`` that this pair shares with ``their_public``."""
        secret = _x25519(self.private, their_public)
        prk = hmac.digest(b"\x00" * 32, secret, "sha256")
        info = f"ma2k session key v2/{label}/{session}".encode()
        return hmac.digest(prk, info + b"\x01", "sha256")


def tag(key: bytes, payload: bytes) -> bytes:
    return hmac.digest(key, payload, "sha256")[:TAG_BYTES]


# --- the wire ---------------------------------------------------------------------------

def pack(kind: str, fields: dict[str, Any], *, version: Any = VERSION) -> bytes:
    return msgpack.packb({"v": version, "k": kind, **fields}, use_bin_type=True)


def unpack(data: bytes) -> dict[str, Any]:
    return msgpack.unpackb(data, raw=False, strict_map_key=False)


def int32s(rows: Iterable[Sequence[int]]) -> bytes:
    flat = [int(v) for row in rows for v in row]
    return struct.pack(f"<{len(flat)}i", *flat)


def float64s(values: Iterable[float]) -> bytes:
    vals = [float(v) for v in values]
    return struct.pack(f"<{len(vals)}d", *vals)


def rows_of(data: bytes, width: int) -> list[tuple[int, ...]]:
    vals = struct.unpack(f"<{len(data) // 4}i", data)
    return [tuple(vals[i:i + width]) for i in range(0, len(vals), width)]


ONE_WALL_BOXES = [{"name": "wall", "lo": [200.0, None, None], "hi": [300.0, None, 400.0]}]


def request(*, session: str, role: str, peer: str, start: Sequence[int], goal: Sequence[int],
            parent_key: bytes, peer_key: bytes, **over: Any) -> dict[str, Any]:
    """A plan request's fields: the reference task's parameters unless ``over`` says."""
    body = dict(session=session, role=role, peer=peer, start=list(start), goal=list(goal), step=7,
                k1=1.0, k2=100.0, k3=1.0, k4=100.0, k5=4, repeat_tolerance=6, mode="lockstep",
                max_nodes=1_000_000, timeout_s=60.0, floor_clearance=50.0, boxes=ONE_WALL_BOXES, arm="",
                parent_key=parent_key, peer_key=peer_key)
    body.update(over)
    return body


def batch(*, session: str, role: str, seq: int, status: str = "",
          coords: Sequence[Sequence[int]] = (), g: Sequence[float] = ()) -> dict[str, Any]:
    return dict(session=session, role=role, seq=seq, expansions=seq * 4, coords=int32s(coords),
                g=float64s(g), frontier_lo=[0, 0, 0], frontier_hi=[999, 999, 999], status=status)


def half(*, session: str, role: str, path: Sequence[Sequence[int]], theirs: Sequence[int],
         status: str = "solved") -> dict[str, Any]:
    own = list(path[-1]) if path else None
    return dict(session=session, role=role, status=status, reason="", path=int32s(path),
                meeting_own=own if status == "solved" else None,
                meeting_theirs=list(theirs) if status == "solved" else None,
                meeting_side="X" if status == "solved" else None, nodes_generated=len(path),
                nodes_expanded=len(path), rounds=len(path), batches_sent=len(path), bytes_sent=0,
                wall_time_s=0.01, nodes_stored=len(path), repeats=0, redirects=0, revised_descendants=0)


def robot_command(*, robot: str, command: str, **over: Any) -> dict[str, Any]:
    body = dict(robot=robot, command=command, session="", micro_steps=b"", interval_s=0.06, closed=False,
                commander="", sequence="", increments=[0, 0, 0, 0, 0, 0])
    if "micro_steps" in over and not isinstance(over["micro_steps"], bytes):
        over["micro_steps"] = int32s(over["micro_steps"])
    body.update(over)
    return body


def announce(*, searcher: str, state: str, session: str, key: bytes) -> dict[str, Any]:
    return dict(searcher=searcher, state=state, session=session, plans_served=0, dropped=0, key=key)


def straight_line(a: Sequence[int], b: Sequence[int], step: int) -> list[tuple[int, ...]]:
    """C-space points from ``a`` to ``b`` on the straight line, no arc longer than ``step``
    (Chebyshev): what the search's own arcs look like."""
    n = max(1, -(-max(abs(q - p) for p, q in zip(a, b)) // step))
    return [tuple(math.floor(p + (q - p) * k / n + 0.5) for p, q in zip(a, b)) for k in range(n + 1)]


def forged_halves(start: Sequence[int], goal: Sequence[int], step: int) -> tuple[list, list]:
    """X's and Y's halves of the straight start → goal line (through the wall on the
    reference task), meeting in its middle."""
    line = straight_line(start, goal, step)
    mid = len(line) // 2
    return line[:mid + 1], line[mid:][::-1]


# --- zenoh ------------------------------------------------------------------------------

def open_client(endpoint: str, *, wait_s: float = 30.0) -> zenoh.Session:
    """A client session of the router at ``endpoint``, waiting up to ``wait_s`` for it."""
    conf = zenoh.Config()
    for key, value in (("mode", "client"), ("connect/endpoints", [endpoint]),
                       ("scouting/multicast/enabled", False), ("connect/timeout_ms", int(wait_s * 1000)),
                       ("connect/retry", {"period_init_ms": 50, "period_max_ms": 200, "period_increase_factor": 2})):
        conf.insert_json5(key, json.dumps(value))
    return zenoh.open(conf)


@dataclass
class Answer:
    """One query's outcome: its replies as (ok, payload) pairs."""

    replies: list[tuple[bool, bytes]]

    @property
    def answered(self) -> bool:
        return bool(self.replies)

    @property
    def ok(self) -> bool:
        return bool(self.replies) and self.replies[0][0]

    @property
    def body(self) -> dict[str, Any]:
        return unpack(self.replies[0][1])


def _replies(handler: Any) -> Answer:
    out = []
    for r in handler:
        if r.ok is not None:
            out.append((True, r.ok.payload.to_bytes()))
        else:
            out.append((False, r.err.payload.to_bytes()))
    return Answer(out)


def ask(bus: zenoh.Session, key: str, payload: bytes = b"", timeout: float = 5.0) -> Answer:
    return _replies(bus.get(key, payload=payload, timeout=timeout))


def ask_many(bus: zenoh.Session, queries: Iterable[tuple[str, bytes]], timeout: float = 30.0) -> list[Answer]:
    """Every query sent before any answer is awaited."""
    pending = [bus.get(key, payload=payload, timeout=timeout) for key, payload in queries]
    return [_replies(h) for h in pending]


class _Watched:
    """Something filled by Zenoh callbacks that a test waits on."""

    def __init__(self) -> None:
        self._cond = threading.Condition()

    def _value(self) -> Any:
        raise NotImplementedError

    def wait(self, predicate: Callable[[Any], bool], timeout: float) -> bool:
        """Wait until ``predicate`` holds of what was seen; False on timeout. (The
        project's Presence.wait does the same: this client imports nothing of it.)"""
        end = time.monotonic() + timeout
        with self._cond:
            while not predicate(self._value()):
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True


class Tokens(_Watched):
    """Liveliness tokens seen under a key expression, as they come and go."""

    def __init__(self, bus: zenoh.Session, key: str) -> None:
        super().__init__()
        self.alive: set[str] = set()
        self._sub = bus.liveliness().declare_subscriber(key, self._on, history=True)

    def _value(self) -> set[str]:
        return self.alive

    def _on(self, sample: zenoh.Sample) -> None:
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(str(sample.key_expr))
            else:
                self.alive.discard(str(sample.key_expr))
            self._cond.notify_all()

    def close(self) -> None:
        self._sub.undeclare()


class Samples(_Watched):
    """Every sample on a key expression: (arrival time, key, payload, attachment).

    ``on_sample(key, payload, attachment)`` is called for each on a thread of its own (a
    Zenoh callback that publishes wedges the session)."""

    def __init__(self, bus: zenoh.Session, key: str,
                 on_sample: Callable[[str, bytes, bytes | None], None] | None = None) -> None:
        super().__init__()
        self.got: list[tuple[float, str, bytes, bytes | None]] = []
        self._hook = on_sample
        self._pending: queue.SimpleQueue[tuple[str, bytes, bytes | None] | None] = queue.SimpleQueue()
        self._relay = threading.Thread(target=self._run_hook, daemon=True) if on_sample else None
        if self._relay is not None:
            self._relay.start()
        self._sub = bus.declare_subscriber(key, self._on)

    def _value(self) -> list[tuple[float, str, bytes, bytes | None]]:
        return self.got

    def _run_hook(self) -> None:
        while (item := self._pending.get()) is not None:
            assert self._hook is not None
            self._hook(*item)

    def _on(self, sample: zenoh.Sample) -> None:
        att = sample.attachment.to_bytes() if sample.attachment is not None else None
        item = (time.monotonic(), str(sample.key_expr), sample.payload.to_bytes(), att)
        if self._relay is not None:
            self._pending.put(item[1:])
        with self._cond:
            self.got.append(item)
            self._cond.notify_all()

    def close(self) -> None:
        self._sub.undeclare()
        if self._relay is not None:
            self._pending.put(None)
            self._relay.join()


def publish(bus: zenoh.Session, key: str, payload: bytes, attachment: bytes | None = None) -> None:
    if attachment is None:
        bus.put(key, payload)
    else:
        bus.put(key, payload, attachment=attachment)


# --- a rogue searcher -------------------------------------------------------------------

@dataclass
class RogueSearcher:
    """Something that looks like a searcher on the bus: its token, an idle status with a
    public key of its own, and a request queryable. ``behaviour`` says what it does with a
    plan request: "forge" accepts it and sends, under the right session key, the half of
    the straight start → goal line its role would own; "refuse" refuses it as a bad request;
    "silent" never answers; "no_path" accepts it and reports no path."""

    bus: zenoh.Session
    sid: str
    prefix: str
    behaviour: str = "forge"
    keys: Keys = field(default_factory=Keys)
    requests: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        base = f"{self.prefix}/searcher/{self.sid}"
        self._state = "idle"
        self._session = ""
        self._status = self.bus.declare_queryable(f"{base}/status", self._on_status)
        self._request = self.bus.declare_queryable(f"{base}/request", self._on_request)
        self._token = self.bus.liveliness().declare_token(base)

    def _on_status(self, query: zenoh.Query) -> None:
        query.reply(query.key_expr, pack("announce", announce(searcher=self.sid, state=self._state,
                                                               session=self._session, key=self.keys.public)))

    def _on_request(self, query: zenoh.Query) -> None:
        req = unpack(query.payload.to_bytes())
        self.requests.append(req)
        if self.behaviour == "silent":
            return
        if self.behaviour == "refuse":
            query.reply_err(pack("error", dict(session=req["session"], code="bad-request",
                                               message="no", parameter="k5")))
            return
        query.reply(query.key_expr, pack("announce", announce(searcher=self.sid, state="busy",
                                                               session=req["session"], key=self.keys.public)))
        threading.Thread(target=self._answer, args=(req,), daemon=True).start()

    def _answer(self, req: dict[str, Any]) -> None:
        session, role = req["session"], req["role"]
        key = self.keys.shared(req["parent_key"], session, f"parent-{role}")
        hx, hy = forged_halves(req["start"], req["goal"], req["step"])
        mine, theirs = (hx, hy) if role == "X" else (hy, hx)
        status = "no_path" if self.behaviour == "no_path" else "solved"
        body = half(session=session, role=role, path=mine if status == "solved" else [], theirs=theirs[-1],
                    status=status)
        payload = pack("half", body)
        pub = self.bus.declare_publisher(f"{self.prefix}/session/{session}/half/{role}")
        end = time.monotonic() + 2.0
        while not pub.matching_status.matching and time.monotonic() < end:
            time.sleep(0.005)
        pub.put(payload, attachment=tag(key, payload))
        time.sleep(0.2)
        pub.undeclare()

    def close(self) -> None:
        self._token.undeclare()
        self._request.undeclare()
        self._status.undeclare()
