"""What the robot daemon checks before it moves the arm, as trusted controllers do.

:func:`check_continuous_path` answers, for any motion the daemon is about to run (a
plan's micro-steps, or the references it makes itself for a move, a park, a jog or a
sequence's step), the reason to refuse it or None:

- every reference inside 0..999 and the joint limits;
- no increment between two references above the joint's *per-micro-step limit*, what it
  travels at its speed limit in :data:`NOMINAL_INTERVAL_S` (60 ms), whatever the
  interval: a reference far ahead of the arm is a jump the servo makes at full power;
- no increment above what the joint travels at its speed limit in one interval;
- the first reference close to where the arm is (start-state tolerance), and the motion
  from there to it counted as the motion's first;
- the whole motion no longer than :attr:`Limits.max_command_s`;
- optionally, every motion between consecutive references free of the known obstacles
  (``motion_free`` takes the six-joint rows; the plan's collision model decides which
  joints matter: :func:`ma2k_bus.planner.motion_check`).

Increments are whole units, so a limit of x units per interval admits ceil(x).
:func:`watchdog_s` is the execution deadline (expected duration × 1.1 + 0.5 s, as
MoveIt's trajectory execution manager allows by default).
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
#: The interval the per-micro-step increment limit is measured over (the default one).
NOMINAL_INTERVAL_S = 0.06
#: The longest motion one command may run (seconds; ``ma2k robotd --max-command-s``).
MAX_COMMAND_S = 600.0
WATCHDOG_FACTOR = 1.1
WATCHDOG_MARGIN_S = 0.5
#: The least time the arm is given to settle on a motion's last reference, within the
#: arrival tolerance, before the watchdog faults: on the simulated servo it takes
#: 0.18-0.34 s after a hold on the last micro-step (a loaded 2-core machine), so the
#: watchdog's own margin alone is too close to it.
SETTLE_S = 1.5


@dataclass(frozen=True, kw_only=True)
class Limits:
    """The daemon's limits: joint ranges in units (inclusive) and speeds in units/s."""

    lo: tuple[int, ...]
    hi: tuple[int, ...]
    speed: tuple[float, ...]
    start_tolerance: int = START_TOLERANCE
    max_command_s: float = MAX_COMMAND_S

    def __post_init__(self) -> None:
        if not self.max_command_s > 0 or not math.isfinite(self.max_command_s):
            raise ValueError(f"the longest command must be a positive number of seconds, not {self.max_command_s}")

    @classmethod
    def of(cls, arm: ArmModel, *, start_tolerance: int = START_TOLERANCE,
           max_command_s: float = MAX_COMMAND_S) -> Limits:
        return cls(lo=(0,) * 6, hi=(arm.units_max,) * 6,
                   speed=tuple(float(v) for v in arm.max_speed_units_per_s()),
                   start_tolerance=start_tolerance, max_command_s=max_command_s)

    def per_interval(self, interval_s: float) -> NDArray[np.int64]:
        """The largest increment (units) each joint may make in ``interval_s``."""
        return np.ceil(np.array(self.speed) * interval_s - 1e-9).astype(np.int64)

    @property
    def max_increment(self) -> NDArray[np.int64]:
        """The per-micro-step limit: each joint's increment at its speed over 60 ms."""
        return self.per_interval(NOMINAL_INTERVAL_S)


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
    if len(s) * interval_s > limits.max_command_s:
        return (f"{len(s)} micro-steps at {interval_s * 1000:.0f} ms take {len(s) * interval_s:.0f} s, longer "
                f"than one command may run ({limits.max_command_s:g} s)")
    here = np.asarray(current)
    gap = np.abs(s[0] - here)
    if gap.max() > limits.start_tolerance:
        j = int(gap.argmax())
        return (f"the first micro-step is {int(gap[j])} units from the arm's {JOINT_NAMES[j]} "
                f"(tolerance {limits.start_tolerance}): move the arm to the start first")
    if len(s) > 1:
        inc = np.abs(np.diff(s, axis=0))
        for allowed, what in ((limits.max_increment, "the per-micro-step limit"),
                              (limits.per_interval(interval_s), "its speed limit")):
            over = inc > allowed
            if over.any():
                k, j = map(int, np.argwhere(over)[0])
                return (f"micro-step {k + 1}: {JOINT_NAMES[j]} moves {int(inc[k, j])} units in "
                        f"{interval_s * 1000:.0f} ms, above {what} ({int(allowed[j])} units)")
    if motion_free is not None:  # from where the arm is, through every micro-step, all six joints
        rows = np.vstack([here[None, :6], s]).astype(np.float64)
        free = motion_free(rows[:-1], rows[1:])
        if not free.all():
            return f"micro-step {int(np.argmin(free))} collides with a known obstacle"
    return None


def expected_duration_s(n_steps: int, interval_s: float) -> float:
    return n_steps * interval_s


def watchdog_s(n_steps: int, interval_s: float) -> float:
    """The execution deadline: expected duration × 1.1 + 0.5 s."""
    return expected_duration_s(n_steps, interval_s) * WATCHDOG_FACTOR + WATCHDOG_MARGIN_S
