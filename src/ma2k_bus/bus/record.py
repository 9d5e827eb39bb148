"""Record every sample on the system's key space to an MCAP file, and play one back.

MCAP is the container robotics tools already open (Foxglove, the ``mcap`` CLI): each key
is a channel (its topic is the key), each sample a message whose log time is when the
recorder received it and whose bytes are the payload as sent (``message_encoding`` is
``ma2k-msgpack-v1``: decode with :func:`ma2k_bus.proto.decode`).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import zenoh
from mcap.reader import make_reader
from mcap.writer import Writer

from ma2k_bus.errors import ConfigError
from ma2k_bus.proto import keys

ENCODING = "ma2k-msgpack-v1"


@dataclass(frozen=True)
class Frame:
    """One recorded sample: receive time (ns since the epoch), key, payload."""

    time_ns: int
    key: str
    payload: bytes


class Recorder:
    """Writes every sample matching ``key_expr`` to ``path`` until :meth:`close`."""

    def __init__(self, bus: zenoh.Session, path: str | Path, *, key_expr: str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        self._writer = Writer(self._file)
        self._writer.start(profile="ma2k", library="ma2k_bus")
        self._schema = self._writer.register_schema(name="ma2k.proto", encoding="", data=b"")
        self._channels: dict[str, int] = {}
        self._queue: queue.Queue[Frame | None] = queue.Queue()
        self.count = 0
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._thread.start()
        self._sub = bus.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._queue.put(Frame(time.time_ns(), str(sample.key_expr), sample.payload.to_bytes()))

    def _drain(self) -> None:
        while (frame := self._queue.get()) is not None:
            channel = self._channels.get(frame.key)
            if channel is None:
                channel = self._writer.register_channel(topic=frame.key, message_encoding=ENCODING,
                                                        schema_id=self._schema)
                self._channels[frame.key] = channel
            self._writer.add_message(channel_id=channel, log_time=frame.time_ns, data=frame.payload,
                                     publish_time=frame.time_ns, sequence=self.count)
            self.count += 1

    def close(self) -> None:
        if self._file.closed:
            return
        self._sub.undeclare()
        self._queue.put(None)
        self._thread.join()
        self._writer.finish()
        self._file.close()


def read(path: str | Path) -> Iterator[Frame]:
    """The frames of a recording, in log-time order."""
    p = Path(path)
    try:
        f = p.open("rb")
    except OSError as exc:
        raise ConfigError(f"cannot read recording {p}: {exc.strerror or exc}") from exc
    with f:
        try:
            for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                yield Frame(message.log_time, channel.topic, bytes(message.data))
        except Exception as exc:  # the mcap reader's own errors for a broken file
            raise ConfigError(f"{p} is not a readable MCAP recording: {exc}") from exc


def check(path: str | Path) -> int:
    """Read a recording through once (without keeping it) and return its frame count;
    :class:`ConfigError` when it cannot be read. ``ma2k replay`` checks first, so that a
    broken file is reported before the bus is joined and before anything is published."""
    return sum(1 for _ in read(path))


def _await_subscribers(pub: zenoh.Publisher, timeout_s: float) -> None:
    """Wait (bounded) until the publisher knows a subscriber: a sample published before
    that is lost, and a replay should not lose the first sample of each key."""
    end = time.monotonic() + timeout_s
    while not pub.matching_status.matching and time.monotonic() < end:
        time.sleep(0.002)


def replayed_keys(path: str | Path, key_filter: str | None = None) -> set[str]:
    """The keys whose samples :func:`replay` would publish."""
    check_filter(key_filter)
    return {frame.key for frame in read(path) if _selected(frame.key, key_filter)}


def check_filter(key_filter: str | None) -> None:
    """:class:`ConfigError` unless ``key_filter`` is None or a key expression."""
    if key_filter is not None:
        try:
            zenoh.KeyExpr(key_filter)
        except Exception as exc:  # zenoh's own error type
            raise ConfigError(f"--keys {key_filter!r} is not a key expression: {str(exc).split(' at /')[0]}") from None


def _selected(key: str, key_filter: str | None) -> bool:
    return key_filter is None or zenoh.KeyExpr(key_filter).intersects(zenoh.KeyExpr(key))


def replay(bus: zenoh.Session | Callable[[str], zenoh.Session], path: str | Path, *, speed: float | None = 1.0,
           key_filter: str | None = None, match_timeout_s: float = 2.0) -> int:
    """Publish a recording's frames again on their keys; ``speed`` scales the original
    pacing (2 = twice as fast), None publishes as fast as possible. Each key's first
    sample waits up to ``match_timeout_s`` for a subscriber. ``bus`` is the session to
    publish on, or a function giving the session for a key (each key published by the
    role that owns it, in the secure profile). Returns the count."""
    if speed is not None and not speed > 0:
        raise ConfigError(f"replay speed must be positive, not {speed}")
    check_filter(key_filter)
    session_for = bus if callable(bus) else lambda key: bus
    publishers: dict[str, zenoh.Publisher] = {}
    first: int | None = None
    start = time.monotonic()
    count = 0
    try:
        for frame in read(path):
            if not _selected(frame.key, key_filter):
                continue
            if speed is not None:
                first = frame.time_ns if first is None else first
                due = start + (frame.time_ns - first) / 1e9 / speed
                if (wait := due - time.monotonic()) > 0:
                    time.sleep(wait)
            pub = publishers.get(frame.key)
            if pub is None:
                pub = publishers[frame.key] = session_for(frame.key).declare_publisher(
                    frame.key, congestion_control=zenoh.CongestionControl.BLOCK,
                    reliability=zenoh.Reliability.RELIABLE)
                _await_subscribers(pub, match_timeout_s)
            pub.put(frame.payload)
            count += 1
    finally:
        for pub in publishers.values():
            pub.undeclare()
    return count


def session_keys(session: str | None, prefix: str = keys.DEFAULT_PREFIX) -> str:
    """What a recorder subscribes to: one session's keys, or the whole system's."""
    return f"{keys.session_root(session, prefix)}/**" if session else keys.everything(prefix)
