"""The system under attack: real ``ma2k`` processes on one loopback router, and the
helpers the attack tests share (a module of its own: test files import it by name, which
a ``conftest`` cannot safely be when other folders have theirs).

One rig for the whole attack suite (starting processes is what costs): a router, two
searchers (``sa``, ``sb``) and two robot daemons, ``r-plain`` (no scenario: only the
parent's checks stand between a forged path and the arm) and ``r-wall`` (``--scenario
one-wall``: its own obstacle re-check). Tests that need processes of their own (to kill
them, tie them up or run them with other options) start them on the same router under
another prefix or robot id. Each process's standard error goes to a file, so a test can
see what an attack cost in log. Readiness is waited for on liveliness tokens, never a
sleep.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import wire

CLI = [sys.executable, "-m", "ma2k_bus.cli"]
PREFIX = "atk"
PARK = wire.ROBOT_PARK


class Proc:
    """A running ``ma2k`` subprocess; its standard error in a file."""

    def __init__(self, name: str, args: list[str], logs: Path) -> None:
        self.name = name
        self.log = logs / f"{name}-{uuid.uuid4().hex[:6]}.log"
        self._err = self.log.open("wb")
        self.popen = subprocess.Popen(CLI + args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=self._err)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def log_bytes(self) -> int:
        self._err.flush()
        return self.log.stat().st_size

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")

    def rss_kib(self) -> int:
        for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
        raise RuntimeError(f"{self.name} has no VmRSS")

    def stop(self) -> None:
        if self.alive():
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self._err.close()


class Rig:
    """A router and the processes on it, and the attacker's own session."""

    def __init__(self, logs: Path) -> None:
        from ma2k_bus.bus import free_tcp_endpoint  # the project starts its processes
        self.logs = logs
        self.endpoint = free_tcp_endpoint()
        self.router = Proc("router", ["router", "--listen", self.endpoint], logs)
        self.procs: dict[str, Proc] = {}
        self.closed = False
        try:
            self.bus = wire.open_client(self.endpoint)
        except Exception:
            self.router.stop()
            raise
        self.tokens = wire.Tokens(self.bus, "**")

    def bus_args(self, prefix: str = PREFIX) -> list[str]:
        return ["--connect", self.endpoint, "--prefix", prefix]

    def start(self, name: str, args: list[str]) -> Proc:
        proc = Proc(name, args, self.logs)
        self.procs[name] = proc
        return proc

    def searcher(self, sid: str, prefix: str = PREFIX) -> str:
        self.start(sid, ["searcher", "--id", sid, *self.bus_args(prefix)])
        return f"{prefix}/searcher/{sid}"

    def robotd(self, rid: str, *extra: str, prefix: str = PREFIX) -> str:
        self.start(rid, ["robotd", "--robot-id", rid, *extra, *self.bus_args(prefix)])
        return f"{prefix}/robot/{rid}"

    def wait_up(self, *tokens: str, timeout: float = 60.0) -> None:
        ok = self.tokens.wait(lambda alive: all(t in alive for t in tokens), timeout)
        missing = [t for t in tokens if t not in self.tokens.alive]
        assert ok, f"never came up: {missing}; logs: " + " | ".join(
            p.log_text()[-300:] for p in self.procs.values() if not p.alive())

    def plan_args(self, *extra: str, prefix: str = PREFIX, scenario: str = "one-wall") -> list[str]:
        return CLI + ["plan", "--scenario", scenario, "--distributed", *self.bus_args(prefix), "--json",
                      "--no-speedup", *extra]

    def plan(self, *extra: str, prefix: str = PREFIX, timeout: float = 120.0) -> tuple[int, dict[str, Any], str]:
        """Run ``ma2k plan --distributed --json``: its exit status, its JSON, its stderr."""
        p = subprocess.run(self.plan_args(*extra, prefix=prefix), capture_output=True, text=True,
                           timeout=timeout, stdin=subprocess.DEVNULL)
        out = json.loads(p.stdout) if p.stdout.strip() else {}
        return p.returncode, out, p.stderr

    def plan_async(self, *extra: str, prefix: str = PREFIX) -> subprocess.Popen:
        return subprocess.Popen(self.plan_args(*extra, prefix=prefix), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)

    def robot(self, rid: str, command: str, prefix: str = PREFIX, **fields: Any) -> wire.Answer:
        payload = wire.pack("robot-cmd", wire.robot_command(robot=rid, command=command, **fields))
        return wire.ask(self.bus, f"{prefix}/robot/{rid}/command", payload)

    def robot_status(self, rid: str, prefix: str = PREFIX) -> dict[str, Any]:
        answer = self.robot(rid, "status", prefix)
        assert answer.ok, f"robot {rid} did not answer its status: {answer.replies}"
        return answer.body

    def searcher_status(self, sid: str, prefix: str = PREFIX) -> dict[str, Any]:
        answer = wire.ask(self.bus, f"{prefix}/searcher/{sid}/status")
        assert answer.ok, f"searcher {sid} did not answer its status: {answer.replies}"
        return answer.body

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for proc in self.procs.values():
            proc.stop()
        self.tokens.close()
        self.bus.close()
        self.router.stop()


