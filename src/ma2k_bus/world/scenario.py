"""Scenario files: start and goal poses, obstacles, micro-step amplitude and K1, K2.

A scenario is a TOML file (format reference: docs/SCENARIOS.md)::

    name = "one-wall"
    description = "..."
    format = 1
    step = 7                 # micro-step amplitude, reference units
    k1 = 1.0                 # optional defaults for the heuristic
    k2 = 100.0
    floor_clearance_mm = 50  # optional, default 50
    collision = "whole-arm"  # or "wrist-centre"; optional, default "whole-arm"
    padding_mm = 20          # whole-arm only: the margin around boxes and above the floor
    distance = "grid"        # or "straight"; optional, default "grid": the heuristic's distance

    [start]                  # wrist centre (mm) and gripper angles (degrees)
    x = 400.0
    y = 0.0
    z = 100.0
    azimuth = -90.0
    meridian = 45.0
    roll = 0.0

    [goal]
    ...

    [[obstacle]]
    name = "wall"
    min = [200.0, -inf, -inf]
    max = [300.0, inf, 400.0]

The shipped scenarios (``one-wall``, ``two-obstacles``, ``three-obstacles``, the original
work's, under its wrist-centre model; ``bin-over-wall``, ``shelf-bays``, ``pillar-tables``
under the whole-arm model) are found by name; anything else is read as a path.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ma2k_bus.arm.kinematics import Pose
from ma2k_bus.errors import ConfigError, KinematicsError, ScenarioError
from ma2k_bus.search.astar import DISTANCES  # the heuristic's distances (docs/SEARCH.md, "The guide grid")
from ma2k_bus.world.geometry import DEFAULT_FLOOR_CLEARANCE_MM, Box, World

#: The original thesis's workspaces (wrist-centre model).
ORIGINAL = ("one-wall", "two-obstacles", "three-obstacles")
#: Tasks for the whole arm.
WHOLE_ARM_TASKS = ("bin-over-wall", "shelf-bays", "pillar-tables")
SHIPPED = ORIGINAL + WHOLE_ARM_TASKS
#: The collision models a scenario may name.
COLLISION_MODELS = ("wrist-centre", "whole-arm")
#: A scenario that names no model gets the whole arm, the safe default.
DEFAULT_COLLISION = "whole-arm"
#: The whole-arm model's default padding (mm): docs/SCENARIOS.md "Padding".
DEFAULT_PADDING_MM = 20.0
#: A scenario that names no distance gets the guide grid's.
DEFAULT_DISTANCE = "grid"
_POSE_KEYS = ("x", "y", "z", "azimuth", "meridian", "roll")
_TOP_KEYS = {"name", "description", "format", "step", "k1", "k2", "floor_clearance_mm",
             "start", "goal", "obstacle", "collision", "padding_mm", "distance"}


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A planning task: where from, where to, among which obstacles, at what amplitude."""

    name: str
    description: str
    start: Pose
    goal: Pose
    world: World
    step: int = 7
    k1: float = 1.0
    k2: float = 100.0
    collision: str = DEFAULT_COLLISION
    padding_mm: float = DEFAULT_PADDING_MM
    distance: str = DEFAULT_DISTANCE

    def __post_init__(self) -> None:
        if self.distance not in DISTANCES:
            raise ScenarioError(f"scenario {self.name}: distance must be one of "
                                f"{', '.join(repr(d) for d in DISTANCES)}, not {self.distance!r}")
        if self.collision not in COLLISION_MODELS:
            raise ScenarioError(f"scenario {self.name}: collision must be one of "
                                f"{', '.join(repr(c) for c in COLLISION_MODELS)}, not {self.collision!r}")
        if not math.isfinite(self.padding_mm) or not 0 <= self.padding_mm <= 500:
            raise ScenarioError(f"scenario {self.name}: padding_mm must be a number of mm in 0..500, "
                                f"not {self.padding_mm!r}")
        if isinstance(self.step, bool) or not isinstance(self.step, int) or not 1 <= self.step <= 99:
            raise ScenarioError(f"scenario {self.name}: step must be an integer 1..99, not {self.step!r}")
        for k in ("k1", "k2"):
            v = getattr(self, k)
            if not math.isfinite(v) or v < 0:
                raise ScenarioError(f"scenario {self.name}: {k} must be a finite number >= 0")


