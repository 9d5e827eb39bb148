"""Every wait says at once what it waits for, and a bounded command stays bounded.

Real subprocesses of the ``ma2k`` command against a real router (a router-mode session in
this process) or against an endpoint where nothing listens.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from ma2k_bus.bus import BusOptions, free_tcp_endpoint, open_session

CLI = [sys.executable, "-m", "ma2k_bus.cli"]


def ma2k(*args: str, cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(CLI + list(args), capture_output=True, text=True, cwd=cwd, timeout=timeout)


@pytest.fixture(scope="module")
def router() -> Iterator[str]:
    endpoint = free_tcp_endpoint()
    session = open_session(BusOptions(mode="router", listen=(endpoint,)))
    yield endpoint
    session.close()


@pytest.mark.parametrize("router_up", [True, False])
def test_execute_says_what_it_waits_for_with_a_hint_and_keeps_the_plan(router, tmp_path, router_up) -> None:
    # with a router and no robot daemon; with no router at all
    where = router if router_up else free_tcp_endpoint()
    p = ma2k("plan", "--scenario", "one-wall", "--execute", "--connect", where, "--find-timeout", "1",
             "--out", "plan.ma2kseq", "--json-out", "plan.json", cwd=tmp_path)
    lines = p.stderr.splitlines()
    if router_up:
        assert p.returncode == 1, p.stderr
        assert lines[0] == (f"ma2k plan: waiting up to 1 s for a robot daemon for robot ma2000 on {where} "
                            "(start `ma2k robotd` there, or use --spawn)…"), lines
        assert lines[-1].startswith("ma2k plan: execution refused: no robot daemon for robot ma2000") and \
            "`ma2k robotd --robot-id ma2000`" in lines[-1], lines
    else:
        assert p.returncode == 2, p.stderr
        assert lines[0] == (f"ma2k plan: waiting for the router at {where} (start `ma2k router` there, "
                            "or use --spawn)…"), lines
        assert lines[-1].startswith(f"ma2k plan: execution failed: cannot join the bus at {where}"), lines
    assert p.stdout.startswith("one-wall: solved")  # the plan was said before the wait
    assert (tmp_path / "plan.ma2kseq").stat().st_size > 0  # and is kept
    assert '"status": "solved"' in (tmp_path / "plan.json").read_text()


def test_distributed_without_searchers_says_what_it_waits_for(router, tmp_path) -> None:
    p = ma2k("plan", "--scenario", "one-wall", "--distributed", "--connect", router, "--find-timeout", "1",
             "--no-speedup", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    first, last = p.stderr.splitlines()
    assert first == (f"ma2k plan: waiting up to 1 s for two idle searchers on {router} "
                     "(start `ma2k searcher` on two hosts, or use --spawn)…")
    assert "found 0 idle searcher(s) of the 2 needed within 1 s" in last


def test_record_with_a_duration_and_no_router_ends_within_it_saying_nothing_was_recorded(tmp_path) -> None:
    nowhere = free_tcp_endpoint()
    t0 = time.monotonic()
    # it waited for the router for ever: the subprocess timeout is the test's guard, not a bound
    p = ma2k("record", "--out", "r.mcap", "--duration", "1", "--connect", nowhere, cwd=tmp_path, timeout=30)
    waited = time.monotonic() - t0
    assert p.returncode == 2, p.stderr
    first, last = p.stderr.splitlines()
    assert first == f"ma2k record: waiting for the router at {nowhere} (start `ma2k router` there)…"
    assert last.startswith("ma2k record: nothing recorded in the 1 s of --duration: cannot join the bus")
    assert list(tmp_path.iterdir()) == [] and waited < 25


def test_record_with_a_duration_and_a_router_records_and_ends(router, tmp_path) -> None:
    p = ma2k("record", "--out", "r.mcap", "--duration", "0.5", "--connect", router, cwd=tmp_path, timeout=30)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines()[-1] == "ma2k record: 0 samples" and p.stderr == ""
    assert (tmp_path / "r.mcap").stat().st_size > 0


def test_a_searcher_waiting_for_its_router_says_so_at_once() -> None:
    nowhere = free_tcp_endpoint()
    proc = subprocess.Popen(CLI + ["searcher", "--connect", nowhere], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()  # it waits for ever: this line is all it can say meanwhile
        assert line == f"ma2k searcher: waiting for the router at {nowhere} (start `ma2k router` there)…\n"
        proc.send_signal(signal.SIGINT)  # Ctrl-C ends the wait (SIGTERM would kill it outright)
        proc.wait(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