def wait_for(predicate: Any, timeout: float, what: str, poll: float = 0.02) -> Any:
    """Poll ``predicate`` until it returns something true; fail saying ``what``."""
    end = time.monotonic() + timeout
    while True:
        got = predicate()
        if got:
            return got
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(poll)


# --- the robot daemons -------------------------------------------------------------------

def status(rig: Rig, rid: str) -> dict[str, Any]:
    return rig.robot_status(rid)


def settle(rig: Rig, rid: str, timeout: float = 20.0) -> dict[str, Any]:
    """Wait until the daemon is not moving; the status then."""
    return wait_for(lambda: (s := status(rig, rid))["state"] != "moving" and s, timeout, f"{rid} to stop moving")


def goto(rig: Rig, rid: str, target: Sequence[int]) -> dict[str, Any]:
    """Take the arm to ``target`` along a straight joint line of micro-steps within the
    joints' speeds (9 units a major joint, 27 a minor one, in 60 ms; an execute: the daemon
    checks it like any motion) and wait until it is there."""
    here = status(rig, rid)["positions"]
    n = max(1, max(-(-abs(t - h) // lim) for h, t, lim in zip(here, target, (9, 9, 9, 27, 27, 27))))
    steps = [[h + (t - h) * k // n for h, t in zip(here, target)] for k in range(n + 1)]
    answer = rig.robot(rid, "execute", micro_steps=steps)
    assert answer.ok, f"{rid} refused a motion to {list(target)}: {answer.replies}"
    s = settle(rig, rid)
    assert s["state"] == "idle" and max(abs(p - t) for p, t in zip(s["positions"], target)) <= 3, s
    return s


def along_waist(here: Sequence[int], n: int, step: int = 7) -> list[list[int]]:
    """``n`` micro-steps moving the waist by ``step`` each, from ``here`` (towards the side
    with room)."""
    sign = 1 if here[0] <= 500 else -1
    return [[here[0] + sign * step * k, *here[1:]] for k in range(n)]


@contextmanager
def watching(rig: Rig, rid: str) -> Iterator[wire.Samples]:
    """The daemon's status stream while the block runs (unpacked with :func:`seen`)."""
    s = wire.Samples(rig.bus, f"{PREFIX}/robot/{rid}/status")
    try:
        yield s
    finally:
        s.close()


def seen(samples: wire.Samples) -> list[dict[str, Any]]:
    return [wire.unpack(p) for _, _, p, _ in samples.got]


def stop_motion(rig: Rig, rid: str) -> None:
    """End whatever the daemon runs (stop), and wait for it to be still."""
    rig.robot(rid, "stop")
    settle(rig, rid)
