"""Every message on the bus: frozen dataclasses, pure encode/decode over msgpack.

Wire form (version 5): a msgpack map ``{"v": 5, "k": KIND, ...fields}`` packed with
``use_bin_type=True``; arrays travel as raw little-endian bytes with their shape implied
by the field (coordinates are int32 triples, costs float64). Decoding is strict: a payload
larger than :data:`MAX_PAYLOAD`, not a map, with a version that is not one of
:data:`VERSIONS` (an integer: ``1.0`` is not 1), an unknown kind, a missing or extra
field, a wrong type, or a value out of range raises :class:`ProtocolError` naming the
field; nothing is guessed. Error messages quote at most :data:`MAX_QUOTE` characters of a
bad value. PVM's tags survive as kinds: 0 = half path (searchers → parent), 1 = node
batch, 2 = termination.

Version 2 added the public keys that authenticate a session's messages
(:mod:`ma2k_bus.proto.auth`: ``PlanRequest.parent_key``/``peer_key``, ``Announce.key``),
the per-side search counters of a half path, the robot's ``stop`` and ``jog`` commands
(``RobotCommand.increments``) and the robot's dropped-message count
(``RobotStatus.dropped``). Version 3 added the collision model a plan request asks for
(``PlanRequest.collision``, ``"wrist-centre"`` or ``"whole-arm"``, and ``padding_mm``), how
the search ends and its lockstep lag (``PlanRequest.meeting``/``meeting_rounds``/``lag``),
the round of the sender's first meeting in a node batch (``NodeBatch.met``) and where a
side's time went in its half path (``HalfPath.search_s``/``send_s``/``wait_s``). Version 4
added the rounds of a node batch (``NodeBatch.counts``: a batch may carry several rounds'
nodes, so that a lockstep with a lag sends fewer messages). Version 5 added the
heuristic's distance to the goal a plan request asks for (``PlanRequest.distance``,
``"straight"`` or ``"grid"``, and the guide grid's ``guide_spacing``). Version 1 to 4
messages (recordings) still decode: the fields a later version added take their defaults
(a version 2 request was for the wrist-centre model, the first-meeting termination and
lag 1, as version 2 searchers ran; a version 3 batch is one round; a version 4 request
was for the straight distance). Encoding always writes version 5.
"""

from __future__ import annotations

import math
import re
import threading
from dataclasses import dataclass, field, fields
from typing import Any, Final, Union

import msgpack
import numpy as np
from numpy.typing import NDArray

from ma2k_bus.errors import Ma2kError

VERSION: Final = 5
VERSIONS: Final = (1, 2, 3, 4, 5)             # what decode accepts
COLLISIONS: Final = ("wrist-centre", "whole-arm")
DISTANCES: Final = ("straight", "grid")
MAX_PAYLOAD: Final = 16 * 1024 * 1024       # bytes
MAX_NODES: Final = 1_000_000                  # nodes in one batch or half path
MAX_TEXT: Final = 4096                        # characters of a free-text field
MAX_ID: Final = 64                            # characters of a session or searcher id
MAX_QUOTE: Final = 80                         # characters of a bad value an error quotes
KEY_BYTES: Final = 32                         # an X25519 public key
UNITS_MAX: Final = 65535
ROLES: Final = ("X", "Y")
MODES: Final = ("lockstep", "free")
MEETINGS: Final = ("first", "best")
MAX_LAG: Final = 64
BATCH_STATUSES: Final = ("", "solved", "stopped", "no_path", "node_limit", "time_limit", "aborted")


class ProtocolError(Ma2kError, ValueError):
    """A message that cannot be decoded or encoded; ``field`` names the culprit."""

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


# --- field checks -------------------------------------------------------------------------

def _quote(value: Any) -> str:
    """``repr(value)``, cut to :data:`MAX_QUOTE` characters: a refusal stays small however
    large the bad value (the repr of a huge list is not even built whole)."""
    if isinstance(value, (str, bytes, bytearray)) and len(value) > MAX_QUOTE:
        value = value[:MAX_QUOTE]
    elif isinstance(value, (list, tuple, dict)) and len(value) > 8:
        return f"<{type(value).__name__} of {len(value)} items>"
    text = repr(value)
    return text if len(text) <= MAX_QUOTE else text[:MAX_QUOTE] + "…"


