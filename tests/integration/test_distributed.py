"""The distributed search for real: a router, two searcher processes, the parent, on loopback.

Processes are the real console entry point (``python -m ma2k_bus.cli``); readiness is
waited for through liveliness tokens, never a sleep.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import pytest

from ma2k_bus.bus import BusOptions, Presence, free_tcp_endpoint, open_session
from ma2k_bus.parent.run import BusError, DistributedOptions, plan_distributed
from ma2k_bus.planner import PlanOptions, plan_bidirectional
from ma2k_bus.proto import Announce, Error, decode, encode, keys
from ma2k_bus.searcher.service import group_rounds
from ma2k_bus.studies.bench import time_goes
from ma2k_bus.world import load_scenario

CLI = [sys.executable, "-m", "ma2k_bus.cli"]


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(CLI + list(args), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Bus:
    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.endpoint = free_tcp_endpoint()
        self.router = start("router", "--listen", self.endpoint)
        self.session = open_session(BusOptions(connect=(self.endpoint,)))
        self.presence = Presence(self.session, keys.searchers(prefix))
        self.searchers: dict[str, subprocess.Popen] = {}

    def add_searcher(self, sid: str) -> None:
        self.searchers[sid] = start("searcher", "--id", sid, "--connect", self.endpoint, "--prefix", self.prefix)
        token = keys.searcher_token(sid, self.prefix)
        assert self.presence.wait(lambda alive: token in alive, timeout=30), f"{sid} never came up"

    def options(self, **kw) -> DistributedOptions:
        return DistributedOptions(bus=BusOptions(connect=(self.endpoint,)), prefix=self.prefix,
                                  find_timeout_s=kw.pop("find_timeout_s", 10.0), **kw)

    def status(self, sid: str) -> Announce:
        replies = list(self.session.get(keys.searcher_status(sid, self.prefix), timeout=5))
        msg = decode(replies[0].ok.payload.to_bytes())
        assert isinstance(msg, Announce)
        return msg

    def close(self) -> None:
        for p in self.searchers.values():
            stop(p)
        self.presence.close()
        self.session.close()
        stop(self.router)


@pytest.fixture(scope="module")
def bus() -> Iterator[Bus]:
    b = Bus("t1")
    b.add_searcher("sa")
    b.add_searcher("sb")
    yield b
    b.close()


def test_lockstep_over_the_bus_reproduces_the_in_process_run(bus: Bus) -> None:
    sc = load_scenario("one-wall")
    reference = plan_bidirectional(sc, k3=1.0, k4=100.0, k5=4)
    for _ in range(2):  # the same searchers serve plan after plan
        got = plan_distributed(sc, distributed=bus.options(k3=1.0, k4=100.0, k5=4, mode="lockstep"))
        assert got.solved, got.reason
        np.testing.assert_array_equal(got.micro_steps, reference.micro_steps)
        for key in ("nodes_x", "nodes_y", "rounds", "per_side"):  # messages: the bus adds the loser's "stopped" batch
            assert got.extra[key] == reference.extra[key], key
        # each side's counters came in its half path: the totals are counts, not zeros
        for key in ("nodes_generated", "nodes_expanded", "nodes_stored", "repeats", "redirects",
                    "revised_descendants", "path_length", "cost"):
            assert getattr(got.stats, key) == getattr(reference.stats, key), key
        assert got.extra["messages"] > 0 and got.extra["bytes"] > 0
    assert bus.status("sa").plans_served >= 2 and bus.status("sa").state == "idle"


@pytest.mark.parametrize("name", ["bin-over-wall", "pillar-tables"])
def test_a_whole_arm_plan_over_the_bus_is_the_in_process_one_and_passes_the_dense_check(bus: Bus, name) -> None:
    from whole_arm_check import dense_problems, scenario_file
    sc = load_scenario(name)
    reference = plan_bidirectional(sc, k3=1.0, k4=100.0, k5=4)
    got = plan_distributed(sc, distributed=bus.options(k3=1.0, k4=100.0, k5=4, mode="lockstep"))
    assert got.solved, got.reason
    np.testing.assert_array_equal(got.micro_steps, reference.micro_steps)  # the searchers used the request's model
    assert got.extra["collision"] == "whole-arm"
    assert dense_problems(got.micro_steps, scenario_file(name), substeps=8, spacing=2.0) == []


def test_an_original_workspace_under_the_whole_arm_is_refused_before_any_searcher_works(bus: Bus) -> None:
    served = bus.status("sa").plans_served
    got = plan_distributed(load_scenario("one-wall"), options=PlanOptions(collision="whole-arm"),
                           distributed=bus.options())
    assert got.status.value == "invalid_start" and "the upper arm is in 'wall'" in got.reason
    assert bus.status("sa").plans_served == served


@pytest.mark.parametrize("meeting,lag", [("first", 1), ("first", 3), ("best", 2), ("best", 4), ("first", 7),
                                          ("best", 8)])
def test_lockstep_over_the_bus_reproduces_the_in_process_run_for_each_meeting_and_lag(
        bus: Bus, meeting: str, lag: int) -> None:
    # from lag 4 on a batch carries several rounds (lag // 2): the same search, fewer messages
    sc = load_scenario("two-obstacles")  # the trees meet in many places: "best" and "first" differ
    reference = plan_bidirectional(sc, k3=1.0, k4=100.0, k5=4, meeting=meeting, lag=lag)
    got = plan_distributed(sc, distributed=bus.options(k3=1.0, k4=100.0, k5=4, mode="lockstep",
                                                       meeting=meeting, lag=lag))
    assert got.solved, got.reason
    np.testing.assert_array_equal(got.micro_steps, reference.micro_steps)
    for key in ("nodes_x", "nodes_y", "rounds", "per_side", "meeting_side"):
        assert got.extra[key] == reference.extra[key], key
    assert (got.stats.path_length, got.extra["meet"], got.extra["lag"]) == (reference.stats.path_length,
                                                                            meeting, lag)
    # each side's batches: its rounds' in groups, and its last (the in-process run counts rounds)
    group = group_rounds(lag)
    assert got.extra["messages"] <= -(-reference.extra["messages"] // group) + 4, (
        group, got.extra["messages"], reference.extra["messages"])


def test_free_running_solves_with_a_valid_plan(bus: Bus) -> None:
    sc = load_scenario("three-obstacles")
    got = plan_distributed(sc, distributed=bus.options(k3=100.0, k4=1.0, mode="free"))
    assert got.solved, got.reason
    steps = got.micro_steps
    assert np.abs(np.diff(steps, axis=0)).max() <= 7
    assert tuple(steps[0]) == tuple(got.start_units) and tuple(steps[-1]) == tuple(got.goal_units)


def test_a_bad_request_is_refused_naming_the_parameter_and_the_searcher_goes_on(bus: Bus) -> None:
    key = keys.searcher_request("sb", bus.prefix)
    before = bus.status("sb").dropped
    replies = list(bus.session.get(key, payload=b"\x93garbage", timeout=5))
    err = decode(replies[0].err.payload.to_bytes())
    assert isinstance(err, Error) and err.code == "bad-request"
    # a well-formed request with an out-of-range K5, built by hand
    good = msgpack.unpackb(encode(_request_sample()), raw=False)
    good["k5"] = 0
    replies = list(bus.session.get(key, payload=msgpack.packb(good, use_bin_type=True), timeout=5))
    err = decode(replies[0].err.payload.to_bytes())
    assert isinstance(err, Error) and err.parameter == "k5"
    # garbage on a session's batch key reaches no one and harms no one
    bus.session.put(keys.batch("nosuch", "X", bus.prefix), b"\xff\xfe")
    assert bus.status("sb").dropped >= before + 2
    got = plan_distributed(load_scenario("one-wall"), distributed=bus.options())
    assert got.solved


def test_an_accepted_request_is_answered_busy_and_a_plan_without_its_parent_ends(bus: Bus) -> None:
    # a valid request sent by hand, with no parent token and no peer: the searcher says it
    # took the plan, then gives it up (the parent never appears) and is idle again
    key = keys.searcher_request("sb", bus.prefix)
    req = _request_sample()
    replies = list(bus.session.get(key, payload=encode(req), timeout=5))
    ok = decode(replies[0].ok.payload.to_bytes())
    assert isinstance(ok, Announce) and ok.state == "busy" and ok.session == req.session
    end = time.monotonic() + 30
    while bus.status("sb").state != "idle":
        assert time.monotonic() < end, "the searcher kept a plan whose parent never came"
        time.sleep(0.1)


def _request_sample():
    from proto_samples import samples_v2
    return samples_v2()["request"]


def test_a_request_without_session_keys_is_refused_naming_them(bus: Bus) -> None:
    from dataclasses import replace
    key = keys.searcher_request("sb", bus.prefix)
    for unkeyed in (replace(_request_sample(), parent_key=b""), replace(_request_sample(), peer_key=b"")):
        replies = list(bus.session.get(key, payload=encode(unkeyed), timeout=5))
        err = decode(replies[0].err.payload.to_bytes())
        assert isinstance(err, Error) and err.parameter == "parent_key" and "session keys" in err.message
    assert bus.status("sb").state == "idle"


# a long plan (three-obstacles with K5 = 1 and no pull between the trees: 3853 rounds),
# for faults to strike while it runs
LONG = dict(k3=0.0, k4=0.0, k5=1)


def _long_plan_struck(b: Bus, busy: str, strike, **options) -> object:
    """Run the long plan on ``b`` in a thread; once searcher ``busy`` serves it, call
    ``strike()``; the plan's result."""
    import threading
    outcome: dict[str, object] = {}
    opts = b.options(**LONG) if not options else DistributedOptions(
        bus=BusOptions(connect=(b.endpoint,)), prefix=b.prefix, **LONG, **options)
    t = threading.Thread(target=lambda: outcome.update(r=plan_distributed(load_scenario("three-obstacles"),
                                                                          distributed=opts)))
    t.start()
    deadline = time.monotonic() + 20
    while b.status(busy).state != "busy":
        assert time.monotonic() < deadline, "the plan never started"
    strike()
    t.join(timeout=90)
    assert not t.is_alive()
    return outcome["r"]


