"""The wire layer: golden bytes per version, round trips, strict decoding, keys."""

from __future__ import annotations

import json
import math
from pathlib import Path

import msgpack
import numpy as np
import pytest

from ma2k_bus.proto import (MAX_PAYLOAD, NodeBatch, PlanRequest, ProtocolError, Termination, decode,
                            encode, keys)
from ma2k_bus.proto.messages import encode_batch
from proto_samples import samples, samples_v2, samples_v3, samples_v4, samples_v5

DATA = Path(__file__).parents[1] / "data"
GOLDEN_V1 = json.loads((DATA / "proto_v1_golden.json").read_text())
GOLDEN_V2 = json.loads((DATA / "proto_v2_golden.json").read_text())
GOLDEN_V3 = json.loads((DATA / "proto_v3_golden.json").read_text())
GOLDEN_V4 = json.loads((DATA / "proto_v4_golden.json").read_text())
GOLDEN = json.loads((DATA / "proto_v5_golden.json").read_text())


@pytest.mark.parametrize("kind", sorted(GOLDEN))
def test_encoding_matches_the_golden_bytes_of_version_5(kind: str) -> None:
    assert encode(samples_v5()[kind]).hex() == GOLDEN[kind]


@pytest.mark.parametrize("kind", sorted(GOLDEN))
def test_golden_bytes_decode_to_the_sample(kind: str) -> None:
    assert decode(bytes.fromhex(GOLDEN[kind])) == samples_v5()[kind]


@pytest.mark.parametrize("kind", sorted(GOLDEN_V4))
def test_version_4_bytes_still_decode_a_request_being_for_the_straight_distance(kind: str) -> None:
    got = decode(bytes.fromhex(GOLDEN_V4[kind]))
    assert got == samples_v4()[kind]
    if isinstance(got, PlanRequest):  # as version 4 searchers ran
        assert got.distance == "straight"


@pytest.mark.parametrize("field, value", [("distance", "grid"), ("guide_spacing", 40)])
def test_a_version_4_request_may_not_carry_a_field_of_version_5(field: str, value: object) -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN_V4["request"]), raw=False)
    body[field] = value
    with pytest.raises(ProtocolError, match="unexpected"):
        decode(msgpack.packb(body, use_bin_type=True))


@pytest.mark.parametrize("kind", sorted(GOLDEN_V3))
def test_version_3_bytes_still_decode_a_batch_being_one_round(kind: str) -> None:
    got = decode(bytes.fromhex(GOLDEN_V3[kind]))
    assert got == samples_v3()[kind]
    if isinstance(got, NodeBatch):
        assert got.counts == () and got.rounds == 1
        (coords, g), = got.round_nodes()
        assert coords.tolist() == got.coords.tolist() and g.tolist() == got.g.tolist()


def test_a_version_3_batch_may_not_carry_counts() -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN_V3["batch"]), raw=False)
    body["counts"] = [2]
    with pytest.raises(ProtocolError, match="unexpected"):
        decode(msgpack.packb(body, use_bin_type=True))


def test_a_batch_of_several_rounds_gives_each_round_its_nodes() -> None:
    b = samples_v4()["batch"]
    assert isinstance(b, NodeBatch) and b.rounds == 2
    (c0, g0), (c1, g1) = b.round_nodes()
    assert c0.shape == (0, 3) and len(g0) == 0
    assert c1.tolist() == b.coords.tolist() and g1.tolist() == b.g.tolist()


@pytest.mark.parametrize("counts", [[1], [3, 0], [-1, 3], [1.0, 1], "2", [1] * 65 + [-63]])
def test_batch_counts_that_do_not_add_up_are_refused(counts) -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN["batch"]), raw=False)
    body["counts"] = counts
    with pytest.raises(ProtocolError) as err:
        decode(msgpack.packb(body, use_bin_type=True))
    assert err.value.field == "counts"


