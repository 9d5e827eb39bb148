"""A hostile client of the bus, written apart from the project: Zenoh and msgpack only.

``python rogue.py PLAN.json`` runs the plan of attack the JSON file describes and prints
one JSON line per phase on stdout:

- ``{"mode": "join"}``: try to join the bus at ``endpoint`` with the Zenoh ``settings``
  given (none, another CA's, plain TCP); prints whether it could.
- ``{"mode": "attack"}``: with ``settings`` (a stolen searcher's credentials, say) and an
  observer's ``watch`` settings to see the robot from outside:
  1. ``robot``: wait for the robot's status, send the ``command`` bytes (a robot command)
     to the robot's command key, wait, and report the replies and the robot's status
     before and after;
  2. ``ready``: subscribe to every session's node batches;
  3. ``injected``: on the first batch of a running plan, forge into that session a last
     batch with status ``no_path`` for each role and a half path for each role (the
     ``half`` template bytes with the session put in), each once without an attachment
     and once with a made-up one; report the session and the count.
"""

from __future__ import annotations

import json
import os
import queue
import sys
import time
from typing import Any

import msgpack
import zenoh


def config(endpoint: str, settings: dict[str, Any], timeout_ms: int) -> zenoh.Config:
    c = zenoh.Config()
    base = {"mode": "client", "connect/endpoints": [endpoint], "scouting/multicast/enabled": False,
            "connect/timeout_ms": timeout_ms, "connect/exit_on_failure": True}
    for key, value in {**base, **settings}.items():
        c.insert_json5(key, json.dumps(value))
    return c


def say(**what: Any) -> None:
    print(json.dumps(what), flush=True)


def join(plan: dict[str, Any]) -> None:
    try:
        zenoh.open(config(plan["endpoint"], plan["settings"], 3000)).close()
        say(phase="join", joined=True)
    except Exception as exc:
        say(phase="join", joined=False, error=str(exc).split(" at /")[0])


def attack(plan: dict[str, Any]) -> None:
    p, robot = plan["prefix"], plan["robot"]
    watch = zenoh.open(config(plan["endpoint"], plan["watch"], 60_000))
    statuses: queue.Queue[dict[str, Any]] = queue.Queue()
    watch_sub = watch.declare_subscriber(f"{p}/robot/{robot}/status",
                                         lambda s: statuses.put(msgpack.unpackb(s.payload.to_bytes())))
    before = statuses.get(timeout=60)
    rogue = zenoh.open(config(plan["endpoint"], plan["settings"], 60_000))
    replies = list(rogue.get(f"{p}/robot/{robot}/command", payload=bytes.fromhex(plan["command"]), timeout=2.0))
    time.sleep(1.0)  # a command that had arrived would have had the arm moving within a tick
    while not statuses.empty():  # the newest status
        after = statuses.get()
    pick = lambda s: {k: s[k] for k in ("state", "positions", "session", "progress", "total", "fault")}  # noqa: E731
    say(phase="robot", replies=len(replies), before=pick(before), after=pick(after))

    batches: queue.Queue[tuple[str, bytes]] = queue.Queue()
    sub = rogue.declare_subscriber(f"{p}/session/*/batch/*",
                                   lambda s: batches.put((str(s.key_expr), s.payload.to_bytes())))
    say(phase="ready")
    key, payload = batches.get(timeout=120)
    session = key.split("/")[-3]
    body = msgpack.unpackb(payload)
    half = msgpack.unpackb(bytes.fromhex(plan["half"]))
    forged = []
    for role in ("X", "Y"):
        last = {**body, "role": role, "seq": body["seq"] + 1, "status": "no_path"}
        forged.append((f"{p}/session/{session}/batch/{role}", msgpack.packb(last, use_bin_type=True)))
        forged.append((f"{p}/session/{session}/half/{role}",
                       msgpack.packb({**half, "session": session, "role": role}, use_bin_type=True)))
    sent = 0
    for fkey, fpayload in forged:
        rogue.put(fkey, fpayload)
        rogue.put(fkey, fpayload, attachment=os.urandom(32))
        sent += 2
    say(phase="injected", session=session, sent=sent)
    sub.undeclare()
    watch_sub.undeclare()
    time.sleep(0.5)  # the last puts leave before the session closes
    rogue.close()
    watch.close()


if __name__ == "__main__":
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    {"join": join, "attack": attack}[spec["mode"]](spec)