_ID = re.compile(rf"[A-Za-z0-9._-]{{1,{MAX_ID}}}")


def _check_id(name: str, value: Any) -> str:
    if not isinstance(value, str) or _ID.fullmatch(value) is None:
        raise ProtocolError(f"{name} must be 1..{MAX_ID} characters of [A-Za-z0-9._-], not {_quote(value)}",
                            field=name)
    return value


def _check_int(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ProtocolError(f"{name} must be an integer {lo}..{hi}, not {_quote(value)}", field=name)
    return value


def _check_float(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not lo <= value <= hi:
        raise ProtocolError(f"{name} must be a finite number in [{lo}, {hi}], not {_quote(value)}",
                            field=name)
    return float(value)


def _check_text(name: str, value: Any) -> str:
    if not isinstance(value, str) or len(value) > MAX_TEXT:
        raise ProtocolError(f"{name} must be text of at most {MAX_TEXT} characters", field=name)
    return value


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ProtocolError(f"{name} must be one of {', '.join(choices)}, not {_quote(value)}", field=name)
    return value


def _check_point(name: str, value: Any) -> tuple[int, int, int]:
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ProtocolError(f"{name} must be 3 integers", field=name)
    x, y, z = value
    if type(x) is int and type(y) is int and type(z) is int and 0 <= x <= UNITS_MAX \
            and 0 <= y <= UNITS_MAX and 0 <= z <= UNITS_MAX:  # the usual case, at once
        return (x, y, z)
    return tuple(_check_int(name, v, 0, UNITS_MAX) for v in value)  # type: ignore[return-value]


#: The most rounds one node batch may carry.
MAX_BATCH_ROUNDS: Final = 64


def _check_counts(value: Any, nodes: int) -> tuple[int, ...]:
    """A node batch's nodes per round: at most MAX_BATCH_ROUNDS counts adding up to
    ``nodes``, or none (one round)."""
    if not isinstance(value, (list, tuple)) or len(value) > MAX_BATCH_ROUNDS:
        raise ProtocolError(f"counts must be a list of at most {MAX_BATCH_ROUNDS} node counts", field="counts")
    counts = tuple(_check_int("counts", v, 0, MAX_NODES) for v in value)
    if counts and sum(counts) != nodes:
        raise ProtocolError(f"counts add up to {sum(counts)}, not to the batch's {nodes} nodes", field="counts")
    return counts


def _check_key(name: str, value: Any) -> bytes:
    if not isinstance(value, bytes) or len(value) not in (0, KEY_BYTES):
        raise ProtocolError(f"{name} must be {KEY_BYTES} bytes (a public key), or empty", field=name)
    return value


def _int_rows(name: str, value: Any, width: int) -> NDArray[np.int32]:
    """(k, width) little-endian int32 rows of references, from bytes (decode) or an array
    (construct); read-only."""
    if isinstance(value, (bytes, bytearray)):
        if len(value) % (4 * width):
            raise ProtocolError(f"{name}: {len(value)} bytes is not a whole number of {width}-int32 rows",
                                field=name)
        arr = np.frombuffer(bytes(value), dtype="<i4").reshape(-1, width)
    else:
        arr = np.asarray(value)
        if arr.size == 0:
            arr = arr.reshape(0, width)
        if arr.ndim != 2 or arr.shape[1] != width or not np.issubdtype(arr.dtype, np.integer):
            raise ProtocolError(f"{name} must be (k, {width}) integers", field=name)
    if len(arr) > MAX_NODES:
        raise ProtocolError(f"{name}: {len(arr)} rows, more than {MAX_NODES}", field=name)
    if len(arr) and arr.dtype == np.dtype("<i4"):  # the wire's own: negatives read unsigned are huge
        if int(arr.view("<u4").max()) > UNITS_MAX:
            raise ProtocolError(f"{name}: values outside 0..{UNITS_MAX}", field=name)
    elif len(arr) and (arr.min() < 0 or arr.max() > UNITS_MAX):
        raise ProtocolError(f"{name}: values outside 0..{UNITS_MAX}", field=name)
    out = np.ascontiguousarray(arr, dtype="<i4")
    out.flags.writeable = False
    return out


def _points(name: str, value: Any) -> NDArray[np.int32]:
    """C-space points (k, 3)."""
    return _int_rows(name, value, 3)


def _steps(name: str, value: Any) -> NDArray[np.int32]:
    """Micro-steps (N, 6)."""
    return _int_rows(name, value, 6)


def _floats(name: str, value: Any, count: int) -> NDArray[np.float64]:
    if isinstance(value, (bytes, bytearray)):
        if len(value) != 8 * count:
            raise ProtocolError(f"{name}: {len(value)} bytes for {count} float64 values", field=name)
        arr = np.frombuffer(bytes(value), dtype="<f8")
    else:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
        if len(arr) != count:
            raise ProtocolError(f"{name}: {len(arr)} values for {count} nodes", field=name)
    # finite and >= 0: read as unsigned integers, such floats lie below the bits of +inf
    # (negatives, infinities and NaN above); -0.0 alone is above and fine, checked exactly
    if len(arr) and (arr.dtype != np.dtype("<f8") or int(arr.view("<u8").max()) >= 0x7FF0000000000000):
        if not (arr.min() >= 0 and arr.max() < math.inf):  # NaN fails both
            raise ProtocolError(f"{name}: values must be finite and >= 0", field=name)
    out = np.ascontiguousarray(arr, dtype="<f8")
    out.flags.writeable = False
    return out


# --- messages -----------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class Box:
    """An obstacle on the wire: closed box, bounds may be ±inf (encoded as None)."""

    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class PlanRequest:
    """Parent → searcher (a query on its request key): plan this, as this role."""

    session: str
    role: str                         # "X" from the start, "Y" from the goal
    peer: str                         # the other searcher's id
    start: tuple[int, int, int]       # waist/shoulder/elbow references
    goal: tuple[int, int, int]
    step: int
    k1: float
    k2: float
    k3: float
    k4: float
    k5: int
    repeat_tolerance: int
    mode: str                         # "lockstep" or "free"
    max_nodes: int
    timeout_s: float
    floor_clearance: float
    boxes: tuple[Box, ...]
    arm: str                          # the arm model, as TOML text ("" = the shipped model)
    parent_key: bytes = b""           # the parent's public key for this session (v2)
    peer_key: bytes = b""             # the peer searcher's public key, from its status (v2)
    collision: str = "wrist-centre"   # the collision model (v3)
    padding_mm: float = 20.0          # the whole-arm model's padding (v3)
    meeting: str = "first"            # "first" or "best" (v3; before: "first")
    meeting_rounds: int = 0           # "best": rounds after the first meeting, percent (v3)
    lag: int = 1                      # lockstep: round r takes in the peer's batch r - lag (v3)
    distance: str = "straight"        # the heuristic's distance to the goal (v5)
    guide_spacing: int = 48           # "grid": the guide grid's spacing, units (v5)

    def __post_init__(self) -> None:
        _check_id("session", self.session)
        _check_choice("role", self.role, ROLES)
        _check_id("peer", self.peer)
        _check_point("start", self.start)
        _check_point("goal", self.goal)
        _check_int("step", self.step, 1, 99)
        for k in ("k1", "k2", "k3", "k4"):
            _check_float(k, getattr(self, k), 0.0, 1e9)
        _check_int("k5", self.k5, 1, 100)
        _check_int("repeat_tolerance", self.repeat_tolerance, 0, self.step - 1)
        _check_choice("mode", self.mode, MODES)
        _check_int("max_nodes", self.max_nodes, 1, 100_000_000)
        _check_float("timeout_s", self.timeout_s, 0.001, 86400.0)
        _check_float("floor_clearance", self.floor_clearance)
        if (not isinstance(self.boxes, tuple) or len(self.boxes) > 1000
                or not all(isinstance(b, Box) for b in self.boxes)):
            raise ProtocolError("boxes must be a tuple of at most 1000 boxes", field="boxes")
        if not isinstance(self.arm, str) or len(self.arm) > 65536:
            raise ProtocolError("arm model text is larger than 64 KiB", field="arm")
        _check_key("parent_key", self.parent_key)
        _check_key("peer_key", self.peer_key)
        _check_choice("collision", self.collision, COLLISIONS)
        _check_float("padding_mm", self.padding_mm, 0.0, 500.0)
        _check_choice("meeting", self.meeting, MEETINGS)
        _check_int("meeting_rounds", self.meeting_rounds, 0, 1000)
        _check_int("lag", self.lag, 1, MAX_LAG)
        _check_choice("distance", self.distance, DISTANCES)
        _check_int("guide_spacing", self.guide_spacing, 1, UNITS_MAX)


@dataclass(frozen=True, kw_only=True)
class NodeBatch:
    """Tag 1, searcher → searcher: the nodes generated in one round, or in several.

    ``seq`` is the sender's round of the first (or only) round it carries, counting from 0
    with no gaps from one batch to the next; ``counts``, when not empty, the number of
    nodes of each round it carries, in order (their sum the nodes'; empty: one round);
    ``expansions`` is the sender's count so far; ``frontier_lo``/``frontier_hi`` bound the sender's tree so far (every node
    it has sent). ``status`` is empty
    while the sender searches on; in its last batch it says how the sender ended
    ("solved": it met the other tree and sent a Termination first; "stopped": the other side
    ended first; or "no_path", "node_limit", "time_limit", "aborted"), of its last round;
    ``met`` is the round of the sender's first meeting as of that round (-1: none)."""

    session: str
    role: str
    seq: int
    expansions: int
    coords: NDArray[np.int32]
    g: NDArray[np.float64]
    frontier_lo: tuple[int, int, int]
    frontier_hi: tuple[int, int, int]
    status: str = ""
    met: int = -1
    counts: tuple[int, ...] = ()

    @property
    def rounds(self) -> int:
        """How many rounds' nodes it carries."""
        return len(self.counts) or 1

    def round_nodes(self) -> list[tuple[NDArray[np.int32], NDArray[np.float64]]]:
        """The nodes of each round it carries, in order: (coords, g) per round."""
        if not self.counts:
            return [(self.coords, self.g)]
        out, at = [], 0
        for n in self.counts:
            out.append((self.coords[at:at + n], self.g[at:at + n]))
            at += n
        return out

    @property
    def final(self) -> bool:
        return self.status != ""

    def __post_init__(self) -> None:
        _check_id("session", self.session)
        _check_choice("role", self.role, ROLES)
        _check_int("seq", self.seq, 0, 2**31 - 1)
        _check_int("expansions", self.expansions, 0, 2**31 - 1)
        object.__setattr__(self, "coords", _points("coords", self.coords))
        object.__setattr__(self, "g", _floats("g", self.g, len(self.coords)))
        _check_point("frontier_lo", self.frontier_lo)
        _check_point("frontier_hi", self.frontier_hi)
        _check_choice("status", self.status, BATCH_STATUSES)
        _check_int("met", self.met, -1, 2**31 - 1)
        object.__setattr__(self, "counts", _check_counts(self.counts, len(self.coords)))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, NodeBatch) and _same(self, other)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, kw_only=True)
