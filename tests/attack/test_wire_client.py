"""The attacker's client speaks the project's protocol: its messages decode, its keys
agree, its tags verify. Without this an attack could be refused for a typo of the
client's rather than by the system's defences."""

from __future__ import annotations

import numpy as np
import wire
from fuzz import seeds

from ma2k_bus.proto import HalfPath, PlanRequest, RobotCommand, decode
from ma2k_bus.proto.auth import PEERS, KeyPair, parent_label, tag, verify


CLASSES = {"request": "PlanRequest", "batch": "NodeBatch", "term": "Termination", "half": "HalfPath",
           "result": "PlanResult", "robot-cmd": "RobotCommand", "robot-status": "RobotStatus", "announce": "Announce"}


def test_every_message_the_client_builds_is_well_formed() -> None:
    key = wire.Keys().public
    for family in seeds("s1", "r1", key).values():
        for kind, body in family:
            msg = decode(wire.pack(kind, body))  # raises on anything malformed
            assert type(msg).__name__ == CLASSES[kind]
    req = decode(wire.pack("request", wire.request(session="s1", role="Y", peer="p", start=[1, 2, 3], goal=[4, 5, 6],
                                                     parent_key=key, peer_key=key)))
    assert isinstance(req, PlanRequest) and req.role == "Y" and req.parent_key == key
    cmd = decode(wire.pack("robot-cmd", wire.robot_command(robot="r1", command="execute",
                                                           micro_steps=[[1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12]])))
    assert isinstance(cmd, RobotCommand) and cmd.micro_steps.tolist() == [[1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12]]


def test_the_forged_halves_are_the_straight_line_in_arcs_of_one_step() -> None:
    hx, hy = wire.forged_halves([500, 167, 303], [787, 184, 45], 7)
    assert hx[0] == (500, 167, 303) and hy[0] == (787, 184, 45) and hx[-1] == hy[-1]
    for half in (hx, hy):
        assert np.abs(np.diff(np.array(half), axis=0)).max() <= 7
    msg = decode(wire.pack("half", wire.half(session="s1", role="X", path=hx, theirs=hy[-1])))
    assert isinstance(msg, HalfPath) and msg.path.tolist() == [list(p) for p in hx]


def test_the_clients_key_agreement_and_tags_are_the_projects() -> None:
    mine, theirs = wire.Keys(), KeyPair()
    for label in (parent_label("X"), parent_label("Y"), PEERS):
        key = mine.shared(theirs.public, "s1", label)
        assert key == theirs.session_key(mine.public, "s1", label)
        payload = wire.pack("batch", wire.batch(session="s1", role="X", seq=0))
        assert verify(key, payload, wire.tag(key, payload)) and wire.tag(key, payload) == tag(key, payload)
    assert mine.shared(theirs.public, "s1", PEERS) != mine.shared(theirs.public, "s2", PEERS)
