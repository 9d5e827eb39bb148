"""The seam to Eclipse Zenoh: sessions, the embedded router, and inboxes of decoded messages.

Only this module and the process modules (``searcher``, ``parent``) import zenoh. Every
process is a *client* of one router (two peers that only share a router exchange nothing
on these machines, docs/BUS.md), multicast scouting is off, and a session waits for its
router instead of failing when started first.
"""

from __future__ import annotations

import ctypes
import json
import queue
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from ma2k_bus.errors import ConfigError
from ma2k_bus.proto import MAX_PAYLOAD, Message, ProtocolError, decode

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: seconds after which a session still opening is a wait worth telling the user about
WAIT_NOTICE_S = 0.3


@dataclass(frozen=True, kw_only=True)
class BusOptions:
    """How a process joins the bus.

    connect: endpoints to connect to (a router), e.g. ``tcp/127.0.0.1:7447``.
    listen: endpoints to listen on (the router listens; clients need none).
    config_file: a Zenoh json5 configuration; the options above are applied over it.
    mode: "client" (every process but the router) or "router".
    lease_s: link lease; a frozen peer is noticed after about this long.
    connect_timeout_s: how long opening waits for the router; None waits for ever (what a
        long-running process wants: start in any order), a number makes opening fail
        after it (what a one-shot command wants: a clear error).
    """

    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    mode: str = "client"
    lease_s: float = 3.0
    connect_timeout_s: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in ("client", "router", "peer"):
            raise ConfigError(f"bus mode must be client, router or peer, not {self.mode!r}")
        if not self.lease_s > 0:
            raise ConfigError("lease must be positive")
        for endpoint in (*self.connect, *self.listen):
            _check_endpoint(endpoint)


_IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")


def _check_endpoint(endpoint: str) -> None:
    """A malformed IP endpoint is refused here: Zenoh would retry it for ever."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or not proto or not rest:
        raise ConfigError(f"endpoint {endpoint!r} must be PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447")
    if proto in _IP_PROTOCOLS:
        address = rest.split("#", 1)[0].split("?", 1)[0]  # without metadata and configuration
        host, colon, port = address.rpartition(":")
        if not colon or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
            raise ConfigError(f"endpoint {endpoint!r} must be {proto}/HOST:PORT with a port 1..65535")


def zenoh_config(options: BusOptions) -> zenoh.Config:
    """The Zenoh configuration for ``options``."""
    if options.config_file:
        path = Path(options.config_file)
        if not path.is_file():
            raise ConfigError(f"Zenoh configuration {path} is not a readable file")
        try:
            config = zenoh.Config.from_file(str(path))
        except Exception as exc:  # zenoh reports a bad file with its own error type
            raise ConfigError(f"Zenoh configuration {path}: {exc}") from exc
    else:
        config = zenoh.Config()
    settings: dict[str, Any] = {
        "mode": options.mode,
        "scouting/multicast/enabled": False,
        "connect/timeout_ms": -1 if options.connect_timeout_s is None else int(options.connect_timeout_s * 1000),
        "connect/exit_on_failure": options.connect_timeout_s is not None,
        "connect/retry": {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2},
        "transport/link/tx/lease": int(options.lease_s * 1000),
        # Bounded memory under a flood (measured: 3,000 queries of 100 kB raised a
        # receiver's resident memory by 36 MiB for good with it on, by 1 MiB with it off):
        # Zenoh's shared-memory transport maps a 16 MiB pool of segments for every
        # message over 3 kB between processes on one host, and keeps them mapped;
        # the system's messages are small, and a message larger than any of ours is
        # refused before it is reassembled.
        "transport/shared_memory/enabled": False,
        "transport/link/rx/max_message_size": MAX_PAYLOAD + (1 << 20),
    }
    if options.connect:
        settings["connect/endpoints"] = list(options.connect)
    if options.listen:
        settings["listen/endpoints"] = list(options.listen)
    settings.update(options.extra)
    for key, value in settings.items():
        try:
            config.insert_json5(key, json.dumps(value))
        except Exception as exc:
            raise ConfigError(f"Zenoh configuration {key} = {value!r}: {exc}") from exc
    return config


def open_session(options: BusOptions, *, on_wait: Callable[[], None] | None = None) -> zenoh.Session:
    """Open a Zenoh session; :class:`ConfigError` when the configuration is refused or, with
    a connect timeout, when no router answered in time. ``on_wait`` is called once, on this
    thread, when the session is not open after :data:`WAIT_NOTICE_S` (no router yet): to
    say what the process waits for."""
    config = zenoh_config(options)
    opened: dict[str, Any] = {}

    def work() -> None:
        try:
            opened["session"] = zenoh.open(config)
        except Exception as exc:  # handed to the caller below
            opened["error"] = exc
    # zenoh.open waits for the router in Rust, deaf to signals: waiting on a thread instead
    # keeps Ctrl-C working (KeyboardInterrupt reaches the caller; the thread is abandoned)
    opener = threading.Thread(target=work, name="zenoh-open", daemon=True)
    opener.start()
    notice = time.monotonic() + WAIT_NOTICE_S
    while opener.is_alive():
        opener.join(0.05)
        if on_wait is not None and opener.is_alive() and time.monotonic() >= notice:
            on_wait()
            on_wait = None
    try:
        if "error" in opened:
            raise opened["error"]
        return opened["session"]
    except ConfigError:
        raise
    except Exception as exc:
        why = str(exc).split(" at /")[0]  # zenoh appends the Rust source location
        if options.mode == "router":
            raise ConfigError(f"cannot start the router: {why}") from exc
        where = ", ".join(options.connect) or "the configured endpoints"
        raise ConfigError(f"cannot join the bus at {where}: {why}") from exc


def return_large_blocks() -> None:
    """Have large freed blocks go back to the system at once (long-running processes).

    glibc serves a large allocation by mmap and returns it when freed, but raises that
    threshold to the largest block freed so far (up to 32 MiB): after a flood of large
    messages (1 MB each) their buffers came from the heap and a searcher kept 40 MiB more
    for good; with the threshold fixed at 128 KiB it kept 12 MiB. No effect (and no
    error) where the C library is not glibc."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, 128 * 1024)
        libc.mallopt(_M_ARENA_MAX, 2)
    except (OSError, AttributeError):
        pass