class Termination:
    """Tag 2, searcher → searcher: the sender met the receiver's tree at ``theirs`` (a node
    of the receiver's tree) from its own node ``own``, in round ``round``."""

    session: str
    role: str
    own: tuple[int, int, int]
    theirs: tuple[int, int, int]
    round: int
    cost: float

    def __post_init__(self) -> None:
        _check_id("session", self.session)
        _check_choice("role", self.role, ROLES)
        _check_point("own", self.own)
        _check_point("theirs", self.theirs)
        _check_int("round", self.round, 0, 2**31 - 1)
        _check_float("cost", self.cost, 0.0)


@dataclass(frozen=True, kw_only=True)
class HalfPath:
    """Tag 0, searcher → parent: the searcher's outcome and its half path (root → meeting
    node of its own tree; empty unless ``status`` is "solved")."""

    session: str
    role: str
    status: str
    reason: str
    path: NDArray[np.int32]
    meeting_own: tuple[int, int, int] | None
    meeting_theirs: tuple[int, int, int] | None
    meeting_side: str | None
    nodes_generated: int
    nodes_expanded: int
    rounds: int
    batches_sent: int
    bytes_sent: int
    wall_time_s: float
    nodes_stored: int = 0             # the side's own search counters (v2)
    repeats: int = 0
    redirects: int = 0
    revised_descendants: int = 0
    search_s: float = 0.0             # where the side's time went (v3): its own search,
    send_s: float = 0.0               # encoding, tagging and publishing its batches,
    wait_s: float = 0.0               # waiting for the peer's batches

    def __post_init__(self) -> None:
        _check_id("session", self.session)
        _check_choice("role", self.role, ROLES)
        _check_text("status", self.status)
        _check_text("reason", self.reason)
        object.__setattr__(self, "path", _points("path", self.path))
        for name in ("meeting_own", "meeting_theirs"):
            if getattr(self, name) is not None:
                _check_point(name, getattr(self, name))
        if self.meeting_side is not None:
            _check_choice("meeting_side", self.meeting_side, ROLES)
        for name in ("nodes_generated", "nodes_expanded", "rounds", "batches_sent", "bytes_sent",
                     "nodes_stored", "repeats", "redirects", "revised_descendants"):
            _check_int(name, getattr(self, name), 0, 2**62)
        _check_float("wall_time_s", self.wall_time_s, 0.0)
        for name in ("search_s", "send_s", "wait_s"):
            _check_float(name, getattr(self, name), 0.0)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, HalfPath) and _same(self, other)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    """Parent → whoever listens (robot daemon, recorders): the plan's outcome and its
    micro-steps ((N, 6) int32 references; empty unless ``status`` is "solved")."""

    session: str
    status: str
    reason: str
    micro_steps: NDArray[np.int32]
    nodes_x: int
    nodes_y: int
    wall_time_s: float

    def __post_init__(self) -> None:
        _check_id("session", self.session)
        _check_text("status", self.status)
        _check_text("reason", self.reason)
        object.__setattr__(self, "micro_steps", _steps("micro_steps", self.micro_steps))
        _check_int("nodes_x", self.nodes_x, 0, 2**62)
        _check_int("nodes_y", self.nodes_y, 0, 2**62)
        _check_float("wall_time_s", self.wall_time_s, 0.0)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, PlanResult) and _same(self, other)

    __hash__ = None  # type: ignore[assignment]


