"""Recorded sessions (tests/data/*.mcap, made by tests/data/record-sessions.sh) replayed.

The recording holds a real distributed lockstep plan of one-wall: both requests, every
node batch, the termination, both half paths and the parent's result, as they crossed
the bus.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ma2k_bus.proto import HalfPath, NodeBatch, PlanRequest, PlanResult, Termination, decode, keys
from ma2k_bus.bus.record import read
from ma2k_bus.search.bidirectional import NodeBatch as CoreBatch
from ma2k_bus.searcher.service import searcher_for

DATA = Path(__file__).parents[1] / "data"
RECORDING = DATA / "one-wall-lockstep.mcap"


def messages() -> list:
    return [decode(f.payload) for f in read(RECORDING)]


def by_kind(msgs: list, cls: type, role: str | None = None) -> list:
    out = [m for m in msgs if isinstance(m, cls) and (role is None or m.role == role)]
    return sorted(out, key=lambda m: getattr(m, "seq", 0))


def test_every_stored_frame_decodes_with_the_current_decoder() -> None:
    frames = list(read(RECORDING))
    assert len(frames) > 100
    for f in frames:
        msg = decode(f.payload)
        if isinstance(msg, PlanResult):  # the parent's, on the session's result key
            assert f.key == keys.result(msg.session)
        else:
            assert f.key.endswith(f"/{msg.role}")
    times = [f.time_ns for f in frames]
    assert times == sorted(times)


def test_the_recording_is_one_whole_session() -> None:
    msgs = messages()
    assert len({m.session for m in msgs}) == 1
    for role in ("X", "Y"):
        seqs = [b.seq for b in by_kind(msgs, NodeBatch, role)]
        assert seqs == list(range(len(seqs))), f"{role}: batches missing"
        assert by_kind(msgs, NodeBatch, role)[-1].final
    assert len(by_kind(msgs, HalfPath)) == 2 and len(by_kind(msgs, PlanRequest)) == 2
    saved = json.loads((DATA / "one-wall-lockstep.json").read_text())
    assert saved["stats"]["messages"] == len(by_kind(msgs, NodeBatch))


@pytest.mark.parametrize("role", ["X", "Y"])
def test_replaying_the_peer_into_a_fresh_searcher_reproduces_its_side_exactly(role: str) -> None:
    msgs = messages()
    peer = "Y" if role == "X" else "X"
    (req,) = by_kind(msgs, PlanRequest, role)
    recorded = by_kind(msgs, NodeBatch, role)
    incoming = by_kind(msgs, NodeBatch, peer)
    core = searcher_for(req)
    produced: list[tuple] = []
    outcome = None
    for r in range(len(recorded)):
        if r >= 1:  # lockstep: the peer's batch of the round before
            b = incoming[r - 1]
            core.receive(CoreBatch(b.coords, b.g))
            if b.final:
                produced.append((core.take_batch(), core.expanded, "stopped"))
                break
        outcome = core.run_round()
        produced.append((core.take_batch(), core.expanded, outcome.value if outcome else ""))
        if outcome is not None:
            break
    assert len(produced) == len(recorded)
    for (batch, expanded, status), rec in zip(produced, recorded):
        np.testing.assert_array_equal(batch.coords, rec.coords)
        np.testing.assert_array_equal(batch.g, rec.g)
        assert (expanded, status) == (rec.expansions, rec.status)
    (half,) = by_kind(msgs, HalfPath, role)
    terms = by_kind(msgs, Termination)
    assert len(terms) == 1
    term = terms[0]
    if term.role == role:  # this side met: same meeting, path to its own node
        assert core.meeting is not None
        assert (core.meeting.own, core.meeting.opposite) == (term.own, term.theirs)
        node = term.own
    else:                  # the peer met: path to the node of ours it named
        node = term.theirs
    np.testing.assert_array_equal(core.half_path(node), half.path)


def test_record_and_replay_through_the_bus_carry_every_frame(tmp_path) -> None:
    import subprocess
    import sys

    from ma2k_bus.bus import BusOptions, free_tcp_endpoint, open_session
    from ma2k_bus.bus.record import Recorder

    ep = free_tcp_endpoint()
    cli = [sys.executable, "-m", "ma2k_bus.cli"]
    router = subprocess.Popen(cli + ["router", "--listen", ep], stdout=subprocess.DEVNULL)
    try:
        bus = open_session(BusOptions(connect=(ep,)))
        out = tmp_path / "again.mcap"
        rec = Recorder(bus, out, key_expr="ma2k/**")
        done = subprocess.run(cli + ["replay", str(RECORDING), "--fast", "--connect", ep],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        original = list(read(RECORDING))
        assert f"{len(original)} samples published" in done.stdout
        # the recorder runs in this process: wait for its queue to reach the count
        import time
        end = time.monotonic() + 10
        while rec.count < len(original) and time.monotonic() < end:
            time.sleep(0.01)
        rec.close()
        bus.close()
        again = list(read(out))
        per_key = lambda frames: {k: [f.payload for f in frames if f.key == k] for k in {f.key for f in frames}}
        assert per_key(again) == per_key(original)
    finally:
        router.terminate()
        router.wait(timeout=10)


def test_a_broken_recording_is_a_clear_error(tmp_path) -> None:
    from ma2k_bus.errors import ConfigError
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(ConfigError, match="MCAP"):
        list(read(bad))
    with pytest.raises(ConfigError, match="cannot read"):
        list(read(tmp_path / "missing.mcap"))
