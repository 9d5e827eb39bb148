"""Shared fixtures of the unit tests: the shipped arm model, the seed's scenario and a
writer of TOML files (for user arm and scenario files built from the shipped ones).

The model and scenario are session-scoped so that hypothesis tests can use them (they
are immutable values).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from ma2k_bus.arm.model import ArmModel, load_arm
from ma2k_bus.world.scenario import Scenario, load_scenario

WriteToml = Callable[..., Path]


@pytest.fixture(scope="session")
def arm() -> ArmModel:
    """The shipped MA2000 model (``arm/data/ma2000.toml``)."""
    return load_arm()


@pytest.fixture(scope="session")
def one_wall() -> Scenario:
    """The seed's reference task (``world/data/one-wall.toml``)."""
    return load_scenario("one-wall")


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r}")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps_toml(data: dict[str, Any]) -> str:
    """A minimal TOML writer for the shapes of the arm and scenario files: top-level
    values, tables of values and arrays of tables of values."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items()
             if not isinstance(v, dict) and not _is_table_array(v)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif _is_table_array(v):
            for row in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in row.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture
def write_toml(tmp_path: Path) -> WriteToml:
    """``write_toml(data, name="file.toml")`` writes ``data`` as TOML under ``tmp_path``
    and returns the path; ``data`` may also be a ``str`` written verbatim."""
    def write(data: dict[str, Any] | str, name: str = "file.toml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else dumps_toml(data))
        return path
    return write