ROBOT_COMMANDS: Final = ("execute", "move", "park", "gripper", "hold", "resume", "status", "sequence",
                         "stop", "jog")
ROBOT_STATES: Final = ("idle", "moving", "holding", "fault")


@dataclass(frozen=True, kw_only=True)
class RobotCommand:
    """Anyone → robot daemon (a query on its command key). ``micro_steps`` for "execute"
    (sent one every ``interval_s``), ``closed`` for "gripper"; ``commander`` names a
    liveliness token the daemon watches while it moves for this command ("" = none): if
    it goes, the arm holds. "move" goes point to point to ``micro_steps[0]``; "sequence"
    runs ``sequence``, the text of an ASCII sequence file; "jog" moves each joint by
    ``increments`` (v2); "hold" stops where the arm is until "resume"; "stop" (v2) ends
    the running motion where the arm is (docs/ROBOTD.md)."""

    robot: str
    command: str
    session: str = ""
    micro_steps: NDArray[np.int32] = field(default_factory=lambda: np.zeros((0, 6), dtype=np.int32))
    interval_s: float = 0.06
    closed: bool = False
    commander: str = ""
    sequence: str = ""
    increments: tuple[int, int, int, int, int, int] = (0, 0, 0, 0, 0, 0)

    def __post_init__(self) -> None:
        _check_id("robot", self.robot)
        _check_choice("command", self.command, ROBOT_COMMANDS)
        if not isinstance(self.sequence, str) or len(self.sequence) > MAX_PAYLOAD // 2:
            raise ProtocolError("sequence must be the text of a sequence file", field="sequence")
        _check_text("session", self.session)
        object.__setattr__(self, "micro_steps", _steps("micro_steps", self.micro_steps))
        _check_float("interval_s", self.interval_s, 0.02, 10.0)
        if not isinstance(self.closed, bool):
            raise ProtocolError("closed must be a boolean", field="closed")
        _check_text("commander", self.commander)
        if not isinstance(self.increments, (list, tuple)) or len(self.increments) != 6:
            raise ProtocolError("increments must be 6 integers", field="increments")
        object.__setattr__(self, "increments",
                           tuple(_check_int("increments", v, -UNITS_MAX, UNITS_MAX) for v in self.increments))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RobotCommand) and _same(self, other)

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, kw_only=True)
class RobotStatus:
    """Robot daemon → everyone (a stream, and the answer to a command): its state."""

    robot: str
    state: str
    session: str
    positions: tuple[int, ...]
    errors: tuple[int, ...]
    powers: tuple[int, ...]
    gripper_closed: bool
    progress: int
    total: int
    fault: str
    dropped: int = 0    # commands refused as malformed or not for this robot (v2)

    def __post_init__(self) -> None:
        _check_id("robot", self.robot)
        _check_choice("state", self.state, ROBOT_STATES)
        _check_text("session", self.session)
        for name, lo, hi in (("positions", 0, UNITS_MAX), ("errors", -UNITS_MAX, UNITS_MAX),
                             ("powers", -128, 127)):
            v = getattr(self, name)
            if not isinstance(v, (list, tuple)) or len(v) != 6:
                raise ProtocolError(f"{name} must be 6 integers", field=name)
            object.__setattr__(self, name, tuple(_check_int(name, x, lo, hi) for x in v))
        if not isinstance(self.gripper_closed, bool):
            raise ProtocolError("gripper_closed must be a boolean", field="gripper_closed")
        _check_int("progress", self.progress, 0, 2**31)
        _check_int("total", self.total, 0, 2**31)
        _check_text("fault", self.fault)
        _check_int("dropped", self.dropped, 0, 2**62)


