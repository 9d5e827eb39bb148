"""The arm model: DH table, joint ranges, the 0–999 unit mapping, speed limits, park pose.

A model is data: it is loaded from a TOML file (the shipped ``data/ma2000.toml`` by
default, see :func:`load_arm`). Joint references are integers ``0..units_max``
mapped linearly onto each joint's range::

    angle = lo + u * (hi - lo) / units_max
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ArmModelError, JointLimitError

JOINT_NAMES = ("waist", "shoulder", "elbow", "pitch", "yaw", "roll")
DEFAULT_ARM = "ma2000.toml"


@dataclass(frozen=True, kw_only=True)
class Joint:
    """One revolute joint: its DH row (standard convention), its range and speed limit.

    Angles in radians, lengths in millimetres, speed in rad/s.
    """

    name: str
    kind: str  # "major" or "minor"
    offset: float
    d: float
    a: float
    alpha: float
    lo: float
    hi: float
    max_speed: float

    def __post_init__(self) -> None:
        if self.kind not in ("major", "minor"):
            raise ArmModelError(f"joint {self.name}: kind must be 'major' or 'minor', not {self.kind!r}")
        if not self.lo < self.hi:
            raise ArmModelError(f"joint {self.name}: range [{math.degrees(self.lo):g}, "
                                f"{math.degrees(self.hi):g}] degrees is empty")
        if not self.max_speed > 0:
            raise ArmModelError(f"joint {self.name}: max speed must be positive")
        for field in ("offset", "d", "a", "alpha", "lo", "hi", "max_speed"):
            if not math.isfinite(getattr(self, field)):
                raise ArmModelError(f"joint {self.name}: {field} must be finite")


@dataclass(frozen=True, kw_only=True)
class Links:
    """The arm's bodies as capsules for the whole-arm collision model (docs/ARM.md): the
    radius of the upper arm (shoulder → elbow), the forearm (elbow → wrist centre) and the
    hand with its gripper (wrist centre → frame-4 origin → tool point), and ``tool`` the
    length from frame 6's origin to the tool point along the approach axis. Millimetres."""

    upper_arm_radius: float = 30.0
    forearm_radius: float = 25.0
    hand_radius: float = 20.0
    tool: float = 0.0

    def __post_init__(self) -> None:
        for name in ("upper_arm_radius", "forearm_radius", "hand_radius", "tool"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not 0 <= v <= 500:
                raise ArmModelError(f"[links] {name}_mm must be a number of mm in 0..500, not {v!r}")


@dataclass(frozen=True, kw_only=True)
class ArmModel:
    """A six-joint arm: waist, shoulder, elbow (major axes), pitch, yaw, roll (minor axes)."""

    name: str
    joints: tuple[Joint, ...]
    units_max: int = 999
    park_units: tuple[int, ...] = (500, 500, 167, 500, 500, 500)
    #: the links' capsules (the whole-arm collision model)
    links: Links = field(default_factory=Links)
    #: the TOML text a user's model was read from ("" for the shipped model): what a plan
    #: request carries, so that searchers on other hosts plan with the same arm
    source_text: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        if len(self.joints) != 6:
            raise ArmModelError(f"an arm has 6 joints, this model has {len(self.joints)}")
        if tuple(j.name for j in self.joints) != JOINT_NAMES:
            raise ArmModelError(f"joints must be named {', '.join(JOINT_NAMES)} in that order")
        if not isinstance(self.units_max, int) or self.units_max < 1:
            raise ArmModelError("units_max must be a positive integer")
        if len(self.park_units) != 6 or any(
                not isinstance(u, int) or not 0 <= u <= self.units_max for u in self.park_units):
            raise ArmModelError(f"park pose must be 6 integers in 0..{self.units_max}")

    # --- unit mapping -----------------------------------------------------------------
    @property
    def lo(self) -> NDArray[np.float64]:
        """Lower joint limits, radians, shape (6,)."""
        return np.array([j.lo for j in self.joints])

    @property
    def hi(self) -> NDArray[np.float64]:
        """Upper joint limits, radians, shape (6,)."""
        return np.array([j.hi for j in self.joints])

    @property
    def rad_per_unit(self) -> NDArray[np.float64]:
        """Radians per reference unit for each joint, shape (6,)."""
        return (self.hi - self.lo) / self.units_max

    def units_to_rad(self, u: ArrayLike) -> NDArray[np.float64]:
        """Joint references (…, n ≤ 6; the first n joints) to angles in radians. No rounding."""
        u = np.asarray(u, dtype=np.float64)
        n = u.shape[-1]
        return self.lo[:n] + u * self.rad_per_unit[:n]

    def rad_to_units(self, q: ArrayLike) -> NDArray[np.float64]:
        """Angles in radians (…, n ≤ 6) to real-valued references; round them yourself."""
        q = np.asarray(q, dtype=np.float64)
        n = q.shape[-1]
        return (q - self.lo[:n]) / self.rad_per_unit[:n]

    def check_units(self, u: ArrayLike) -> None:
        """Raise :class:`JointLimitError` naming the first joint whose reference is out of range."""
        for name, value in zip(JOINT_NAMES, np.asarray(u).reshape(-1)):
            if not 0 <= value <= self.units_max:
                raise JointLimitError(
                    f"{name} reference {value:g} is outside 0..{self.units_max}",
                    joint=name, value=float(value), limits=(0.0, float(self.units_max)))

    def max_speed_units_per_s(self) -> NDArray[np.float64]:
        """Speed limit of each joint in reference units per second, shape (6,)."""
        return np.array([j.max_speed for j in self.joints]) / self.rad_per_unit


def _require(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in table:
        raise ArmModelError(f"{where}: missing '{key}'")
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, kind):
        raise ArmModelError(f"{where}: '{key}' has the wrong type ({type(value).__name__})")
    return value


def arm_from_dict(data: dict[str, Any], *, source: str = "<dict>") -> ArmModel:
    """Build an :class:`ArmModel` from the parsed TOML table; raise :class:`ArmModelError`."""
    rows = _require(data, "joint", list, source)
    joints = []
    for i, row in enumerate(rows):
        where = f"{source}: joint[{i}]"
        if not isinstance(row, dict):
            raise ArmModelError(f"{where}: must be a table")
        rng = _require(row, "range_deg", list, where)
        if len(rng) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng):
            raise ArmModelError(f"{where}: 'range_deg' must be two numbers")
        num = (int, float)
        joints.append(Joint(
            name=_require(row, "name", str, where),
            kind=_require(row, "kind", str, where),
            offset=math.radians(_require(row, "offset_deg", num, where)),
            d=float(_require(row, "d_mm", num, where)),
            a=float(_require(row, "a_mm", num, where)),
            alpha=math.radians(_require(row, "alpha_deg", num, where)),
            lo=math.radians(rng[0]), hi=math.radians(rng[1]),
            max_speed=math.radians(_require(row, "max_speed_deg_s", num, where)),
        ))
    park_table = data.get("park", {})
    if not isinstance(park_table, dict):
        raise ArmModelError(f"{source}: [park] must be a table with 'units'")
    park = park_table.get("units", [500, 500, 167, 500, 500, 500])
    if not isinstance(park, list):
        raise ArmModelError(f"{source}: park.units must be a list of 6 integers")
    return ArmModel(name=str(data.get("name", source)), joints=tuple(joints),
                    units_max=data.get("units_max", 999), park_units=tuple(park),
                    links=_links(data.get("links", {}), source))