def _long_reference() -> object:
    return plan_bidirectional(load_scenario("three-obstacles"), **LONG)


def test_no_searchers_is_a_clear_error_within_the_find_timeout() -> None:
    b = Bus("t-empty")
    try:
        t0 = time.monotonic()
        with pytest.raises(BusError, match="idle searcher"):
            plan_distributed(load_scenario("one-wall"), distributed=b.options(find_timeout_s=1.0))
        assert time.monotonic() - t0 < 5.0
    finally:
        b.close()


def test_a_searcher_lost_mid_plan_is_survived_in_this_process_when_no_pair_is_left() -> None:
    b = Bus("t-lost")
    try:
        b.add_searcher("la")
        b.add_searcher("lb")
        result = _long_plan_struck(b, "la", b.searchers["la"].kill)
        # one searcher is left, no pair: the parent plans the same task in its own process,
        # on the lockstep schedule, and says so
        assert result.solved, result.reason  # type: ignore[attr-defined]
        attempts = result.extra["attempts"]  # type: ignore[attr-defined]
        assert "searcher la was lost" in attempts[0]["outcome"]
        assert attempts[-1]["searchers"] == ["in-process"] and result.extra["fallback"] == "in-process"  # type: ignore[attr-defined]
        np.testing.assert_array_equal(result.micro_steps, _long_reference().micro_steps)  # type: ignore[attr-defined]
        # the survivor notices its peer is gone and becomes idle again
        deadline = time.monotonic() + 20
        while b.status("lb").state != "idle":
            assert time.monotonic() < deadline, "the surviving searcher stayed busy"
    finally:
        b.close()