def _number(table: dict[str, Any], key: str, where: str, default: float | None = None) -> float:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing '{key}'")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}: '{key}' must be a number, not {value!r}")
    return float(value)


def _pose(data: dict[str, Any], key: str, source: str) -> Pose:
    table = data.get(key)
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: missing table [{key}]")
    unknown = set(table) - set(_POSE_KEYS)
    if unknown:
        raise ScenarioError(f"{source}: [{key}] has unknown keys {sorted(unknown)}")
    where = f"{source}: [{key}]"
    values = {k: _number(table, k, where, None if k in "xyz" else 0.0) for k in _POSE_KEYS}
    try:
        return Pose(**values)
    except KinematicsError as exc:
        raise ScenarioError(f"{where}: {exc}") from exc


def _text(table: dict[str, Any], key: str, where: str, default: str) -> str:
    value = table.get(key, default)
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: '{key}' must be text, not {value!r}")
    return value


def scenario_from_dict(data: dict[str, Any], *, source: str = "<dict>") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML table; raise :class:`ScenarioError`."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ScenarioError(f"{source}: unknown keys {sorted(unknown)}")
    fmt = data.get("format", 1)
    if isinstance(fmt, bool) or fmt != 1:
        raise ScenarioError(f"{source}: format {data.get('format')!r} is not supported (1 is)")
    boxes = []
    obstacles = data.get("obstacle", [])
    if not isinstance(obstacles, list):
        raise ScenarioError(f"{source}: 'obstacle' must be an array of tables ([[obstacle]])")
    for i, ob in enumerate(obstacles):
        where = f"{source}: obstacle[{i}]"
        if not isinstance(ob, dict):
            raise ScenarioError(f"{where}: must be a table")
        unknown_ob = set(ob) - {"name", "min", "max"}
        if unknown_ob:
            raise ScenarioError(f"{where}: unknown keys {sorted(unknown_ob)} (an obstacle has name, min, max)")
        lo, hi = ob.get("min"), ob.get("max")
        for label, v in (("min", lo), ("max", hi)):
            if (not isinstance(v, list) or len(v) != 3
                    or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)):
                raise ScenarioError(f"{where}: '{label}' must be a list of 3 numbers (inf allowed)")
        try:
            boxes.append(Box(name=_text(ob, "name", where, f"obstacle{i}"),
                             lo=tuple(map(float, lo)), hi=tuple(map(float, hi))))  # type: ignore[arg-type]
        except ConfigError as exc:
            raise ScenarioError(f"{where}: {exc}") from exc
    step = data.get("step", 7)
    try:
        return Scenario(
            name=_text(data, "name", source, source),
            description=_text(data, "description", source, ""),
            start=_pose(data, "start", source),
            goal=_pose(data, "goal", source),
            world=World(boxes=tuple(boxes),
                        floor_clearance=_number(data, "floor_clearance_mm", source,
                                                DEFAULT_FLOOR_CLEARANCE_MM)),
            step=step,
            k1=_number(data, "k1", source, 1.0),
            k2=_number(data, "k2", source, 100.0),
            collision=_text(data, "collision", source, DEFAULT_COLLISION),
            padding_mm=_number(data, "padding_mm", source, DEFAULT_PADDING_MM),
            distance=_text(data, "distance", source, DEFAULT_DISTANCE),
        )
    except ScenarioError:
        raise
    except ConfigError as exc:
        raise ScenarioError(f"{source}: {exc}") from exc


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name, or a scenario file by path."""
    try:
        if str(name_or_path) in SHIPPED:
            text = resources.files("ma2k_bus.world").joinpath("data", f"{name_or_path}.toml").read_text()
        else:
            text = Path(name_or_path).read_text()
        data = tomllib.loads(text)
    except FileNotFoundError as exc:
        raise ScenarioError(
            f"no scenario {name_or_path!r}: not a shipped name ({', '.join(SHIPPED)}) "
            "nor a readable file") from exc
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario {name_or_path}: {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{name_or_path}: not valid TOML: {exc}") from exc
    return scenario_from_dict(data, source=str(name_or_path))
