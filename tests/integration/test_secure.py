"""The secure profile on loopback: a real router with mutual TLS and the access control,
a real session per role, and what each role can and cannot do seen from the receiving
side (a denied message vanishes at the router without a word to its sender).

Every "cannot" is shown beside a "can" through the same router: the allowed message
arrives, the denied one does not.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from ma2k_bus.bus import BusOptions, Presence, open_session, secure
from ma2k_bus.bus.credentials import make_credentials
from ma2k_bus.bus.record import read
from ma2k_bus.errors import ConfigError
from ma2k_bus.planner import plan_bidirectional
from ma2k_bus.proto import keys
from ma2k_bus.world import load_scenario

P = keys.DEFAULT_PREFIX
CLI = [sys.executable, "-m", "ma2k_bus.cli"]
RECORDING = Path(__file__).parents[1] / "data" / "one-wall-lockstep.mcap"
WAIT_S = 10.0    # for what must arrive
SETTLE_S = 0.3   # after the allowed messages arrived, for a denied one that would have come too


@dataclass
class Net:
    creds: Path
    endpoint: str
    sessions: dict[str, zenoh.Session]

    def join(self, role: str) -> zenoh.Session:
        session = open_session(secure.bus_options(self.creds, role, connect=(self.endpoint,),
                                                  connect_timeout_s=WAIT_S))
        self.sessions[f"{role}-{len(self.sessions)}"] = session
        return session


@pytest.fixture(scope="module")
def creds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("creds")
    make_credentials(folder)
    return folder


@pytest.fixture(scope="module")
def net(creds: Path) -> Iterator[Net]:
    endpoint, options = secure.embedded_router(creds)
    router = open_session(options)
    n = Net(creds, endpoint, {})
    try:
        yield n
    finally:
        for session in n.sessions.values():
            session.close()
        router.close()


def wait_for(predicate, what: str) -> None:
    end = time.monotonic() + WAIT_S
    while not predicate():
        assert time.monotonic() < end, f"{what} did not arrive within {WAIT_S:g} s"
        time.sleep(0.01)
    time.sleep(SETTLE_S)


def until(heard, say, what: str) -> None:
    """``say()`` again and again until ``heard()``: the way to know that the declarations
    a test relies on have reached the router (not a fixed sleep)."""
    end = time.monotonic() + WAIT_S
    while True:
        say()
        if heard():
            return
        assert time.monotonic() < end, f"{what} not heard within {WAIT_S:g} s"
        time.sleep(0.05)


def sid() -> str:
    return uuid.uuid4().hex[:12]


def test_only_the_role_that_owns_a_key_may_publish_on_it(net: Net) -> None:
    s = sid()
    targets = {keys.request(s, "X"): "parent", keys.result(s): "parent", keys.batch(s, "X"): "searcher",
               keys.term(s, "Y"): "searcher", keys.half(s, "X"): "searcher", keys.robot_status(f"r{s}"): "robotd"}
    got: list[tuple[str, str]] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            got.append((str(sample.key_expr), sample.payload.to_bytes().decode()))
    receiver = net.join("observer")
    sub = receiver.declare_subscriber(keys.session_root(s) + "/**", on_sample)
    sub_robot = receiver.declare_subscriber(keys.robot_token(f"r{s}") + "/**", on_sample)
    senders = {role: net.join(role) for role in ("observer", "robotd", "searcher", "parent")}
    probe = keys.result(f"probe{s}")  # under another session: not what the test counts
    receiver_probe = receiver.declare_subscriber(probe, on_sample)
    until(lambda: got, lambda: senders["parent"].put(probe, "parent"), "the parent's probe")
    until(lambda: len(got) >= 2 and keys.robot_status(f"r{s}") in {k for k, _ in got},
          lambda: senders["robotd"].put(keys.robot_status(f"r{s}"), "robotd"), "the robot daemon's probe")
    receiver_probe.undeclare()
    time.sleep(SETTLE_S)
    got.clear()
    for role, session in senders.items():
        for key in targets:
            session.put(key, role)
    expected = sorted((key, owner) for key, owner in targets.items())
    wait_for(lambda: len(got) >= len(expected), "the owners' samples")
    assert sorted(got) == expected
    sub.undeclare()
    sub_robot.undeclare()


def test_only_the_parent_may_ask_searchers_and_command_robots(net: Net) -> None:
    s = sid()
    asked: list[tuple[str, str]] = []
    searcher, robotd = net.join("searcher"), net.join("robotd")

    def serve(query: zenoh.Query) -> None:
        asked.append((str(query.key_expr), query.payload.to_bytes().decode()))
        query.reply(query.key_expr, b"ok")
    services = [searcher.declare_queryable(keys.searcher_request(s), serve),
                searcher.declare_queryable(keys.searcher_status(s), serve),
                robotd.declare_queryable(keys.robot_command(f"r{s}"), serve)]
    targets = [keys.searcher_request(s), keys.searcher_status(s), keys.robot_command(f"r{s}")]
    askers = {role: net.join(role) for role in ("parent", "searcher", "robotd", "observer")}
    for key in targets:  # every queryable known to the router before the test asks
        until(lambda: any(r.ok is not None for r in askers["parent"].get(key, payload="probe", timeout=1.0)),
              lambda: None, f"the queryable on {key}")
    asked.clear()
    pending = [(role, key, session.get(key, payload=role, timeout=1.0))
               for role, session in askers.items() for key in targets]
    answered = {(role, key): [r.ok.payload.to_bytes() for r in handler if r.ok is not None]
                for role, key, handler in pending}
    assert answered == {(role, key): [b"ok"] if role == "parent" else []
                        for role in askers for key in targets}
    assert sorted(asked) == sorted((key, "parent") for key in targets)
    for q in services:
        q.undeclare()


def test_only_searchers_serve_searcher_keys_and_only_robot_daemons_robot_keys(net: Net) -> None:
    s = sid()
    owners = {keys.searcher_request(s): "searcher", keys.searcher_status(s): "searcher",
              keys.robot_command(f"r{s}"): "robotd"}
    served = []
    for role in ("searcher", "robotd", "observer", "parent"):
        session = net.join(role)
        for key in owners:
            served.append(session.declare_queryable(key, lambda q, role=role: q.reply(q.key_expr, role)))
    parent = net.join("parent")
    for key, owner in owners.items():
        until(lambda: any(r.ok is not None for r in parent.get(key, timeout=1.0)), lambda: None, f"{owner} on {key}")
        time.sleep(SETTLE_S)  # the impostors declared theirs first: had they been let through, they are there too
        replies = parent.get(key, target=zenoh.QueryTarget.ALL, consolidation=zenoh.ConsolidationMode.NONE,
                             timeout=WAIT_S)
        assert [r.ok.payload.to_bytes().decode() for r in replies if r.ok is not None] == [owner], key
    for q in served:
        q.undeclare()


def test_only_searchers_and_robot_daemons_announce_themselves_as_such(net: Net) -> None:
    s = sid()
    parent = net.join("parent")
    searchers = Presence(parent, keys.searchers())
    robots = Presence(parent, keys.robot_token(keys.ANY))
    tokens = []
    for role in ("parent", "robotd", "observer", "searcher"):  # the rogues' ids sort first
        session = net.join(role)
        tokens.append(session.liveliness().declare_token(keys.searcher_token(f"0-{role}-{s}")))
    for role in ("parent", "searcher", "observer", "robotd"):
        session = net.join(role)
        tokens.append(session.liveliness().declare_token(keys.robot_token(f"0-{role}-{s}")))
    wait_for(lambda: keys.searcher_token(f"0-searcher-{s}") in searchers.alive()
             and keys.robot_token(f"0-robotd-{s}") in robots.alive(), "the real tokens")
    assert {k for k in searchers.alive() if s in k} == {keys.searcher_token(f"0-searcher-{s}")}
    assert {k for k in robots.alive() if s in k} == {keys.robot_token(f"0-robotd-{s}")}
    searchers.close()
    robots.close()
    for t in tokens:
        t.undeclare()


def test_a_searcher_or_robot_daemon_cannot_listen_to_plan_requests(net: Net) -> None:
    s = sid()
    seen: dict[str, list[str]] = {"observer": [], "searcher": [], "robotd": []}
    subs = []
    receivers = {role: net.join(role) for role in seen}
    for role, session in receivers.items():
        for key in (keys.session_root(s) + "/**", keys.request(s, keys.ANY)):
            subs.append(session.declare_subscriber(key, lambda sample, role=role: seen[role].append(
                str(sample.key_expr))))
    # declared after those on the same link, so heard only once the router has seen them
    batches: list[str] = []
    subs.append(receivers["searcher"].declare_subscriber(keys.batch(s, keys.ANY),
                                                         lambda sample: batches.append(str(sample.key_expr))))
    parent, peer = net.join("parent"), net.join("searcher")
    until(lambda: batches, lambda: peer.put(keys.batch(s, "Y"), b"a batch"), "the peer's batch")
    time.sleep(SETTLE_S)
    for role in seen:
        seen[role].clear()
    parent.put(keys.request(s, "X"), b"the plan request: a searcher must not learn sessions from it")
    wait_for(lambda: len(seen["observer"]) == 2, "the observer's samples")
    assert seen == {"observer": [keys.request(s, "X")] * 2, "searcher": [], "robotd": []}  # one per subscriber
    for sub in subs:
        sub.undeclare()


@pytest.mark.parametrize("who", ["no certificate", "another CA's certificate", "plain TCP"])
def test_a_client_without_the_deployments_credentials_cannot_join(net: Net, tmp_path: Path, who: str) -> None:
    tls = "transport/link/tls"
    if who == "no certificate":
        options = BusOptions(connect=(net.endpoint,), connect_timeout_s=2.0, extra={
            f"{tls}/root_ca_certificate": str(net.creds / "ca.pem")})
    elif who == "another CA's certificate":
        make_credentials(tmp_path)
        options = BusOptions(connect=(net.endpoint,), connect_timeout_s=2.0, extra={
            **secure.settings(tmp_path, "parent"), f"{tls}/root_ca_certificate": str(net.creds / "ca.pem")})
    else:
        options = BusOptions(connect=("tcp/" + net.endpoint.partition("/")[2],), connect_timeout_s=2.0)
    with pytest.raises(ConfigError, match="cannot join the bus"):
        open_session(options).close()


def test_a_secure_plan_runs_on_its_own_bus_and_executes(creds: Path) -> None:
    done = subprocess.run(CLI + ["plan", "--scenario", "one-wall", "--distributed", "--spawn", "--execute",
                                 "--secure", str(creds), "--json", "--no-speedup", "--find-timeout", "30"],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    reference = plan_bidirectional(load_scenario("one-wall"), k3=1.0, k4=100.0, k5=4)
    assert got["status"] == "solved" and got["micro_steps"] == reference.micro_steps.tolist()
    assert got["stats"]["executed"] is True and got["stats"]["final_position_error_units"] <= 10


def test_record_and_replay_in_the_secure_profile_carry_every_frame(net: Net, tmp_path: Path) -> None:
    out = tmp_path / "again.mcap"
    rec = subprocess.Popen(CLI + ["record", "--secure", str(net.creds), "--connect", net.endpoint,
                                  "--out", str(out)], stdout=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    try:
        assert rec.stdout is not None and "recording" in rec.stdout.readline()
        done = subprocess.run(CLI + ["replay", str(RECORDING), "--fast", "--secure", str(net.creds),
                                     "--connect", net.endpoint], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        original = list(read(RECORDING))
        assert f"{len(original)} samples published" in done.stdout
        time.sleep(SETTLE_S)  # the last samples reach the recorder
    finally:
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=10)
    per_key = lambda frames: {k: [f.payload for f in frames if f.key == k] for k in {f.key for f in frames}}  # noqa: E731
    assert per_key(list(read(out))) == per_key(original)


def test_bench_bus_probes_join_as_searchers(creds: Path) -> None:
    done = subprocess.run(CLI + ["bench", "bus", "--secure", str(creds), "--rounds", "20", "--json"],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in done.stdout.splitlines()]
    assert [(r["role"], r["rounds"]) for r in rows] == [("X", 19), ("Y", 19)]


def test_the_configurations_ma2k_certs_writes_work_as_config_files(tmp_path: Path) -> None:
    """For zenohd and --config users: the written json5 files alone are the profile."""
    done = subprocess.run(CLI + ["certs", "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    endpoint, _ = secure.embedded_router(tmp_path)  # a free port instead of the files' 7447
    router = open_session(BusOptions(config_file=str(tmp_path / "zenoh-router.json5"), mode="router",
                                     listen=(endpoint,)))
    opened = {}
    try:
        for role in ("parent", "searcher", "observer"):
            opened[role] = open_session(BusOptions(config_file=str(tmp_path / f"zenoh-{role}.json5"),
                                                   connect=(endpoint,), connect_timeout_s=WAIT_S))
        seen = Presence(opened["parent"], keys.searchers())
        rogue = opened["observer"].liveliness().declare_token(keys.searcher_token("0-observer"))
        real = opened["searcher"].liveliness().declare_token(keys.searcher_token("real"))
        wait_for(lambda: keys.searcher_token("real") in seen.alive(), "the searcher's token")
        assert seen.alive() == {keys.searcher_token("real")}
        seen.close()
        rogue.undeclare()
        real.undeclare()
    finally:
        for session in opened.values():
            session.close()
        router.close()
