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
from pathlib import Path

import pytest

from ma2k_bus.planner import plan_bidirectional
from ma2k_bus.world import load_scenario

HOSTS = {"r": "198.18.0.1", "p": "198.18.0.2", "x": "198.18.0.3", "y": "198.18.0.4", "d": "198.18.0.5"}
REPO = Path(__file__).parents[2]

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


@needs_root
def test_the_launcher_starts_every_process_on_its_host_and_runs_the_plan_on_the_arm(
        hosts: Namespaces, tmp_path: Path) -> None:
    # a stand-in for ssh: "ssh [OPTION]... HOST COMMAND" runs COMMAND in HOST's namespace
    by_addr = "\n".join(f"    {addr}) ns={hosts.ns[h]} ;;" for h, addr in HOSTS.items())
    fake_ssh = tmp_path / "ssh"
    fake_ssh.write_text(f"""#!/usr/bin/env bash
while [[ $1 == -* ]]; do if [ "$1" = "-o" ]; then shift 2; else shift; fi; done
host=$1; shift
case $host in
{by_addr}
    *) echo "no such test host: $host" >&2; exit 255 ;;
esac
exec ip netns exec "$ns" bash -c "$*"
""")
    fake_ssh.chmod(0o755)
    env = {**os.environ, "MA2K_SSH": str(fake_ssh), "MA2K_DIR": str(REPO),
           "MA2K_BIN": str(Path(sys.executable).parent / "ma2k")}
    launcher = subprocess.Popen(
        ["ip", "netns", "exec", hosts.ns["p"], "bash", str(REPO / "deploy" / "launch.sh"),
         "--robot", HOSTS["d"], HOSTS["r"], HOSTS["x"], HOSTS["y"],
         "--scenario", "one-wall", "--json", "--no-speedup", "--execute"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    hosts.procs.append(launcher)  # type: ignore[attr-defined]
    out, err = launcher.communicate(timeout=180)
    assert launcher.returncode == 0, err
    got = json.loads(out)
    reference = plan_bidirectional(load_scenario("one-wall"), k3=1.0, k4=100.0, k5=4)
    assert got["status"] == "solved" and got["micro_steps"] == reference.micro_steps.tolist()
    assert got["stats"]["executed"] is True and got["stats"]["final_position_error_units"] <= 10
    # the launcher stopped what it started: no ma2k process is left in any test host
    for name in hosts.ns.values():
        left = subprocess.run(["ip", "netns", "pids", name], capture_output=True, text=True).stdout.split()
        assert not left, f"processes left in {name}: {left}"
