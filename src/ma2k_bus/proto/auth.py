"""Who sent a session's messages: per-session keys and message tags, pure functions.

A message on the bus proves nothing about its sender: anyone who reaches the router can
publish on a session's keys. So the two searchers that accepted a session and the parent
that asked them share keys that nobody else can compute, and every node batch,
termination and half path carries a tag made with one of them (HMAC-SHA256 of the
payload, truncated to :data:`TAG_BYTES`, in the sample's Zenoh attachment). A message
whose tag does not verify is dropped and counted, whatever its fields say.

The keys come from X25519 key agreement, so that only public keys ever cross the bus:

- every searcher process has a key pair; its public key is in its status
  (:class:`~ma2k_bus.proto.Announce` ``key``), which the parent asks before it chooses;
- the parent makes a key pair for each session and puts its public key in both plan
  requests (``parent_key``), with each searcher's peer's public key (``peer_key``);
- the searcher of role R and the parent derive ``parent-R`` from their pair; the two
  searchers derive ``X-Y`` from theirs; each key is bound to the session id (HKDF), so a
  message of one session never verifies in another.

What this does not do: tell a real searcher from a rogue one that answers on its key
(anyone may serve any key on an open bus). That is the secure profile's job (TLS client
certificates and the router's access control, deploy/secure/); the parent's exact
re-check of every joined path, and the robot daemon's own checks, hold either way.
"""

from __future__ import annotations

import hmac
from typing import Final

from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey, X25519PublicKey
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

KEY_BYTES: Final = 32   # an X25519 public key, and a derived session key
TAG_BYTES: Final = 16   # a message tag (HMAC-SHA256, truncated)
PEERS: Final = "X-Y"    # the label of the two searchers' key


class KeyPair:
    """An X25519 key pair; :attr:`public` is what goes on the wire."""

    def __init__(self) -> None:
        self._private = X25519PrivateKey.generate()
        self.public: bytes = self._private.public_key().public_bytes_raw()

    def session_key(self, peer_public: bytes, session: str, label: str) -> bytes:
        """The key this pair shares with ``peer_public`` for ``session`` and ``label``
        (``parent-X``, ``parent-Y`` or :data:`PEERS`); ValueError for a malformed or weak
        public key."""
        if not isinstance(peer_public, bytes) or len(peer_public) != KEY_BYTES:
            raise ValueError(f"a public key is {KEY_BYTES} bytes")
        shared = self._private.exchange(X25519PublicKey.from_public_bytes(peer_public))
        info = f"ma2k session key v2/{label}/{session}".encode()
        return HKDF(algorithm=hashes.SHA256(), length=KEY_BYTES, salt=None, info=info).derive(shared)


def parent_label(role: str) -> str:
    """The label of the key the parent shares with the searcher of ``role``."""
    return f"parent-{role}"


#: The longest piece of a payload hashed in one call. Python's one-shot ``hmac.digest``
#: lets go of the interpreter lock on every call, and its hash objects on every piece of
#: 2,048 bytes or more; a process whose other threads wait for that lock (a searcher: the
#: bus's receiving thread) then hands it over and waits to get it back, up to the
#: interpreter's switch interval (5 ms) per tag. Pieces shorter than that keep it.
_PIECE: Final = 2047


def tag(key: bytes, payload: bytes) -> bytes:
    """The tag of ``payload`` under ``key`` (HMAC-SHA256, truncated to :data:`TAG_BYTES`),
    computed without letting go of the interpreter lock (:data:`_PIECE`)."""
    mac = hmac.new(key, digestmod="sha256")
    view = memoryview(payload)
    for at in range(0, len(view), _PIECE):
        mac.update(view[at:at + _PIECE])
    return mac.digest()[:TAG_BYTES]


def verify(key: bytes, payload: bytes, got: bytes | None) -> bool:
    """Whether ``got`` is the tag of ``payload`` under ``key`` (constant time)."""
    return got is not None and len(got) == TAG_BYTES and hmac.compare_digest(tag(key, payload), got)