@dataclass(frozen=True, kw_only=True)
class Error:
    """Any process → whoever asked: a request was refused; ``parameter`` names the culprit."""

    session: str
    code: str
    message: str
    parameter: str = ""

    def __post_init__(self) -> None:
        _check_text("session", self.session)
        _check_id("code", self.code)
        _check_text("message", self.message)
        _check_text("parameter", self.parameter)


@dataclass(frozen=True, kw_only=True)
class Announce:
    """A searcher's status, answered on its status key: who it is and whether it is free."""

    searcher: str
    state: str          # "idle" or "busy"
    session: str        # the session it serves, "" when idle
    plans_served: int
    dropped: int        # messages dropped as malformed, of the wrong version or session
    key: bytes = b""    # the searcher's public key (v2, :mod:`ma2k_bus.proto.auth`)

    def __post_init__(self) -> None:
        _check_id("searcher", self.searcher)
        _check_choice("state", self.state, ("idle", "busy"))
        _check_text("session", self.session)
        _check_int("plans_served", self.plans_served, 0, 2**62)
        _check_int("dropped", self.dropped, 0, 2**62)
        _check_key("key", self.key)


Message = Union[PlanRequest, NodeBatch, Termination, HalfPath, PlanResult, RobotCommand, RobotStatus,
                Error, Announce]

