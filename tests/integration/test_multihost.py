"""A distributed plan across separate network namespaces: a router host, a parent host and
two searcher hosts joined by veth pairs on a bridge (addresses from 198.18.0.0/15, the
range reserved for test networks). Needs root, as CI has; the real console scripts run
in each namespace, and the result must equal the in-process lockstep run."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator

import pytest

from ma2k_bus.planner import plan_bidirectional
from ma2k_bus.world import load_scenario

HOSTS = {"r": "198.18.0.1", "p": "198.18.0.2", "x": "198.18.0.3", "y": "198.18.0.4"}

needs_root = pytest.mark.skipif(
    os.geteuid() != 0 and not os.environ.get("CI"),
    reason="network namespaces need root (CI runs as root, where this test always runs)")


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, text=True)


class Namespaces:
    def __init__(self) -> None:
        tag = f"{os.getpid() % 100000}"
        self.ns = {h: f"ma2k{tag}{h}" for h in (*HOSTS, "sw")}
        self.created: list[str] = []
        try:
            for name in self.ns.values():
                sh("ip", "netns", "add", name)
                self.created.append(name)
                sh("ip", "-n", name, "link", "set", "lo", "up")
            sw = self.ns["sw"]
            sh("ip", "-n", sw, "link", "add", "br0", "type", "bridge")
            sh("ip", "-n", sw, "link", "set", "br0", "up")
            for host, addr in HOSTS.items():
                a, b = f"v{tag}{host}a", f"v{tag}{host}b"
                sh("ip", "link", "add", a, "type", "veth", "peer", "name", b)
                sh("ip", "link", "set", a, "netns", self.ns[host])
                sh("ip", "link", "set", b, "netns", sw)
                sh("ip", "-n", sw, "link", "set", b, "master", "br0")
                sh("ip", "-n", sw, "link", "set", b, "up")
                sh("ip", "-n", self.ns[host], "addr", "add", f"{addr}/24", "dev", a)
                sh("ip", "-n", self.ns[host], "link", "set", a, "up")
        except BaseException:
            self.close()
            raise

    def popen(self, host: str, *args: str, **kw) -> subprocess.Popen:
        return subprocess.Popen(["ip", "netns", "exec", self.ns[host], sys.executable, "-m", "ma2k_bus.cli",
                                 *args], stdin=subprocess.DEVNULL, **kw)

    def close(self) -> None:
        for name in reversed(self.created):
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
        self.created.clear()


@pytest.fixture
def hosts() -> Iterator[Namespaces]:
    if shutil.which("ip") is None:
        pytest.fail("iproute2's ip command is missing: .ci/run installs it")
    ns = Namespaces()
    procs: list[subprocess.Popen] = []
    ns.procs = procs  # type: ignore[attr-defined]
    yield ns
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    ns.close()


@needs_root
def test_a_plan_across_four_hosts_equals_the_in_process_lockstep_run(hosts: Namespaces) -> None:
    router = f"tcp/{HOSTS['r']}:7447"
    procs = hosts.procs  # type: ignore[attr-defined]
    procs.append(hosts.popen("r", "router", "--listen", router, stdout=subprocess.DEVNULL))
    for host in ("x", "y"):
        procs.append(hosts.popen(host, "searcher", "--id", f"host-{host}", "--connect", router,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    parent = hosts.popen("p", "plan", "--scenario", "one-wall", "--distributed", "--connect", router,
                         "--find-timeout", "60", "--json", "--no-speedup",
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = parent.communicate(timeout=120)
    assert parent.returncode == 0, err
    got = json.loads(out)
    reference = plan_bidirectional(load_scenario("one-wall"), k3=1.0, k4=100.0, k5=4)
    assert got["status"] == "solved"
    assert got["micro_steps"] == reference.micro_steps.tolist()
    assert (got["stats"]["nodes_x"], got["stats"]["nodes_y"]) == (reference.extra["nodes_x"],
                                                                 reference.extra["nodes_y"])
    assert sorted(got["stats"]["searchers"]) == ["host-x", "host-y"]