def test_garbage_on_a_running_sessions_keys_is_dropped_and_counted(bus: Bus) -> None:
    import threading

    from ma2k_bus.proto import NodeBatch
    sc = load_scenario("two-obstacles")
    reference = plan_bidirectional(sc, k3=1.0, k4=100.0, k5=4)
    before = {sid: bus.status(sid).dropped for sid in ("sa", "sb")}
    result: dict[str, object] = {}
    t = threading.Thread(target=lambda: result.update(
        r=plan_distributed(sc, distributed=bus.options(k3=1.0, k4=100.0, k5=4))))
    t.start()
    deadline = time.monotonic() + 20
    while (st := bus.status("sa")).state != "busy":
        assert time.monotonic() < deadline
    session = st.session
    foreign = NodeBatch(session="someone-else", role="X", seq=0, expansions=0,
                        coords=np.zeros((0, 3), dtype=np.int32), g=[], frontier_lo=(0, 0, 0),
                        frontier_hi=(0, 0, 0))
    wrong_version = msgpack.packb({"v": 99, "k": "batch"}, use_bin_type=True)
    for role in ("X", "Y"):
        for payload in (b"\x00\x01garbage", wrong_version, encode(foreign)):
            bus.session.put(keys.batch(session, role, bus.prefix), payload)
            bus.session.put(keys.term(session, role, bus.prefix), payload)
    t.join(timeout=60)
    r = result["r"]
    assert r.solved  # type: ignore[attr-defined]
    np.testing.assert_array_equal(r.micro_steps, reference.micro_steps)  # type: ignore[attr-defined]
    after = {sid: bus.status(sid).dropped for sid in ("sa", "sb")}
    assert sum(after.values()) - sum(before.values()) >= 6