@pytest.mark.parametrize("kind", sorted(GOLDEN_V2))
def test_version_2_bytes_still_decode_with_the_new_fields_at_their_defaults(kind: str) -> None:
    got = decode(bytes.fromhex(GOLDEN_V2[kind]))
    assert got == samples_v2()[kind]
    if isinstance(got, PlanRequest):  # a version 2 request: the original model, the first meeting, lag 1
        assert (got.collision, got.padding_mm) == ("wrist-centre", 20.0)
        assert (got.meeting, got.lag) == ("first", 1)


@pytest.mark.parametrize("field, value", [("collision", "whole-arm"), ("padding_mm", 30.0), ("lag", 2),
                                          ("meeting", "best"), ("meeting_rounds", 33)])
def test_a_version_2_request_may_not_carry_a_field_of_version_3(field: str, value: object) -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN_V2["request"]), raw=False)
    body[field] = value
    with pytest.raises(ProtocolError, match="unexpected"):
        decode(msgpack.packb(body, use_bin_type=True))


@pytest.mark.parametrize("field, value", [("collision", "capsules"), ("collision", None),
                                          ("padding_mm", -1.0), ("padding_mm", math.inf), ("padding_mm", "20"),
                                          ("meeting", "last"), ("lag", 0), ("lag", 65), ("meeting_rounds", -1),
                                          ("meeting_rounds", 1001), ("distance", "manhattan"), ("distance", 1),
                                          ("guide_spacing", 0), ("guide_spacing", 2.5), ("guide_spacing", True)])
def test_a_request_with_a_bad_model_meeting_lag_or_distance_is_refused_naming_the_field(field, value) -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN["request"]), raw=False)
    body[field] = value
    with pytest.raises(ProtocolError) as err:
        decode(msgpack.packb(body, use_bin_type=True))
    assert err.value.field == field


@pytest.mark.parametrize("kind", sorted(GOLDEN_V1))
def test_version_1_bytes_still_decode_with_the_new_fields_at_their_defaults(kind: str) -> None:
    assert decode(bytes.fromhex(GOLDEN_V1[kind])) == samples()[kind]


def test_a_version_1_message_may_not_carry_a_field_of_version_2() -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN_V1["announce"]), raw=False)
    body["key"] = bytes(32)
    with pytest.raises(ProtocolError, match="unexpected"):
        decode(msgpack.packb(body, use_bin_type=True))


@pytest.mark.parametrize("version", [1.0, 2.0, 3.0, 4.0, 5.0, True, "2", 6, 0, None])
def test_versions_must_be_integers_it_knows(version) -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN["announce"]), raw=False)
    body["v"] = version
    with pytest.raises(ProtocolError, match="version") as err:
        decode(msgpack.packb(body, use_bin_type=True))
    assert err.value.field == "v"


def test_a_refusal_quotes_a_huge_bad_value_in_a_few_characters() -> None:
    body = msgpack.unpackb(bytes.fromhex(GOLDEN["request"]), raw=False)
    for field, value in (("session", "s" * 5_000_000), ("mode", "m" * 100_000), ("k5", list(range(100_000))),
                         ("step", "x" * 10_000)):
        bad = dict(body, **{field: value})
        with pytest.raises(ProtocolError) as err:
            decode(msgpack.packb(bad, use_bin_type=True))
        assert err.value.field == field and len(str(err.value)) < 300
    bad = dict(body, **{"z" * 3000: 1})
    with pytest.raises(ProtocolError) as err:
        decode(msgpack.packb(bad, use_bin_type=True))
    assert len(str(err.value)) < 300


def test_infinite_box_bounds_survive_the_wire() -> None:
    req = decode(encode(samples()["request"]))
    assert isinstance(req, PlanRequest)
    assert req.boxes[0].lo[1] == -math.inf and req.boxes[0].hi[2] == 400.0


def _body(kind: str) -> dict:
    return msgpack.unpackb(bytes.fromhex(GOLDEN[kind]), raw=False)


def _bad(body: dict) -> bytes:
    return msgpack.packb(body, use_bin_type=True)


