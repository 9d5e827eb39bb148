"""Fixtures shared by the integration tests."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the helper modules beside the tests (netns.py)

from netns import Namespaces, hosts_fixture  # noqa: E402


@pytest.fixture
def hosts() -> Iterator[Namespaces]:
    """The test hosts of netns.HOSTS, each a network namespace (needs root)."""
    yield from hosts_fixture()
