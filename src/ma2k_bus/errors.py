"""Every exception the library raises on purpose, in one tree.

::

    Ma2kError
    ├── ConfigError            bad configuration or parameters (names the parameter)
    │   ├── ArmModelError      an arm model file that cannot be used
    │   └── ScenarioError      a scenario file that cannot be used
    ├── KinematicsError
    │   ├── UnreachablePose    no solution at all (out of reach, NaN input)
    │   └── JointLimitError    solutions exist but a joint is outside its range
    └── SequenceError          a sequence file or step field out of range or malformed

Search outcomes such as "no path" are values (``ma2k_bus.search.Status``), not exceptions.
"""

from __future__ import annotations


class Ma2kError(Exception):
    """Base class of every error this library raises on purpose."""


class ConfigError(Ma2kError, ValueError):
    """A parameter or configuration value is invalid; the message names it."""


class ArmModelError(ConfigError):
    """An arm model file is missing, malformed or inconsistent."""


class ScenarioError(ConfigError):
    """A scenario file is missing, malformed or inconsistent."""


class KinematicsError(Ma2kError, ValueError):
    """A kinematics request has no acceptable answer."""


class UnreachablePose(KinematicsError):
    """No configuration of the arm reaches the pose, whatever the joint limits."""


class JointLimitError(KinematicsError):
    """A configuration (or every solution of a pose) has a joint outside its range.

    ``joint`` names the offending joint, ``value`` is its value and ``limits`` its range,
    all in the units the message states.
    """

    def __init__(self, message: str, *, joint: str | None = None,
                 value: float | None = None, limits: tuple[float, float] | None = None) -> None:
        super().__init__(message)
        self.joint = joint
        self.value = value
        self.limits = limits


class SequenceError(Ma2kError, ValueError):
    """A sequence file or a step field is malformed or out of range.

    ``line`` is the 1-based line of the file when the error comes from a file.
    """

    def __init__(self, message: str, *, line: int | None = None) -> None:
        super().__init__(f"line {line}: {message}" if line is not None else message)
        self.line = line