_LINK_KEYS = {"upper_arm_radius_mm": "upper_arm_radius", "forearm_radius_mm": "forearm_radius",
              "hand_radius_mm": "hand_radius", "tool_mm": "tool"}


def _links(table: Any, source: str) -> Links:
    """The [links] table (every key optional, the shipped values by default)."""
    if not isinstance(table, dict):
        raise ArmModelError(f"{source}: [links] must be a table")
    unknown = set(table) - set(_LINK_KEYS)
    if unknown:
        raise ArmModelError(f"{source}: [links] has unknown keys {sorted(unknown)} "
                            f"(it has {', '.join(sorted(_LINK_KEYS))})")
    values = {}
    for key, name in _LINK_KEYS.items():
        if key in table:
            v = table[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ArmModelError(f"{source}: [links] {key} must be a number, not {v!r}")
            values[name] = float(v)
    return Links(**values)


def load_arm(path: str | Path | None = None) -> ArmModel:
    """Load an arm model from a TOML file; ``None`` loads the shipped MA2000 model (read
    once per process: the model is immutable)."""
    if path is None:
        return _shipped_arm()
    return _read_arm(path)


@functools.lru_cache(maxsize=1)
def _shipped_arm() -> ArmModel:
    return _read_arm(None)


def _read_arm(path: str | Path | None) -> ArmModel:
    try:
        if path is None:
            text = resources.files("ma2k_bus.arm").joinpath("data", DEFAULT_ARM).read_text()
            source = DEFAULT_ARM
        else:
            text = Path(path).read_text()
            source = str(path)
        data = tomllib.loads(text)
    except OSError as exc:
        raise ArmModelError(f"cannot read arm model {path}: {exc.strerror or exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ArmModelError(f"{path}: not valid TOML: {exc}") from exc
    arm = arm_from_dict(data, source=source)
    return arm if path is None else replace(arm, source_text=text)
