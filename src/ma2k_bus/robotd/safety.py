"""What the robot daemon checks before it moves the arm, as trusted controllers do.

:func:`check_continuous_path` answers, for a continuous-path step, the reason to refuse
it or None: every reference inside 0..999 and the joint limits, no micro-step whose
largest increment exceeds what the joints can do in one interval, the first micro-step
close to where the arm is (start-state tolerance), and optionally every motion free of
the known obstacles. :func:`watchdog_s` is the execution deadline (expected duration
× 1.1 + 0.5 s, as MoveIt's trajectory execution manager allows by default).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.arm.model import JOINT_NAMES, ArmModel

#: How far (units, any joint) the first micro-step may be from the arm's position.
START_TOLERANCE = 10
WATCHDOG_FACTOR = 1.1
WATCHDOG_MARGIN_S = 0.5


@dataclass(frozen=True, kw_only=True)
class Limits:
    """The daemon's limits: joint ranges in units (inclusive) and speeds in units/s."""

    lo: tuple[int, ...]
    hi: tuple[int, ...]
    speed: tuple[float, ...]
    start_tolerance: int = START_TOLERANCE

    @classmethod
    def of(cls, arm: ArmModel, *, start_tolerance: int = START_TOLERANCE) -> Limits:
        return cls(lo=(0,) * 6, hi=(arm.units_max,) * 6,
                   speed=tuple(float(v) for v in arm.max_speed_units_per_s()),
                   start_tolerance=start_tolerance)


def check_continuous_path(steps: ArrayLike, *, current: ArrayLike, interval_s: float, limits: Limits,
                          motion_free: Callable[[NDArray[np.float64], NDArray[np.float64]],
                                                NDArray[np.bool_]] | None = None) -> str | None:
    """The reason to refuse the continuous-path step ``steps`` (N, 6), or None."""
    s = np.asarray(steps)
    if s.ndim != 2 or s.shape[1] != 6 or len(s) == 0:
        return f"micro-steps must be a non-empty (N, 6) array, not shape {s.shape}"
    if not np.issubdtype(s.dtype, np.integer):
        return "micro-steps must be integer references"
    if not interval_s > 0 or not math.isfinite(interval_s):
        return f"the micro-step interval must be positive, not {interval_s}"
    lo, hi = np.array(limits.lo), np.array(limits.hi)
    bad = (s < lo) | (s > hi)
    if bad.any():
        k, j = map(int, np.argwhere(bad)[0])
        return (f"micro-step {k}: {JOINT_NAMES[j]} reference {int(s[k, j])} is outside "
                f"{limits.lo[j]}..{limits.hi[j]}")
    here = np.asarray(current)
    gap = np.abs(s[0] - here)
    if gap.max() > limits.start_tolerance:
        j = int(gap.argmax())
        return (f"the first micro-step is {int(gap[j])} units from the arm's {JOINT_NAMES[j]} "
                f"(tolerance {limits.start_tolerance}): move the arm to the start first")
    if len(s) > 1:
        inc = np.abs(np.diff(s, axis=0))
        allowed = np.array(limits.speed) * interval_s
        over = inc > allowed + 1e-9
        if over.any():
            k, j = map(int, np.argwhere(over)[0])
            return (f"micro-step {k + 1}: {JOINT_NAMES[j]} moves {int(inc[k, j])} units in "
                    f"{interval_s * 1000:.0f} ms, above its speed limit ({allowed[j]:.1f} units)")
        if motion_free is not None:
            arm3 = s[:, :3].astype(np.float64)
            free = motion_free(arm3[:-1], arm3[1:])
            if not free.all():
                return f"micro-step {int(np.argmin(free)) + 1} collides with a known obstacle"
    return None


def expected_duration_s(n_steps: int, interval_s: float) -> float:
    return n_steps * interval_s


def watchdog_s(n_steps: int, interval_s: float) -> float:
    """The execution deadline: expected duration × 1.1 + 0.5 s."""
    return expected_duration_s(n_steps, interval_s) * WATCHDOG_FACTOR + WATCHDOG_MARGIN_S
