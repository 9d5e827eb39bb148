"""Collision as a function of a configuration, and motion validation between two of them.

The planner sees only the two protocols :class:`StateValidator` and :class:`MotionValidator`;
the default state model is the seed's (wrist centre only, :class:`WristCentreModel`). A
whole-arm model implements the same ``free`` method.

Configurations here are **reference units** (0–999), real-valued, of the first three
joints (waist, shoulder, elbow), shape (N, 3).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.arm.kinematics import wrist_centre
from ma2k_bus.arm.model import ArmModel
from ma2k_bus.errors import ConfigError
from ma2k_bus.world.geometry import World

#: Default motion-check resolution: samples at most this many reference units apart
#: (Chebyshev). One unit is 0.27° of a major joint; with the shipped geometry the wrist
#: centre moves at most about 6 mm between two samples.
DEFAULT_MOTION_RESOLUTION = 1.0


class StateValidator(Protocol):
    """Tells which configurations are collision-free."""

    def free(self, q_units: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``q_units`` (N, 3) reference units → (N,) True where the configuration is free."""
        ...


class MotionValidator(Protocol):
    """Tells which straight C-space motions are collision-free (end points included)."""

    def free(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Motions a[i] → b[i], shapes (N, 3) → (N,) True where the whole motion is free."""
        ...


class WristCentreModel:
    """The seed's collision model: a configuration collides when its wrist centre is inside
    an obstacle or lower than the floor clearance."""

    def __init__(self, arm: ArmModel, world: World) -> None:
        self.arm = arm
        self.world = world
        self._lo = arm.lo[:3]
        self._scale = arm.rad_per_unit[:3]

    def wrist_centres(self, q_units: ArrayLike) -> NDArray[np.float64]:
        q = np.asarray(q_units, dtype=np.float64)[..., :3]
        return wrist_centre(self.arm, self._lo + q * self._scale)

    def free(self, q_units: NDArray[np.float64]) -> NDArray[np.bool_]:
        return ~self.world.forbidden(self.wrist_centres(q_units))


class SampledMotionValidator:
    """Checks a straight motion by sampling it so that consecutive samples (and the start)
    are at most ``resolution`` reference units apart in every joint. The start state is
    assumed valid (it is a node the search already holds); the end state is checked."""

    def __init__(self, states: StateValidator, resolution: float = DEFAULT_MOTION_RESOLUTION) -> None:
        if not resolution > 0 or not math.isfinite(resolution):
            raise ConfigError(f"motion resolution must be a positive number of units, not {resolution}")
        self.states = states
        self.resolution = float(resolution)

    def free(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.bool_]:
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        if len(a) == 0:
            return np.zeros(0, dtype=bool)
        delta = b - a
        n = max(1, math.ceil(float(np.abs(delta).max()) / self.resolution - 1e-9))
        t = np.arange(1, n + 1, dtype=np.float64) / n
        pts = a[:, None, :] + delta[:, None, :] * t[None, :, None]
        return self.states.free(pts.reshape(-1, 3)).reshape(len(a), n).all(axis=1)
