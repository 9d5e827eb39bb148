"""Hostile messages at the processes' queryables: every one answered, small, at the cost of
at most one bounded log line, and the process goes on.
"""

from __future__ import annotations

import os
from importlib import resources
from typing import Any

import pytest
import wire
from attack_rig import PREFIX, Rig

#: a refusal may quote "a few hundred characters" of a bad value; with the rest of the
#: error message and msgpack's framing, an answer stays under this
SMALL = 1024
BIG = 1_000_000

REQUEST_KEY = f"{PREFIX}/searcher/sa/request"
COMMAND_KEY = f"{PREFIX}/robot/r-plain/command"


def request_body(**over: Any) -> dict[str, Any]:
    body = wire.request(session="hostile", role="X", peer="sb", start=[500, 167, 303], goal=[787, 184, 45],
                        parent_key=wire.Keys().public, peer_key=wire.Keys().public)
    body.update(over)
    return body


def command_body(**over: Any) -> dict[str, Any]:
    return wire.robot_command(robot="r-plain", command=over.pop("command", "status"), **over)


def refused_small(answer: wire.Answer, what: str) -> dict[str, Any]:
    assert answer.answered, f"{what}: no answer"
    assert not answer.ok, f"{what}: accepted"
    size = len(answer.replies[0][1])
    assert size <= SMALL, f"{what}: an answer of {size} bytes"
    body = answer.body
    assert body["k"] == "error", body
    return body


HUGE_REQUESTS = {
    "session": dict(session="s" * BIG), "peer": dict(peer="p" * BIG), "role": dict(role="r" * BIG),
    "mode": dict(mode="m" * BIG), "start": dict(start=list(range(100_000))), "k1": dict(k1="k" * BIG),
    "boxes": dict(boxes=[{"name": "b" * 5000, "lo": [0.0, 0.0, 0.0], "hi": [1.0, 1.0, 1.0]}] * 100),
    "many boxes": dict(boxes=[{"name": "b", "lo": [0.0, 0.0, 0.0], "hi": [1.0, 1.0, 1.0]}] * 100_000),
    "arm": dict(arm="x" * 70_000), "unknown field": {"z" * BIG: 1}, "parent_key": dict(parent_key=b"\x01" * BIG),
}


@pytest.mark.parametrize("field", sorted(HUGE_REQUESTS))
def test_a_request_with_a_huge_bad_value_is_refused_in_a_small_answer(rig: Rig, field: str) -> None:
    payload = wire.pack("request", request_body(**HUGE_REQUESTS[field]))
    refused_small(wire.ask(rig.bus, REQUEST_KEY, payload), field)
    assert rig.searcher_status("sa")["state"] == "idle"


HUGE_COMMANDS = {
    "robot": dict(robot="r" * BIG), "command": dict(command="c" * BIG), "session": dict(session="s" * BIG),
    "commander": dict(command="park", commander="c" * 100_000),
    "sequence": dict(command="sequence", sequence="garbage " * 500_000),
    "sequence line": dict(command="sequence", sequence="MA2K-SEQUENCE 1\nSTEP 0 " + "RATE 7 " * 300_000 + "\nEND\n"),
    "increments": dict(command="jog", increments=list(range(100_000))),
    "micro_steps": dict(command="execute", micro_steps=b"\x01" * (BIG + 1)),
    "interval_s": dict(interval_s="i" * BIG),
}


@pytest.mark.parametrize("field", sorted(HUGE_COMMANDS))
def test_a_robot_command_with_a_huge_bad_value_is_refused_in_a_small_answer(rig: Rig, field: str) -> None:
    over = dict(HUGE_COMMANDS[field])
    body = wire.robot_command(robot=over.pop("robot", "r-plain"), command=over.pop("command", "status"), **over)
    refused_small(wire.ask(rig.bus, COMMAND_KEY, wire.pack("robot-cmd", body)), field)
    assert rig.robot_status("r-plain")["state"] in ("idle", "fault")


