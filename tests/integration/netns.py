"""Test hosts as network namespaces (:mod:`ma2k_bus.studies.netns`, which the multi-host
benchmark uses too). Needs root, as CI has; :data:`needs_root` skips elsewhere. The
``hosts`` fixture (tests/integration/conftest.py) builds them for a test and removes them,
and whatever it started there, afterwards."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator

import pytest

from ma2k_bus.studies.netns import HOSTS, Namespaces, sh

__all__ = ["HOSTS", "Namespaces", "hosts_fixture", "needs_root", "sh"]

needs_root = pytest.mark.skipif(
    os.geteuid() != 0 and not os.environ.get("CI"),
    reason="namespaces (network, mount) need root (CI runs as root, where this test always runs)")


def hosts_fixture() -> Iterator[Namespaces]:
    if shutil.which("ip") is None:
        pytest.fail("iproute2's ip command is missing: .ci/run installs it")
    ns = Namespaces()
    try:
        yield ns
    finally:
        ns.close()