_KINDS: dict[str, type] = {"request": PlanRequest, "batch": NodeBatch, "term": Termination,
                           "half": HalfPath, "result": PlanResult, "robot-cmd": RobotCommand,
                           "robot-status": RobotStatus, "error": Error, "announce": Announce}
_KIND_OF = {cls: kind for kind, cls in _KINDS.items()}
_FIELDS = {cls: frozenset(f.name for f in fields(cls)) for cls in _KINDS.values()}
#: the fields version 2 added, per kind: a version 1 message has none of them (they take
#: their defaults)
_ADDED_IN_2: dict[type, frozenset[str]] = {
    PlanRequest: frozenset({"parent_key", "peer_key"}), Announce: frozenset({"key"}),
    HalfPath: frozenset({"nodes_stored", "repeats", "redirects", "revised_descendants"}),
    RobotCommand: frozenset({"increments"}), RobotStatus: frozenset({"dropped"})}
#: the fields version 3 added
_ADDED_IN_3: dict[type, frozenset[str]] = {
    PlanRequest: frozenset({"collision", "padding_mm", "meeting", "meeting_rounds", "lag"}),
    NodeBatch: frozenset({"met"}), HalfPath: frozenset({"search_s", "send_s", "wait_s"})}
#: the fields version 4 added
_ADDED_IN_4: dict[type, frozenset[str]] = {NodeBatch: frozenset({"counts"})}
_ADDED_IN_5: dict[type, frozenset[str]] = {PlanRequest: frozenset({"distance", "guide_spacing"})}
_ADDED_AFTER = {v: [added for later, added in ((2, _ADDED_IN_2), (3, _ADDED_IN_3), (4, _ADDED_IN_4),
                                                (5, _ADDED_IN_5)) if later > v] for v in VERSIONS}