@pytest.mark.parametrize("mutate, field", [
    (lambda b: b.update(v=6), "v"),
    (lambda b: b.update(met=-2), "met"),
    (lambda b: b.update(v=2.0), "v"),
    (lambda b: b.update(v=True), "v"),
    (lambda b: b.pop("v"), "v"),
    (lambda b: b.update(k="nope"), "k"),
    (lambda b: b.pop("seq"), "seq"),
    (lambda b: b.update(extra=1), "extra"),
    (lambda b: b.update(seq=-1), "seq"),
    (lambda b: b.update(seq=1.5), "seq"),
    (lambda b: b.update(role="Z"), "role"),
    (lambda b: b.update(session="a/b"), "session"),
    (lambda b: b.update(session=""), "session"),
    (lambda b: b.update(session="s\u00e9ance"), "session"),  # letters outside ASCII too
    (lambda b: b.update(session="a" * 65), "session"),
    (lambda b: b.update(coords=b"\x00" * 13), "coords"),
    (lambda b: b.update(coords=[1, 2, 3]), "coords"),
    (lambda b: b.update(g=b"\x00" * 8), "g"),
    (lambda b: b.update(coords=np.array([[70000, 0, 0], [1, 1, 1]], "<i4").tobytes()), "coords"),
    (lambda b: b.update(g=np.array([1.0, float("nan")]).tobytes()), "g"),
    (lambda b: b.update(g=np.array([1.0, float("inf")]).tobytes()), "g"),
    (lambda b: b.update(g=np.array([1.0, -7.0]).tobytes()), "g"),
    (lambda b: b.update(frontier_lo=[1, 2]), "frontier_lo"),
    (lambda b: b.update(frontier_lo=[0, 0, 65536]), "frontier_lo"),
    (lambda b: b.update(frontier_lo=[0, -1, 0]), "frontier_lo"),
    (lambda b: b.update(frontier_lo=[0, True, 0]), "frontier_lo"),
    (lambda b: b.update(frontier_hi=[0, 1.0, 0]), "frontier_hi"),
    (lambda b: b.update(status="done"), "status"),
    (lambda b: b.update(status=True), "status"),
])
def test_malformed_batches_are_refused_naming_the_field(mutate, field: str) -> None:
    body = _body("batch")
    mutate(body)
    with pytest.raises(ProtocolError) as info:
        decode(_bad(body))
    assert info.value.field == field


@pytest.mark.parametrize("mutate, field", [
    (lambda b: b.update(k5=0), "k5"),
    (lambda b: b.update(step=100), "step"),
    (lambda b: b.update(k2=float("inf")), "k2"),
    (lambda b: b.update(mode="turbo"), "mode"),
    (lambda b: b.update(repeat_tolerance=7), "repeat_tolerance"),
    (lambda b: b.update(start=[1, 2, -3]), "start"),
    (lambda b: b.update(boxes=[{"name": "w", "lo": [1, 2, 3], "hi": [0, 5, 5]}]), "boxes"),
    (lambda b: b.update(boxes=[{"name": "w", "lo": [1, 2], "hi": [3, 4, 5]}]), "boxes"),
    (lambda b: b.update(boxes="wall"), "boxes"),
    (lambda b: b.update(arm=5), "arm"),
    (lambda b: b.update(timeout_s=0), "timeout_s"),
])
def test_malformed_requests_are_refused_naming_the_parameter(mutate, field: str) -> None:
    body = _body("request")
    mutate(body)
    with pytest.raises(ProtocolError) as info:
        decode(_bad(body))
    assert info.value.field == field


@pytest.mark.parametrize("payload", [b"", b"\xc1", b"\x93\x01\x02\x03", b"\xa3abc", bytes(range(256)),
                                     msgpack.packb({1: 2})])
def test_garbage_is_refused(payload: bytes) -> None:
    with pytest.raises(ProtocolError):
        decode(payload)


def test_oversized_payload_is_refused_before_unpacking() -> None:
    with pytest.raises(ProtocolError, match="larger"):
        decode(b"\x00" * (MAX_PAYLOAD + 1))


