"""Per-session keys and message tags (ma2k_bus.proto.auth)."""

from __future__ import annotations

import hashlib
import hmac
import os

import pytest

from ma2k_bus.proto.auth import PEERS, TAG_BYTES, KeyPair, parent_label, tag, verify


def test_both_ends_derive_the_same_key_and_nobody_else_does() -> None:
    x, y, rogue = KeyPair(), KeyPair(), KeyPair()
    k_xy = x.session_key(y.public, "s1", PEERS)
    assert k_xy == y.session_key(x.public, "s1", PEERS)
    # a third party knows both public keys, but not a private one
    assert rogue.session_key(x.public, "s1", PEERS) != k_xy
    assert rogue.session_key(y.public, "s1", PEERS) != k_xy


def test_keys_are_bound_to_the_session_and_the_label() -> None:
    a, b = KeyPair(), KeyPair()
    keys = {a.session_key(b.public, s, label) for s in ("s1", "s2")
            for label in (PEERS, parent_label("X"), parent_label("Y"))}
    assert len(keys) == 6


def test_a_tag_verifies_only_for_its_payload_and_key() -> None:
    a, b = KeyPair(), KeyPair()
    key = a.session_key(b.public, "s1", PEERS)
    other = a.session_key(b.public, "s2", PEERS)
    t = tag(key, b"payload")
    assert len(t) == TAG_BYTES
    assert verify(key, b"payload", t)
    assert not verify(key, b"payload!", t)
    assert not verify(other, b"payload", t)
    assert not verify(key, b"payload", None)
    assert not verify(key, b"payload", t[:-1])
    assert not verify(key, b"payload", bytes(TAG_BYTES))


@pytest.mark.parametrize("size", [0, 1, 2046, 2047, 2048, 4095, 4096, 10_001])
def test_a_tag_is_hmac_sha256_truncated_whatever_the_payload_length(size: int) -> None:
    # the tag is hashed in pieces (so that it keeps the interpreter lock): the pieces'
    # borders must not show in it
    key, payload = os.urandom(32), os.urandom(size)
    assert tag(key, payload) == hmac.new(key, payload, hashlib.sha256).digest()[:TAG_BYTES]
    assert tag(key, bytearray(payload)) == tag(key, payload)


@pytest.mark.parametrize("bad", [b"", b"\x00" * 31, b"\x00" * 32, "x" * 32])
def test_a_malformed_or_weak_public_key_is_a_value_error(bad) -> None:
    with pytest.raises(ValueError):
        KeyPair().session_key(bad, "s1", PEERS)
