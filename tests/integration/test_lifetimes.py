"""The processes ``plan --spawn`` starts stop cleanly however they are told to.

A searcher or robot daemon started with ``--exit-with-parent`` stops on SIGTERM, on the
end of its standard input, or on both at once (what :class:`Spawned` does), and a
success looks like one: exit status 0 and nothing on stderr but its own log lines. (A
helper thread blocked reading standard input used to make interpreter shutdown abort
with "Fatal Python error: _enter_buffered_busy" whenever the signal came before the end
of standard input.) Real router, real subprocesses; readiness through liveliness tokens.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Iterator

import pytest

from ma2k_bus.bus import BusOptions, Presence, free_tcp_endpoint, open_session
from ma2k_bus.parent.run import Spawned
from ma2k_bus.proto import keys

CLI = [sys.executable, "-m", "ma2k_bus.cli"]
PREFIX = "lifetimes"
# how each child is told to stop: SIGTERM with its stdin left open (its parent alive),
# its stdin closed (its parent gone), both at once (Spawned.close)
WAYS = ("signal", "stdin", "both")


@pytest.fixture(scope="module")
def bus() -> Iterator[tuple[str, Presence]]:
    endpoint = free_tcp_endpoint()
    router = open_session(BusOptions(mode="router", listen=(endpoint,)))
    client = open_session(BusOptions(connect=(endpoint,)))
    presence = Presence(client, keys.everything(PREFIX))
    yield endpoint, presence
    presence.close()
    client.close()
    router.close()


def _start(kind: str, name: str, endpoint: str) -> subprocess.Popen:
    who = ["searcher", "--id", name, "--log-level", "WARNING"] if kind == "searcher" else ["robotd", "--robot-id", name]
    return subprocess.Popen(CLI + who + ["--connect", endpoint, "--prefix", PREFIX, "--exit-with-parent"],
                            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _stop(proc: subprocess.Popen, way: str) -> tuple[int, str]:
    if way in ("signal", "both"):
        proc.send_signal(signal.SIGTERM)
    if way in ("stdin", "both"):
        assert proc.stdin is not None
        proc.stdin.close()
    try:  # stdin stays open through the wait when it is not the way (a few log lines fit the pipe)
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"did not stop on {way}")
    assert proc.stderr is not None and proc.stdin is not None
    err = proc.stderr.read()
    proc.stdin.close()
    return proc.returncode, err.decode(errors="replace")


@pytest.mark.parametrize("kind", ["searcher", "robotd"])
def test_a_spawned_process_stops_cleanly_on_a_signal_on_the_end_of_stdin_or_both(bus, kind: str) -> None:
    endpoint, presence = bus
    token = keys.searcher_token if kind == "searcher" else keys.robot_token
    names = [f"{kind}-{way}" for way in WAYS]
    procs = {name: _start(kind, name, endpoint) for name in names}  # all at once: seconds, not minutes
    try:
        wanted = {token(name, PREFIX) for name in names}
        assert presence.wait(lambda alive: wanted <= alive, timeout=60), "not every process came up"
        for name, proc in procs.items():
            way = name.split("-")[1]
            code, err = _stop(proc, way)
            assert "Fatal Python error" not in err and "Traceback" not in err, (name, err)
            assert code == 0, (name, code, err)
            if kind == "searcher":  # at --log-level WARNING it has nothing to say
                assert err == "", (name, err)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def test_spawned_processes_started_and_stopped_again_and_again_all_end_with_status_0(capfd) -> None:
    for _ in range(2):
        spawned = Spawned(PREFIX, robot="spawned-robot")
        client = open_session(BusOptions(connect=(spawned.endpoint,)))
        presence = Presence(client, keys.everything(PREFIX))
        try:
            # up: two searcher tokens and the robot's
            assert presence.wait(lambda alive: len(alive) >= 3, timeout=60), presence.alive()
        finally:
            presence.close()
            client.close()
            spawned.close()
        assert [p.returncode for p in spawned.procs] == [0, 0, 0]
    err = capfd.readouterr().err  # the searchers write to this process's stderr
    assert "Fatal Python error" not in err and "Traceback" not in err, err[-2000:]