def test_construction_validates_too() -> None:
    with pytest.raises(ProtocolError) as info:
        Termination(session="s", role="X", own=(1, 2, 3), theirs=(1, 2, 3), round=0, cost=-1.0)
    assert info.value.field == "cost"
    with pytest.raises(ProtocolError):
        NodeBatch(session="s", role="X", seq=0, expansions=0, coords=np.zeros((2, 3), int), g=[1.0],
                  frontier_lo=(0, 0, 0), frontier_hi=(0, 0, 0))


@pytest.mark.parametrize("k", [0, 1, 300])
def test_a_batch_sent_from_its_arrays_is_the_message_it_decodes_to(k: int) -> None:
    rng = np.random.default_rng(k)
    fields = dict(session="s-1", role="Y", seq=5, expansions=77, coords=rng.integers(0, 4000, (k, 3)),
                  g=rng.random(k) * 100, frontier_lo=(1, 2, 3), frontier_hi=(4, 5, 6),
                  status="solved" if k else "", met=3 if k else -1)
    data = encode_batch(**fields)  # int64 coords from the search: the wire's int32
    assert data == encode(NodeBatch(**fields))
    assert decode(data) == NodeBatch(**fields)


def test_a_batch_of_the_wrong_shapes_is_not_sent() -> None:
    with pytest.raises(ProtocolError):
        encode_batch(session="s", role="X", seq=0, expansions=0, coords=np.zeros((2, 2), int), g=np.zeros(2),
                     frontier_lo=(0, 0, 0), frontier_hi=(0, 0, 0))
    with pytest.raises(ProtocolError):
        encode_batch(session="s", role="X", seq=0, expansions=0, coords=np.zeros((2, 3), int), g=np.zeros(3),
                     frontier_lo=(0, 0, 0), frontier_hi=(0, 0, 0))


def test_a_message_that_fails_to_pack_leaves_nothing_for_the_next() -> None:
    bad = Termination(session="s", role="X", own=(1, 2, 3), theirs=(1, 2, 3), round=0, cost=1.0)
    object.__setattr__(bad, "cost", object())  # past its checks: msgpack refuses it midway
    with pytest.raises(TypeError):
        encode(bad)
    good = Termination(session="s", role="X", own=(1, 2, 3), theirs=(1, 2, 3), round=0, cost=1.0)
    assert decode(encode(good)) == good


def test_batch_arrays_are_read_only_little_endian() -> None:
    b = decode(bytes.fromhex(GOLDEN["batch"]))
    assert isinstance(b, NodeBatch)
    assert b.coords.dtype == np.dtype("<i4") and not b.coords.flags.writeable
    assert b.coords.tolist() == [[787, 184, 45], [780, 186, 49]]


def test_keys_carry_the_session_and_are_valid_zenoh_keys() -> None:
    import zenoh
    k = keys.batch("s-0001", "X")
    assert k == "ma2k/session/s-0001/batch/X"
    for key in (k, keys.term("s-0001", "Y"), keys.half("s-0001", "X"), keys.ready("s-0001", "Y"),
                keys.parent("s-0001"), keys.searcher_token("a"), keys.searcher_request("a"),
                keys.searcher_status("a"), keys.searchers(), keys.everything()):
        zenoh.KeyExpr(key)
    assert keys.batch("s1", "X", prefix="lab/arm1") == "lab/arm1/session/s1/batch/X"


@pytest.mark.parametrize("bad", ["a*b", "a/b", "", "$x", "x" * 65])
def test_keys_refuse_chunks_that_would_escape_their_place(bad: str) -> None:
    with pytest.raises(ProtocolError):
        keys.batch(bad, "X")


def test_keys_refuse_bad_prefix_and_role() -> None:
    with pytest.raises(ProtocolError):
        keys.batch("s", "X", prefix="a//b")
    with pytest.raises(ProtocolError):
        keys.batch("s", "Q")