def test_no_router_is_a_clear_error_within_the_find_timeout() -> None:
    port = free_tcp_endpoint()  # nothing listens there
    t0 = time.monotonic()
    done = subprocess.run(CLI + ["plan", "--scenario", "one-wall", "--distributed", "--connect", port,
                                 "--find-timeout", "2"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    waiting, error = done.stderr.strip().splitlines()  # what it waited for, then why it gave up
    assert waiting.startswith(f"ma2k plan: waiting for the router at {port}") and "cannot join the bus" in error
    assert time.monotonic() - t0 < 20


def test_bench_bus_times_lockstep_rounds_through_a_running_router(bus: Bus) -> None:
    # the searchers on this bus stay idle: the probe's session keys are its own
    dropped = bus.status("sa").dropped
    p = subprocess.run(CLI + ["bench", "bus", "--rounds", "40", "--nodes", "10", "--json",
                              "--connect", bus.endpoint, "--prefix", bus.prefix],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rows = [json.loads(line) for line in p.stdout.splitlines()]
    assert sorted(r["role"] for r in rows) == ["X", "Y"]
    for r in rows:
        assert r["rounds"] == 39 and r["nodes"] == 10 and r["placement"] == bus.endpoint
        assert 0 < r["p50_us"] <= r["p90_us"] <= r["max_us"] and r["bytes"] > 10 * 12
    assert bus.status("sa").state == "idle" and bus.status("sa").dropped == dropped


def test_bench_distributed_plans_on_the_searchers_behind_a_running_router(bus: Bus) -> None:
    p = subprocess.run(CLI + ["bench", "distributed", "--json", "--connect", bus.endpoint, "--prefix", bus.prefix,
                              "--scenario", "one-wall", "--heuristic", "B", "--meet", "best", "--lag", "4"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    rows = [json.loads(line) for line in p.stdout.splitlines()]
    placements = sorted(r["placement"] for r in rows)
    assert placements == ["2 searchers via " + bus.endpoint] * 2 + ["in-process"], placements
    inproc = next(r for r in rows if r["placement"] == "in-process")
    for r in rows:
        assert r["status"] == "solved" and r["lag"] == 4 and r["meet"] == "best", r
        if r["mode"] == "lockstep":  # the same search over the bus as in one process
            assert (r["nodes_x"], r["nodes_y"], r["micro_steps"]) == (inproc["nodes_x"], inproc["nodes_y"],
                                                                     inproc["micro_steps"])
        # where the time went: the parts are the plan's own and add up to no more than it
        split = time_goes(r)
        assert 0 < split["finish"] < r["time_s"] and r["sequential_search_s"] + r["sequential_finish_s"] < (
            r["sequential_time_s"])
        if r["placement"] == "in-process":
            assert 0 < split["search"] < r["time_s"] and split["floor"] == split["search"] / 2 + split["finish"]
        else:
            sides = r["time_split"]
            for role in "XY":
                side = sides[role]
                assert 0 < side["search_s"] and side["search_s"] + side["send_s"] + side["wait_s"] <= side["wall_s"]
                assert side["wall_s"] < r["time_s"]
            assert split["floor"] == max(split["search_x"], split["search_y"]) + split["finish"] < r["time_s"]
        assert split["floor_ratio"] == split["floor"] / r["sequential_time_s"]
    bad = subprocess.run(CLI + ["bench", "distributed", "--prefix", "x"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "give --connect too" in bad.stderr
    bad = subprocess.run(CLI + ["bench", "distributed", "--connect", "udp/127.0.0.1:abc"], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.startswith("ma2k bench: ")
    bad = subprocess.run(CLI + ["bench", "distributed", "--hosts", "--connect", bus.endpoint], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "--hosts makes its own hosts" in bad.stderr


def test_bench_bus_takes_a_zenoh_config_file(bus: Bus, tmp_path) -> None:
    deploy = (Path(__file__).parents[2] / "deploy" / "zenoh-client.json5").read_text()
    config = tmp_path / "client.json5"
    config.write_text(deploy.replace("tcp/ROUTER_HOST:7447", bus.endpoint))
    p = subprocess.run(CLI + ["bench", "bus", "--rounds", "10", "--json", "--config", str(config),
                              "--prefix", bus.prefix], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rows = [json.loads(line) for line in p.stdout.splitlines()]
    assert len(rows) == 2 and all(r["rounds"] == 9 and str(config) in r["placement"] for r in rows)


def test_bench_bus_with_its_own_router_and_bad_arguments() -> None:
    p = subprocess.run(CLI + ["bench", "bus", "--rounds", "20"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "embedded router" in p.stdout and len(p.stdout.splitlines()) == 4
    p = subprocess.run(CLI + ["bench", "bus", "--rounds", "1"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "at least 2 rounds" in p.stderr
    p = subprocess.run(CLI + ["bench", "bus", "--listen", "tcp/127.0.0.1:9"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2 and "do not listen" in p.stderr


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:  # the field after the state is the parent's pid
            kids.append(int(stat.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:  # a zombie (state Z) has ended; only its exit status waits to be collected
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_spawned_searchers_stop_when_their_parent_is_killed_outright() -> None:
    # a plan long enough to be killed in the middle: heuristic A on three-obstacles
    parent = subprocess.Popen(CLI + ["plan", "--scenario", "three-obstacles", "--distributed", "--spawn",
                                     "--heuristic", "A", "--k5", "1", "--no-speedup"],
                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        kids: list[int] = []
        while len(kids) < 2:
            assert time.monotonic() < deadline, "the searchers never started"
            kids = _children(parent.pid)
            time.sleep(0.05)
        time.sleep(1.0)  # into the plan
        assert parent.poll() is None, "the plan ended before it could be killed"
        parent.kill()  # SIGKILL: no clean-up runs in the parent
        parent.wait()
        deadline = time.monotonic() + 15
        while any(_alive(k) for k in kids):
            assert time.monotonic() < deadline, "a spawned searcher outlived its parent"
            time.sleep(0.1)
    finally:
        if parent.poll() is None:
            parent.kill()


def test_two_parents_at_once_on_four_searchers_both_plan() -> None:
    # both find the same two idle searchers first (they are taken in id order): the one
    # that loses a searcher to the other must give its claim back and take the other two
    import threading
    b = Bus("t2")
    try:
        for sid in ("sa", "sb", "sc", "sd"):
            b.add_searcher(sid)
        sc = load_scenario("one-wall")
        results: dict[int, object] = {}

        def run(i: int) -> None:
            try:
                results[i] = plan_distributed(sc, distributed=b.options(mode="lockstep", find_timeout_s=20.0))
            except Exception as exc:  # reported below
                results[i] = exc
        threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
        reference = plan_bidirectional(sc, k3=1.0, k4=100.0, k5=4)
        for i in range(2):  # each on two other searchers, or on the same two after the other
            got = results[i]
            assert not isinstance(got, Exception), f"parent {i}: {got}"
            assert got.solved and np.array_equal(got.micro_steps, reference.micro_steps)
    finally:
        b.close()


def test_a_second_searcher_with_a_running_ones_id_is_refused(bus: Bus) -> None:
    p = subprocess.run(CLI + ["searcher", "--id", "sa", "--connect", bus.endpoint, "--prefix", bus.prefix],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "already running" in p.stderr, p.stderr
    assert bus.status("sa").state == "idle"


def test_a_plan_past_its_time_limit_ends_as_time_limit_on_both_sides(bus: Bus) -> None:
    sc = load_scenario("three-obstacles")
    for mode in ("lockstep", "free"):
        # heuristic A and one expansion a round: a search of seconds, given 50 ms
        got = plan_distributed(sc, options=PlanOptions(k1=1.0, k2=1.0),
                               distributed=bus.options(mode=mode, k5=1, timeout_s=0.05))
        assert got.status.value == "time_limit", (mode, got.reason)
        for sid in ("sa", "sb"):
            deadline = time.monotonic() + 20
            while bus.status(sid).state != "idle":
                assert time.monotonic() < deadline, f"{sid} stayed busy"
                time.sleep(0.05)


def test_ctrl_c_stops_a_plan_and_a_searcher_still_waiting_for_its_router() -> None:
    # a searcher waits for its router for ever (zenoh.open does so, deaf to signals, in Rust)
    waiting = subprocess.Popen(CLI + ["searcher", "--connect", "tcp/127.0.0.1:9"], stdin=subprocess.DEVNULL,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    planning = subprocess.Popen(CLI + ["plan", "--scenario", "three-obstacles", "--distributed", "--spawn",
                                       "--heuristic", "A", "--k5", "1", "--no-speedup"],
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while len(_children(planning.pid)) < 2:  # the plan's searchers are up
            assert time.monotonic() < deadline and planning.poll() is None
            time.sleep(0.05)
        time.sleep(1.0)
        kids = _children(planning.pid)
        assert planning.poll() is None, "the plan ended before it could be interrupted"
        for proc in (waiting, planning):
            proc.send_signal(signal.SIGINT)
        for proc in (waiting, planning):
            _, err = proc.communicate(timeout=15)
            assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
        deadline = time.monotonic() + 15
        while any(_alive(k) for k in kids):
            assert time.monotonic() < deadline, "the plan's searchers outlived the interrupt"
            time.sleep(0.1)
    finally:
        for proc in (waiting, planning):
            if proc.poll() is None:
                proc.kill()


def test_a_router_restart_mid_plan_is_survived_within_the_time_limit() -> None:
    b = Bus("t-restart")
    try:
        b.add_searcher("ra")
        b.add_searcher("rb")
        notes: list[str] = []

        def restart() -> None:
            b.router.kill()
            b.router.wait()
            b.router = start("router", "--listen", b.endpoint)  # the same endpoint, a moment later
        r = _long_plan_struck(b, "ra", restart, timeout_s=60.0, notify=notes.append)
        assert r.solved, r.reason  # type: ignore[attr-defined]
        attempts = r.extra["attempts"]  # type: ignore[attr-defined]
        assert attempts[0]["outcome"].startswith("router lost") and len(attempts) == 2
        assert any(n.startswith("router lost mid-plan") for n in notes)
        np.testing.assert_array_equal(r.micro_steps, _long_reference().micro_steps)  # type: ignore[attr-defined]
    finally:
        b.close()


def test_a_searcher_lost_mid_plan_is_replaced_by_another_idle_one() -> None:
    b = Bus("t-replace")
    try:
        for sid in ("pa", "pb", "pc"):
            b.add_searcher(sid)
        r = _long_plan_struck(b, "pa", b.searchers["pa"].kill)
        assert r.solved, r.reason  # type: ignore[attr-defined]
        attempts = r.extra["attempts"]  # type: ignore[attr-defined]
        assert "searcher pa was lost" in attempts[0]["outcome"]
        assert attempts[-1]["searchers"] == ["pb", "pc"] and "fallback" not in r.extra  # type: ignore[attr-defined]
        np.testing.assert_array_equal(r.micro_steps, _long_reference().micro_steps)  # type: ignore[attr-defined]
    finally:
        b.close()
