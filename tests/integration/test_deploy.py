"""The deployment files are usable as shipped."""

from __future__ import annotations

import subprocess
from pathlib import Path

from ma2k_bus.bus import BusOptions, Presence, free_tcp_endpoint, open_session
from ma2k_bus.proto import keys

DEPLOY = Path(__file__).parents[2] / "deploy"


def test_router_and_client_configs_open_real_sessions_that_talk(tmp_path) -> None:
    ep = free_tcp_endpoint()
    router = open_session(BusOptions(config_file=str(DEPLOY / "zenoh-router.json5"), mode="router",
                                     listen=(ep,)))
    client_cfg = tmp_path / "client.json5"
    host_port = ep.removeprefix("tcp/")
    client_cfg.write_text((DEPLOY / "zenoh-client.json5").read_text().replace("ROUTER_HOST:7447", host_port))
    a = open_session(BusOptions(config_file=str(client_cfg)))
    b = open_session(BusOptions(config_file=str(client_cfg)))
    try:
        seen = Presence(b, keys.searchers("deploytest"))
        token = a.liveliness().declare_token(keys.searcher_token("x", "deploytest"))
        assert seen.wait(lambda alive: len(alive) == 1, timeout=10)
        token.undeclare()
        seen.close()
    finally:
        a.close()
        b.close()
        router.close()


def test_launcher_and_units_are_well_formed() -> None:
    assert subprocess.run(["bash", "-n", str(DEPLOY / "launch.sh")]).returncode == 0
    for unit in (DEPLOY / "systemd").glob("*.service"):
        text = unit.read_text()
        assert "[Service]" in text and "ExecStart=" in text and "ma2k " in text
        if "ma2k searcher" in text:  # it compiles the kernel: a cache folder of the service's own
            assert "CacheDirectory=ma2k\n" in text and "Environment=NUMBA_CACHE_DIR=%C/ma2k/" in text
