"""What one lockstep round costs on a bus: ``ma2k bench bus``.

Two probe processes play X and Y of a lockstep session with no search in between: in
round r each waits for the peer's batch of round r − 1, then publishes its own. They use
the searchers' own path end to end — the session's batch keys, the reliable blocking
publishers, a batch's bytes made as a searcher makes them
(:func:`~ma2k_bus.proto.messages.encode_batch`), tagged (:mod:`ma2k_bus.proto.auth`;
the probes share a key made from the session id, which measures the cost, not the
security) and decoded, the verifying inbox, readiness through liveliness — so a round takes what a searcher's round adds to its
expansions when it waits for the peer: encoding, the trip through the router, decoding,
the hand-over between threads. Each side also reports the CPU time per round of each step
on its own thread (encode, tag, put, and the verify + decode its peer's inbox does with a
batch of that size, timed here) and its whole process's CPU per round (Zenoh's threads
included). With the ``direct`` link there is no router: X is a peer listening on an
endpoint and Y a client connected to it (what a searcher-to-searcher link would be).
``python -m ma2k_bus.studies.busprobe SIDE ...`` is one probe; it prints one JSON line.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from typing import Any

import numpy as np

from ma2k_bus.bus import BusOptions, Inbox, Presence, open_session, publisher
from ma2k_bus.proto import NodeBatch, decode, keys
from ma2k_bus.proto.messages import encode_batch
from ma2k_bus.proto.auth import tag, verify

_WAIT_S = 10.0  # for the peer's token and each of its batches


def probe(options: BusOptions, *, session: str, role: str, rounds: int, nodes: int,
          prefix: str = keys.DEFAULT_PREFIX) -> dict[str, Any]:
    """Play ``role`` (X or Y) of a probe session for ``rounds`` lockstep rounds, batches of
    ``nodes`` nodes; the times of the rounds after the first, in microseconds."""
    peer = "Y" if role == "X" else "X"
    bus = open_session(options)
    try:
        shared = hashlib.sha256(f"ma2k bench bus {session}".encode()).digest()
        inbox = Inbox(bus, keys.batch(session, peer, prefix),
                      verify=lambda key, payload, attachment: verify(shared, payload, attachment))
        presence = Presence(bus, keys.session_root(session, prefix) + "/**")
        pub = publisher(bus, keys.batch(session, role, prefix))
        token = bus.liveliness().declare_token(keys.ready(session, role, prefix))
        try:
            if not presence.wait(lambda alive: keys.ready(session, peer, prefix) in alive, _WAIT_S):
                raise TimeoutError(f"probe {peer} did not appear within {_WAIT_S:g} s")
            coords = np.zeros((nodes, 3), dtype=np.int32)
            g = np.zeros(nodes, dtype=np.float64)
            stamps = []
            size = 0
            # CPU time (this thread) of each step of a round, and the whole process's
            cpu = {"encode": 0.0, "tag": 0.0, "put": 0.0, "decode": 0.0}
            clock = time.thread_time
            cpu0 = wall0 = 0.0
            for r in range(rounds + 1):  # the last round's batch only closes the last wait
                if r:
                    got = inbox.get(_WAIT_S)
                    if not isinstance(got, NodeBatch) or got.seq != r - 1:
                        raise RuntimeError(f"round {r}: expected batch {r - 1} of {peer}, got {got!r}")
                if r == 1:
                    cpu0, wall0 = time.process_time(), time.perf_counter()
                stamps.append(time.perf_counter())
                t0 = clock()
                data = encode_batch(session=session, role=role, seq=r, expansions=0, coords=coords, g=g,
                                    frontier_lo=(0, 0, 0), frontier_hi=(0, 0, 0),
                                    status="stopped" if r == rounds else "")
                t1 = clock()
                attachment = tag(shared, data)
                t2 = clock()
                pub.put(data, attachment=attachment)
                t3 = clock()
                # what the receiver's inbox does with a batch of this size: verify, decode
                verify(shared, data, attachment)
                decode(data)
                t4 = clock()
                if r:
                    cpu["encode"] += t1 - t0
                    cpu["tag"] += t2 - t1
                    cpu["put"] += t3 - t2
                    cpu["decode"] += t4 - t3
                size = size or len(data)
            process_cpu = time.process_time() - cpu0
            wall = time.perf_counter() - wall0
            inbox.get(_WAIT_S)  # the peer's last batch: it saw ours, so both may leave
        finally:
            token.undeclare()
            presence.close()
    finally:
        bus.close()
    rounds_us = np.diff(np.array(stamps[1:])) * 1e6  # round 0 waits for nothing
    n = max(1, rounds)
    return {"role": role, "rounds": int(len(rounds_us)), "nodes": nodes, "bytes": size,
            "p50_us": float(np.percentile(rounds_us, 50)), "p90_us": float(np.percentile(rounds_us, 90)),
            "mean_us": float(rounds_us.mean()), "max_us": float(rounds_us.max()),
            **{f"{k}_cpu_us": v / n * 1e6 for k, v in cpu.items()},
            "process_cpu_us": process_cpu / n * 1e6, "cpu_share": process_cpu / wall if wall > 0 else None}


def main(argv: list[str]) -> int:
    """``python -m ma2k_bus.studies.busprobe ROLE SESSION ROUNDS NODES PREFIX CONFIG|- SECURE|- LINK ENDPOINT...``
    (SECURE: a folder of credentials; the probe joins as a searcher in the secure profile;
    LINK: ``router`` — a client of the router at ENDPOINT — or ``direct`` — no router: X
    listens at ENDPOINT as a peer, Y connects to it as a client)"""
    role, session, rounds, nodes, prefix, config, secure, link, *endpoints = argv
    config_file = None if config == "-" else config
    if link == "direct":
        options = (BusOptions(mode="peer", listen=tuple(endpoints), connect=(), connect_timeout_s=_WAIT_S)
                   if role == "X" else BusOptions(connect=tuple(endpoints), connect_timeout_s=_WAIT_S))
    elif secure != "-":
        from ma2k_bus.bus.secure import bus_options
        options = bus_options(secure, "searcher", prefix=prefix, connect=endpoints, config_file=config_file,
                              connect_timeout_s=_WAIT_S)
    else:
        options = BusOptions(connect=tuple(endpoints), config_file=config_file, connect_timeout_s=_WAIT_S)
    row = probe(options, session=session, role=role, rounds=int(rounds), nodes=int(nodes), prefix=prefix)
    print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