_M_MMAP_THRESHOLD, _M_ARENA_MAX = -3, -8  # glibc's mallopt parameters


def free_tcp_endpoint(host: str = "127.0.0.1") -> str:
    """A TCP endpoint on a port that is free right now (for an embedded router)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return f"tcp/{host}:{s.getsockname()[1]}"


def publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A reliable publisher that blocks rather than drops under congestion: node batches,
    terminations and results must never be lost silently."""
    return session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                     reliability=zenoh.Reliability.RELIABLE)


class Drops:
    """Counts dropped messages and logs them without letting a flood fill the log: the
    first drop of each kind (the reason up to its first colon) is one line of at most
    :attr:`LINE` characters; later ones are counted and summarised in one line at most
    every ``period_s`` seconds."""

    LINE = 240
    KINDS = 32  # distinct kinds remembered; any more are summarised together

    def __init__(self, log: Any, what: str, *, period_s: float = 10.0) -> None:
        self.count = 0
        self._log, self._what, self._period = log, what, period_s
        self._kinds: set[str] = set()
        self._unlogged = 0
        self._last_summary = time.monotonic()
        self._lock = threading.Lock()

    def __call__(self, key: str, why: str) -> None:
        kind = why.split(":", 1)[0][:60]
        with self._lock:
            self.count += 1
            now = time.monotonic()
            if kind not in self._kinds and len(self._kinds) < self.KINDS:
                self._kinds.add(kind)
                line = f"dropped a {self._what} on {key[:80]}: {why}"
            elif now - self._last_summary >= self._period:
                line = (f"dropped {self._unlogged + 1} more {self._what}s in {now - self._last_summary:.0f} s "
                        f"({self.count} in all); the latest on {key[:80]}: {why}")
                self._unlogged, self._last_summary = 0, now
            else:
                self._unlogged += 1
                return
        self._log.warning("%s", line if len(line) <= self.LINE else line[:self.LINE - 1] + "…")


class Inbox:
    """A subscriber whose samples are decoded into messages and queued in arrival order.

    ``verify(key, payload, attachment)`` is asked first, when given: a sample it refuses
    (not from whom it must be, :mod:`ma2k_bus.proto.auth`) is dropped without being
    decoded. Undecodable samples, and those ``accept`` refuses, are dropped too; every drop
    is counted in :attr:`dropped` and reported to ``on_drop(key, why)``; the process goes on.
    """

    def __init__(self, session: zenoh.Session, key: str, *,
                 accept: Callable[[Message], str | None] = lambda m: None,
                 on_drop: Callable[[str, str], None] = lambda key, why: None,
                 verify: Callable[[str, bytes, bytes | None], bool] | None = None) -> None:
        self.queue: queue.Queue[Message] = queue.Queue()
        self.dropped = 0
        self._accept = accept
        self._on_drop = on_drop
        self._verify = verify
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        why: str | None
        if self._verify is not None:
            attachment = sample.attachment.to_bytes() if sample.attachment is not None else None
            if not self._verify(key, payload, attachment):
                why = "not authenticated: no valid tag of this session's sender"
                with self._lock:
                    self.dropped += 1
                self._on_drop(key, why)
                return
        try:
            msg = decode(payload)
            why = self._accept(msg)
        except ProtocolError as exc:
            why = str(exc)
        if why is not None:
            with self._lock:
                self.dropped += 1
            self._on_drop(key, why)
            return
        self.queue.put(msg)

    def get(self, timeout: float) -> Message | None:
        try:
            return self.queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def poll(self) -> Message | None:
        try:
            return self.queue.get_nowait()
        except queue.Empty:
            return None

    def close(self) -> None:
        self._sub.undeclare()


class Presence:
    """Tracks liveliness tokens under a key expression: who is up right now."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self._alive: set[str] = set()
        self._cond = threading.Condition()
        self._sub = session.liveliness().declare_subscriber(key, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(str(sample.key_expr))
            else:
                self._alive.discard(str(sample.key_expr))
            self._cond.notify_all()

    def alive(self) -> set[str]:
        with self._cond:
            return set(self._alive)

    def wait(self, predicate: Callable[[set[str]], bool], timeout: float) -> bool:
        """Wait until ``predicate(alive)`` holds; False on timeout."""
        end = time.monotonic() + timeout
        with self._cond:
            while not predicate(self._alive):
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def close(self) -> None:
        self._sub.undeclare()
