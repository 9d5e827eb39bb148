"""Obstacles: axis-aligned boxes, each side possibly unbounded, and the floor clearance.

Boxes are closed: a point on a face is inside. Bounds may be ``±inf`` (the reference task's
wall is infinite along Y). All lengths in millimetres, in the arm's base frame (Z up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.errors import ConfigError

DEFAULT_FLOOR_CLEARANCE_MM = 50.0


@dataclass(frozen=True, kw_only=True)
class Box:
    """An axis-aligned box ``lo <= p <= hi`` (per axis); any bound may be infinite."""

    name: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self) -> None:
        if len(self.lo) != 3 or len(self.hi) != 3:
            raise ConfigError(f"obstacle {self.name}: min and max need 3 coordinates each")
        for axis, lo, hi in zip("xyz", self.lo, self.hi):
            if math.isnan(lo) or math.isnan(hi):
                raise ConfigError(f"obstacle {self.name}: {axis} bound is NaN")
            if not lo < hi:
                raise ConfigError(f"obstacle {self.name}: {axis} range [{lo}, {hi}] is empty")

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Which of ``points`` (…, 3) lie inside or on the box."""
        p = np.asarray(points, dtype=np.float64)
        return np.all((p >= np.array(self.lo)) & (p <= np.array(self.hi)), axis=-1)


@dataclass(frozen=True, kw_only=True)
class World:
    """The obstacles and the floor clearance: a point with ``z < floor_clearance`` is forbidden."""

    boxes: tuple[Box, ...] = ()
    floor_clearance: float = DEFAULT_FLOOR_CLEARANCE_MM
    _lo: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _hi: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not math.isfinite(self.floor_clearance):
            raise ConfigError("floor_clearance must be finite")
        lo = np.array([b.lo for b in self.boxes], dtype=np.float64).reshape(-1, 3)
        hi = np.array([b.hi for b in self.boxes], dtype=np.float64).reshape(-1, 3)
        object.__setattr__(self, "_lo", lo)
        object.__setattr__(self, "_hi", hi)

    def forbidden(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Which of ``points`` (N, 3) are below the floor clearance or inside a box."""
        p = np.asarray(points, dtype=np.float64)
        bad = p[..., 2] < self.floor_clearance
        if len(self._lo):
            q = p[..., None, :]
            bad |= ((q >= self._lo) & (q <= self._hi)).all(axis=-1).any(axis=-1)
        return bad

    def offender(self, point: ArrayLike) -> str | None:
        """The name of what forbids ``point`` ("floor" or a box name), or None if it is free."""
        p = np.asarray(point, dtype=np.float64).reshape(3)
        if p[2] < self.floor_clearance:
            return "floor"
        for box in self.boxes:
            if box.contains(p):
                return box.name
        return None


def hollow_box(name: str, center: ArrayLike, inner: float, thickness: float) -> tuple[Box, ...]:
    """Six slabs forming a closed hollow cube around ``center``: the cavity is the open cube
    of half-side ``inner``, the walls ``thickness`` thick. Whatever is inside cannot get out
    (a goal sealed in it is unreachable)."""
    c = np.asarray(center, dtype=np.float64).reshape(3)
    slabs = []
    for axis in range(3):
        for sign in (-1, 1):
            lo = c - inner - thickness
            hi = c + inner + thickness
            if sign < 0:
                hi[axis] = c[axis] - inner
            else:
                lo[axis] = c[axis] + inner
            slabs.append(Box(name=f"{name}{axis}{sign:+d}", lo=tuple(lo.tolist()), hi=tuple(hi.tolist())))
    return tuple(slabs)
