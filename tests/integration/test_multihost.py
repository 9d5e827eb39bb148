"""A distributed plan across separate network namespaces: a router host, a parent host and
two searcher hosts joined by veth pairs on a bridge (addresses from 198.18.0.0/15, the
range reserved for test networks). Needs root, as CI has; the real console scripts run
in each namespace, and the result must equal the in-process lockstep run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from netns import HOSTS, Namespaces, needs_root

from ma2k_bus.planner import plan_bidirectional
from ma2k_bus.world import load_scenario

REPO = Path(__file__).parents[2]


@needs_root
def test_a_plan_across_four_hosts_equals_the_in_process_lockstep_run(hosts: Namespaces) -> None:
    router = f"tcp/{HOSTS['r']}:7447"
    hosts.popen("r", "router", "--listen", router, stdout=subprocess.DEVNULL)
    for host in ("x", "y"):
        hosts.popen(host, "searcher", "--id", f"host-{host}", "--connect", router,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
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
@pytest.mark.parametrize("profile", ["open", "secure"])
def test_the_launcher_starts_every_process_on_its_host_and_runs_the_plan_on_the_arm(
        hosts: Namespaces, tmp_path: Path, profile: str) -> None:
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
    secure: list[str] = []
    if profile == "secure":  # credentials for the router's address, at one path for every host
        made = subprocess.run([env["MA2K_BIN"], "certs", "--out", str(tmp_path / "creds"), "--host", HOSTS["r"]],
                              capture_output=True, text=True)
        assert made.returncode == 0, made.stderr
        secure = ["--secure", str(tmp_path / "creds")]
    launcher = subprocess.Popen(
        ["ip", "netns", "exec", hosts.ns["p"], "bash", str(REPO / "deploy" / "launch.sh"), *secure,
         "--robot", HOSTS["d"], HOSTS["r"], HOSTS["x"], HOSTS["y"],
         "--scenario", "one-wall", "--json", "--no-speedup", "--execute"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    hosts.procs.append(launcher)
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


@needs_root
def test_in_the_secure_profile_the_plan_runs_and_executes_and_intruders_change_nothing(
        hosts: Namespaces, tmp_path: Path) -> None:
    """Router, parent, two searchers and the robot daemon on hosts of their own, all with
    the secure profile; on a sixth host a client written apart from the project (Zenoh
    and msgpack only, rogue.py) tries to join without credentials, and then, with a
    searcher's credentials, to command the robot and to inject node batches and half
    paths into the running plan."""
    import numpy as np

    from ma2k_bus.bus import credentials, secure
    from ma2k_bus.proto import HalfPath, RobotCommand, encode

    creds = tmp_path / "creds"
    credentials.make_credentials(creds, hosts=[HOSTS["r"]])
    router = f"tls/{HOSTS['r']}:7447"
    common = ["--secure", str(creds), "--connect", router]
    hosts.popen("r", "router", "--secure", str(creds), "--listen", f"tls/0.0.0.0:7447", stdout=subprocess.DEVNULL)
    for host in ("x", "y"):
        hosts.popen(host, "searcher", "--id", f"host-{host}", *common, stderr=subprocess.DEVNULL)
    hosts.popen("d", "robotd", "--robot-id", "ma2000", "--scenario", "one-wall", *common, stderr=subprocess.DEVNULL)
    reference = plan_bidirectional(load_scenario("one-wall"), k3=1.0, k4=100.0, k5=4)

    def rogue(name: str, **plan) -> subprocess.Popen:
        spec = tmp_path / f"{name}.json"
        spec.write_text(json.dumps({"endpoint": router, "prefix": "ma2k", **plan}))
        return hosts.run_python("a", str(Path(__file__).parent / "rogue.py"), str(spec),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def lines(proc: subprocess.Popen, n: int) -> list[dict]:
        assert proc.stdout is not None
        got = [json.loads(proc.stdout.readline() or "{}") for _ in range(n)]
        assert all(got), f"the rogue client stopped: {proc.stderr.read() if proc.stderr else ''}"
        return got

    # no credentials, another deployment's, or plain TCP to the TLS port: no way in
    other = tmp_path / "other"
    credentials.make_credentials(other, hosts=[HOSTS["r"]])
    tls = "transport/link/tls"
    strangers = [rogue("bare", mode="join", settings={f"{tls}/root_ca_certificate": str(creds / "ca.pem")}),
                 rogue("other", mode="join", settings={**secure.settings(other, "parent"),
                                                       f"{tls}/root_ca_certificate": str(creds / "ca.pem")}),
                 rogue("tcp", mode="join", settings={"connect/endpoints": [f"tcp/{HOSTS['r']}:7447"]})]
    for proc in strangers:
        (joined,) = lines(proc, 1)
        assert joined["joined"] is False, joined

    # a searcher's credentials: the robot never hears its command, the plan never takes its forgeries
    far = RobotCommand(robot="ma2000", command="move", session="intruder",
                       micro_steps=np.array([[100, 900, 900, 100, 100, 100]], dtype=np.int32), commander="")
    start, goal = reference.micro_steps[0][:3], reference.micro_steps[-1][:3]
    straight = np.linspace(start, goal, 5).round().astype(np.int32)  # through the wall
    half = HalfPath(session="0" * 12, role="X", status="solved", reason="", path=straight,
                    meeting_own=tuple(int(v) for v in goal), meeting_theirs=tuple(int(v) for v in goal),
                    meeting_side="X", nodes_generated=1, nodes_expanded=1, rounds=1, batches_sent=1,
                    bytes_sent=1, wall_time_s=0.0)
    attacker = rogue("attack", mode="attack", robot="ma2000", settings=secure.settings(creds, "searcher"),
                     watch=secure.settings(creds, "observer"), command=encode(far).hex(), half=encode(half).hex())
    robot, ready = lines(attacker, 2)
    assert robot["replies"] == 0
    assert robot["after"] == robot["before"] and robot["before"]["state"] == "idle", robot
    assert ready == {"phase": "ready"}
    parent = hosts.popen("p", "plan", "--scenario", "one-wall", "--distributed", "--execute", *common,
                         "--find-timeout", "60", "--json", "--no-speedup",
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = parent.communicate(timeout=120)
    (injected,) = lines(attacker, 1)
    assert injected["sent"] == 8, injected
    assert parent.returncode == 0, err
    got = json.loads(out)
    assert got["status"] == "solved" and got["micro_steps"] == reference.micro_steps.tolist()
    assert (got["stats"]["nodes_x"], got["stats"]["nodes_y"]) == (reference.extra["nodes_x"],
                                                                 reference.extra["nodes_y"])
    assert got["stats"]["executed"] is True and got["stats"]["final_position_error_units"] <= 10


@needs_root
def test_the_hosts_benchmark_plans_across_four_namespaces_as_on_loopback() -> None:
    from ma2k_bus.studies.bench import distributed_hosts
    rows = distributed_hosts(scenarios=("one-wall",), heuristics=("B",), modes=("lockstep",), k5s=(4,), repeats=1)
    assert len(rows) == 1
    row = rows[0]
    reference = plan_bidirectional(load_scenario("one-wall"), k3=1.0, k4=100.0, k5=4, lag=4)
    assert row["placement"] == "4 hosts (network namespaces)" and row["status"] == "solved"
    assert (row["nodes_x"], row["nodes_y"], row["micro_steps"]) == (
        reference.extra["nodes_x"], reference.extra["nodes_y"], len(reference.micro_steps))
    assert set(row["time_split"]) == {"X", "Y"} and row["wall_time_s"] > 0
    # the namespaces are gone with it
    left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert f"ma2k{os.getpid() % 100000}" not in left
