"""Bus options are judged before any session opens (a bad endpoint would be retried for ever)."""

from __future__ import annotations

import pytest

from ma2k_bus.bus import BusOptions
from ma2k_bus.errors import ConfigError


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "udp/198.18.0.1:1", "tcp/[::1]:7447",
                                      "tcp/localhost:7447#iface=lo", "tls/router.lab:7447?prio=1",
                                      "unixsock-stream//tmp/zenoh.sock"])
def test_well_formed_endpoints_are_taken(endpoint: str) -> None:
    assert BusOptions(connect=(endpoint,)).connect == (endpoint,)
    assert BusOptions(mode="router", listen=(endpoint,)).listen == (endpoint,)


@pytest.mark.parametrize("endpoint,message", [
    ("127.0.0.1:7447", "PROTOCOL/ADDRESS"), ("tcp/", "PROTOCOL/ADDRESS"),
    ("tcp/127.0.0.1", "HOST:PORT"), ("tcp/:7447", "HOST:PORT"), ("udp/127.0.0.1:abc", "HOST:PORT"),
    ("tcp/127.0.0.1:0", "port 1..65535"), ("tcp/127.0.0.1:65536", "port 1..65535"),
])
def test_malformed_endpoints_are_refused_naming_them(endpoint: str, message: str) -> None:
    for options in ({"connect": (endpoint,)}, {"listen": (endpoint,)}):
        with pytest.raises(ConfigError, match=message) as info:
            BusOptions(**options)
        assert endpoint in str(info.value)