#: the fields of each kind in each version: the current ones less those a later version added
_FIELDS_OF = {v: {cls: names.difference(*(added.get(cls, frozenset()) for added in _ADDED_AFTER[v]))
                  for cls, names in _FIELDS.items()} for v in VERSIONS}


def _same(a: Any, b: Any) -> bool:
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not (isinstance(y, np.ndarray) and x.shape == y.shape and np.array_equal(x, y)):
                return False
        elif x != y:
            return False
    return True


def _wire(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tobytes()
    if isinstance(value, Box):
        return {"name": value.name,
                "lo": [None if math.isinf(v) else v for v in value.lo],
                "hi": [None if math.isinf(v) else v for v in value.hi]}
    if isinstance(value, tuple):
        return [_wire(v) for v in value]
    return value


_PACKERS = threading.local()


def _pack(body: dict[str, Any]) -> bytes:
    """``msgpack.packb(body, use_bin_type=True)`` with this thread's own packer (``packb``
    makes a packer, and its 256 KiB buffer, for every message); refused when larger than
    :data:`MAX_PAYLOAD`."""
    packer = getattr(_PACKERS, "packer", None)
    if packer is None:
        packer = _PACKERS.packer = msgpack.Packer(use_bin_type=True)
    try:
        data = packer.pack(body)
    except BaseException:
        packer.reset()  # nothing half-packed is left for the next message
        raise
    if len(data) > MAX_PAYLOAD:
        raise ProtocolError(f"message of {len(data)} bytes is larger than {MAX_PAYLOAD}")
    return data


def encode(message: Message) -> bytes:
    """The wire bytes of ``message``."""
    kind = _KIND_OF.get(type(message))
    if kind is None:
        raise ProtocolError(f"not a message: {type(message).__name__}")
    if isinstance(message, NodeBatch):  # one layout of a batch's bytes: encode_batch's
        return encode_batch(**{f.name: getattr(message, f.name) for f in fields(message)})
    body: dict[str, Any] = {"v": VERSION, "k": kind}
    for f in fields(message):
        body[f.name] = _wire(getattr(message, f.name))
    return _pack(body)


def encode_batch(*, session: str, role: str, seq: int, expansions: int, coords: NDArray[np.integer],
                 g: NDArray[np.floating], frontier_lo: tuple[int, int, int], frontier_hi: tuple[int, int, int],
                 status: str = "", met: int = -1, counts: tuple[int, ...] = ()) -> bytes:
    """The wire bytes of the :class:`NodeBatch` of these fields, without making the message
    (what :func:`encode` gives for one): a searcher sends its own batch of every round this
    way. Its own search made the arrays, so their values are not checked again here (the
    receiver's :func:`decode` checks every field of every batch, whoever sent it); only
    their shapes are."""
    coords = np.ascontiguousarray(coords, dtype="<i4")
    g = np.ascontiguousarray(g, dtype="<f8")
    if coords.ndim != 2 or coords.shape[1] != 3 or g.shape != (len(coords),):
        raise ProtocolError(f"a batch needs (k, 3) coords and (k,) g, not {coords.shape} and {g.shape}")
    return _pack({"v": VERSION, "k": "batch", "session": session, "role": role, "seq": seq,
                  "expansions": expansions, "coords": coords.tobytes(), "g": g.tobytes(),
                  "frontier_lo": list(frontier_lo), "frontier_hi": list(frontier_hi),
                  "status": status, "met": met, "counts": list(counts)})


def _box(value: Any, i: int) -> Box:
    where = f"boxes[{i}]"
    if not isinstance(value, dict) or set(value) != {"name", "lo", "hi"}:
        raise ProtocolError(f"{where} must be a map with name, lo, hi", field="boxes")
    bounds = []
    for key, inf in (("lo", -math.inf), ("hi", math.inf)):
        raw = value[key]
        if not isinstance(raw, list) or len(raw) != 3:
            raise ProtocolError(f"{where}.{key} must be 3 numbers or nil", field="boxes")
        bounds.append(tuple(inf if v is None else _check_float(f"{where}.{key}", v) for v in raw))
    name = _check_text(f"{where}.name", value["name"])
    if not all(lo < hi for lo, hi in zip(*bounds)):
        raise ProtocolError(f"{where} is empty", field="boxes")
    return Box(name=name, lo=bounds[0], hi=bounds[1])  # type: ignore[arg-type]


def decode(data: bytes) -> Message:
    """The message in ``data``; :class:`ProtocolError` for anything malformed."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError("payload must be bytes")
    if len(data) > MAX_PAYLOAD:
        raise ProtocolError(f"payload of {len(data)} bytes is larger than {MAX_PAYLOAD}")
    try:
        body = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True,
                               max_bin_len=MAX_PAYLOAD, max_str_len=MAX_PAYLOAD)
    except Exception as exc:  # msgpack raises several unrelated types for bad input
        raise ProtocolError(f"not msgpack: {exc}") from None
    if not isinstance(body, dict):
        raise ProtocolError("payload is not a map")
    version = body.pop("v", None)
    if type(version) is not int or version not in VERSIONS:
        raise ProtocolError(f"version {_quote(version)} is not supported (versions: "
                            f"{', '.join(map(str, VERSIONS))})", field="v")
    kind = body.pop("k", None)
    cls = _KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise ProtocolError(f"unknown message kind {_quote(kind)}", field="k")
    names = _FIELDS_OF[version][cls]
    missing = {n for n in names if n not in body}
    if missing or set(body) - names:
        extra = sorted(str(n)[:MAX_ID] for n in set(body) - names)
        raise ProtocolError(f"{kind}: missing {sorted(missing)} / unexpected {_quote(extra)}",
                            field=sorted(missing | set(extra))[0])
    if cls is PlanRequest:
        boxes = body["boxes"]
        if not isinstance(boxes, list):
            raise ProtocolError("boxes must be a list", field="boxes")
        body["boxes"] = tuple(_box(b, i) for i, b in enumerate(boxes))
        for key in ("start", "goal"):
            body[key] = _check_point(key, body[key])
        if not isinstance(body["arm"], str):
            raise ProtocolError("arm must be text", field="arm")
    for key in ("frontier_lo", "frontier_hi", "own", "theirs", "meeting_own", "meeting_theirs"):
        if key in body and body[key] is not None:
            body[key] = _check_point(key, body[key])
    for key in ("coords", "path", "g", "micro_steps"):
        if key in body and not isinstance(body[key], (bytes, bytearray)):
            raise ProtocolError(f"{key} must be bytes", field=key)
    try:
        return cls(**body)  # type: ignore[no-any-return]
    except ProtocolError:
        raise
    except (TypeError, ValueError) as exc:
        raise ProtocolError(f"{kind}: {str(exc)[:4 * MAX_QUOTE]}") from None