#: arm texts that are not an arm model; a pair is a change to the shipped model
NOT_AN_ARM: dict[str, str | tuple[str, str]] = {
    "not toml": "[[[ this is not TOML",
    "unterminated": 'name = "',
    "deeply nested": "a = " + "[" * 30_000,
    "toml, not an arm": "a = 1",
    "no joints": 'name = "x"\njoint = []\n',
    "nan speed": ("max_speed_deg_s = 45.0", "max_speed_deg_s = nan"),
    "inverted range": ("range_deg = [-135.0, 135.0]", "range_deg = [135.0, -135.0]"),
    "units_max 0": ("units_max = 999", "units_max = 0"),
    "units_max text": ("units_max = 999", 'units_max = "999"'),
    "a kind that is a number": ('kind = "major"', "kind = 7"),
}


@pytest.mark.parametrize("case", sorted(NOT_AN_ARM))
def test_an_arm_that_is_not_a_toml_arm_model_is_answered_naming_arm(rig: Rig, case: str) -> None:
    arm = NOT_AN_ARM[case]
    if isinstance(arm, tuple):
        arm = resources.files("ma2k_bus.arm").joinpath("data/ma2000.toml").read_text().replace(*arm)
    log = rig.procs["sa"]
    before = log.log_bytes()
    body = refused_small(wire.ask(rig.bus, REQUEST_KEY, wire.pack("request", request_body(arm=arm))), case)
    assert body["parameter"] == "arm", body
    assert rig.searcher_status("sa")["state"] == "idle"
    new = log.log_text().encode()[before:].splitlines()
    assert len(new) <= 1 and all(len(line) <= 400 for line in new), f"{len(new)} log lines, {log.log_bytes() - before} bytes"


@pytest.mark.parametrize("version", [1.0, 2.0, True, "2", None, 2**40, -1])
def test_a_version_that_is_not_an_integer_one_or_two_is_refused(rig: Rig, version: Any) -> None:
    request = wire.pack("request", request_body(), version=version)
    body = refused_small(wire.ask(rig.bus, REQUEST_KEY, request), f"request v={version!r}")
    assert body["parameter"] == "v", body
    command = wire.pack("robot-cmd", command_body(command="park"), version=version)
    body = refused_small(wire.ask(rig.bus, COMMAND_KEY, command), f"command v={version!r}")
    assert body["parameter"] == "v", body


def _four_mb(kind: str, body: dict[str, Any]) -> list[bytes]:
    size = 4 * 1024 * 1024
    return [os.urandom(size),                                         # not msgpack
            wire.pack(kind, {**body, "session": "s" * size}),          # a huge bad value
            wire.pack(kind, {**body, "x" * size: 1}),                  # a huge field name
            wire.pack("x" * size, body)]                               # a huge kind


def test_a_4mb_message_costs_at_most_one_bounded_log_line(rig: Rig) -> None:
    targets = {"sa": (REQUEST_KEY, _four_mb("request", request_body())),
               "r-plain": (COMMAND_KEY, _four_mb("robot-cmd", command_body()))}
    procs = {name: rig.procs[name] for name in targets} | {"router": rig.router}
    before = {name: p.log_bytes() for name, p in procs.items()}
    sent = 0
    for key, payloads in targets.values():
        for payload in payloads * 2:
            refused_small(wire.ask(rig.bus, key, payload, timeout=30.0), f"4 MB on {key}")
            sent += 1
    # and on the keys of a session nobody runs, and of a searcher that is not there
    for key in (f"{PREFIX}/session/nobody/batch/X", f"{PREFIX}/searcher/sa/status"):
        wire.publish(rig.bus, key, os.urandom(4 * 1024 * 1024))
    assert rig.searcher_status("sa")["state"] == "idle" and rig.robot_status("r-plain")
    for name, p in procs.items():
        new = p.log_text().encode()[before[name]:].decode(errors="replace").splitlines()
        assert len(new) <= len(targets[name][1]) * 2 if name in targets else not new, (name, new)
        assert all(len(line) <= 400 for line in new), (name, max(map(len, new)))
