"""Hosts as network namespaces, for the multi-host benchmark and tests: one namespace per
host, each with a veth pair whose other end is on a bridge in a namespace of its own,
addresses from 198.18.0.0/15 (the range reserved for test networks). Needs root and
iproute2's ``ip``."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

from ma2k_bus.errors import ConfigError

HOSTS = {"r": "198.18.0.1", "p": "198.18.0.2", "x": "198.18.0.3", "y": "198.18.0.4", "d": "198.18.0.5",
         "a": "198.18.0.6"}


def sh(*cmd: str) -> None:
    subprocess.run(cmd, check=True, capture_output=True, text=True)


def problem() -> str | None:
    """Why namespaces cannot be made here, or None."""
    if shutil.which("ip") is None:
        return "iproute2's ip command is missing"
    if os.geteuid() != 0:
        return "network namespaces need root"
    return None


class Namespaces:
    """The hosts of :data:`HOSTS`, a namespace each, and the processes started in them
    (:attr:`procs`, stopped on :meth:`close`)."""

    def __init__(self) -> None:
        why = problem()
        if why is not None:
            raise ConfigError(f"cannot make the test hosts: {why}")
        tag = f"{os.getpid() % 100000}"
        self.ns = {h: f"ma2k{tag}{h}" for h in (*HOSTS, "sw")}
        self.created: list[str] = []
        self.procs: list[subprocess.Popen] = []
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
        """``ma2k ARGS...`` in ``host``'s namespace, stopped with the hosts."""
        return self.run_python(host, "-m", "ma2k_bus.cli", *args, **kw)

    def run_python(self, host: str, *args: str, **kw) -> subprocess.Popen:
        """``python ARGS...`` in ``host``'s namespace, stopped with the hosts."""
        kw.setdefault("stdin", subprocess.DEVNULL)
        proc = subprocess.Popen(["ip", "netns", "exec", self.ns[host], sys.executable, *args], **kw)
        self.procs.append(proc)
        return proc

    def stop_processes(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def close(self) -> None:
        self.stop_processes()
        for name in reversed(self.created):
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
        self.created.clear()
