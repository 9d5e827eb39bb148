"""Forward and inverse kinematics of the MA2000 model.

Conventions (docs/ARM.md has the figure-free description):

- Frames follow the standard Denavit–Hartenberg convention of the arm model file:
  ``A_i = Rz(q_i + offset_i) · Tz(d_i) · Tx(a_i) · Rx(alpha_i)``; frame 0 is the base,
  Z0 the waist axis pointing up, X0 the waist's zero direction.
- The **wrist centre** W is the origin of frame 3. It depends on waist, shoulder and elbow
  only; it is the point the planner's collision test and the scenario positions use.
- A **pose** is the wrist-centre position ``(x, y, z)`` in mm plus the gripper's orientation
  as three angles in degrees. With ``a`` the approach axis (Z6, pointing out of the gripper):

  - *azimuth*: heading of ``a`` in the horizontal plane, from +X0 towards +Y0;
  - *meridian*: angle of ``a`` below the horizontal (0 horizontal, +90 straight down);
  - *roll*: turn of the gripper about ``a``; at roll 0 the Y6 axis (the jaws' closing
    direction) is horizontal, positive roll turns it right-handed about ``a``.

  Equivalently ``R06 = Rz(azimuth) · Ry(90° + meridian) · Rz(roll)``. The reference task has
  azimuth −90°, meridian 45°, roll 0°: the gripper points down at 45° towards −Y0.
- Inverse kinematics returns every solution inside the joint limits, up to four: waist
  *front* (reaching over the wrist centre's side) or *back*, elbow *up* or *down*. For each
  the wrist has one solution with the yaw joint inside its range, because for this
  structure ``R36 = Rz(q4 + o4) · Ry(q5 + o5) · Rz(q6 + o6)``.

All angles here are radians unless a name says ``_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.arm.model import JOINT_NAMES, ArmModel, Joint
from ma2k_bus.errors import ArmModelError, JointLimitError, UnreachablePose

_TOL = 1e-9


@dataclass(frozen=True, kw_only=True)
class Pose:
    """Wrist-centre position (mm) and gripper orientation (degrees); see the module doc."""

    x: float
    y: float
    z: float
    azimuth: float = 0.0
    meridian: float = 0.0
    roll: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "z", "azimuth", "meridian", "roll"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise UnreachablePose(f"pose {name} must be a finite number, not {value!r}")

    @property
    def position(self) -> NDArray[np.float64]:
        return np.array([self.x, self.y, self.z], dtype=np.float64)


@dataclass(frozen=True, kw_only=True)
class IkSolution:
    """One inverse-kinematics solution: joint angles (radians, shape (6,)) and its branch."""

    q: NDArray[np.float64]
    front: bool
    elbow_up: bool

    @property
    def label(self) -> str:
        return f"{'front' if self.front else 'back'}/{'elbow-up' if self.elbow_up else 'elbow-down'}"


def rot_z(t: float) -> NDArray[np.float64]:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(t: float) -> NDArray[np.float64]:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def orientation_matrix(azimuth_deg: float, meridian_deg: float, roll_deg: float) -> NDArray[np.float64]:
    """The gripper's rotation R06 for the three pose angles (degrees)."""
    return (rot_z(math.radians(azimuth_deg)) @ rot_y(math.radians(90.0 + meridian_deg))
            @ rot_z(math.radians(roll_deg)))


def orientation_angles(r06: NDArray[np.float64]) -> tuple[float, float, float]:
    """Inverse of :func:`orientation_matrix`: (azimuth, meridian, roll) in degrees.

    With the approach axis vertical the azimuth is undefined; it is then reported as 0
    and the whole turn about the vertical goes into roll.
    """
    a = r06[:, 2]
    meridian = math.asin(max(-1.0, min(1.0, -a[2])))
    horiz = math.hypot(a[0], a[1])
    azimuth = math.atan2(a[1], a[0]) if horiz > 1e-9 else 0.0
    m = (rot_z(azimuth) @ rot_y(math.pi / 2 + meridian)).T @ r06
    roll = math.atan2(m[1, 0], m[0, 0])
    return math.degrees(azimuth), math.degrees(meridian), math.degrees(roll)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> NDArray[np.float64]:
    """One standard DH transform as a 4×4 matrix."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def fk_frames(model: ArmModel, q: ArrayLike) -> NDArray[np.float64]:
    """All frames for joint angles ``q`` (radians, (6,)): shape (7, 4, 4), frame 0 = base."""
    q = np.asarray(q, dtype=np.float64).reshape(6)
    frames = np.empty((7, 4, 4))
    frames[0] = np.eye(4)
    for i, joint in enumerate(model.joints):
        frames[i + 1] = frames[i] @ dh_transform(q[i] + joint.offset, joint.d, joint.a, joint.alpha)
    return frames


def gripper_pose(model: ArmModel, q: ArrayLike) -> NDArray[np.float64]:
    """The gripper frame (frame 6) as a 4×4 matrix."""
    return fk_frames(model, q)[6]


def pose_of(model: ArmModel, q: ArrayLike) -> Pose:
    """The :class:`Pose` (wrist centre + gripper angles) of joint angles ``q``."""
    frames = fk_frames(model, q)
    az, me, ro = orientation_angles(frames[6][:3, :3])
    w = frames[3][:3, 3]
    return Pose(x=float(w[0]), y=float(w[1]), z=float(w[2]), azimuth=az, meridian=me, roll=ro)


def wrist_centre(model: ArmModel, q: ArrayLike) -> NDArray[np.float64]:
    """Wrist-centre positions (mm) for waist/shoulder/elbow angles, batched.

    ``q`` has shape (..., 3) or more columns (extra ones are ignored); returns (..., 3).
    This is the hot path of the collision test: elementwise numpy, no matrices.
    """
    q = np.asarray(q, dtype=np.float64)
    j1, j2, j3 = model.joints[:3]
    # frame-3 origin expressed in frame 2, then carried back through frames 2 and 1
    t3 = q[..., 2] + j3.offset
    px, py, pz = j3.a * np.cos(t3), j3.a * np.sin(t3), np.full_like(t3, j3.d)
    for joint, theta in ((j2, q[..., 1] + j2.offset), (j1, q[..., 0] + j1.offset)):
        ct, st = np.cos(theta), np.sin(theta)
        ca, sa = math.cos(joint.alpha), math.sin(joint.alpha)
        px, py, pz = (ct * px - st * ca * py + st * sa * pz + joint.a * ct,
                      st * px + ct * ca * py - ct * sa * pz + joint.a * st,
                      sa * py + ca * pz + joint.d)
    return np.stack([px, py, pz], axis=-1)


def has_planar_arm(model: ArmModel) -> bool:
    """True when waist/shoulder/elbow have the MA2000 (PUMA-like) structure: a1 = 0,
    alpha1 = +90°, d2 = d3 = 0, alpha2 = alpha3 = 0, so that the wrist centre is
    ``(r cos t1, r sin t1, d1 + a2 sin t2 + a3 sin(t2 + t3))``, ``r = a2 cos t2 + a3 cos(t2 + t3)``."""
    j = model.joints
    return (abs(j[0].a) < _TOL and abs(j[0].alpha - math.pi / 2) < _TOL
            and abs(j[1].d) < _TOL and abs(j[2].d) < _TOL
            and abs(j[1].alpha) < _TOL and abs(j[2].alpha) < _TOL)


def wrist_centre_fast(model: ArmModel, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`wrist_centre` in closed form for models where :func:`has_planar_arm` holds."""
    j1, j2, j3 = model.joints[:3]
    t1 = q[..., 0] + j1.offset
    t2 = q[..., 1] + j2.offset
    t23 = t2 + q[..., 2] + j3.offset
    r = j2.a * np.cos(t2) + j3.a * np.cos(t23)
    out = np.empty(q.shape[:-1] + (3,))
    out[..., 0] = r * np.cos(t1)
    out[..., 1] = r * np.sin(t1)
    out[..., 2] = j1.d + j2.a * np.sin(t2) + j3.a * np.sin(t23)
    return out


def wrist_lipschitz(model: ArmModel) -> float:
    """A bound (mm per reference unit) on how far the wrist centre moves when no joint of
    waist, shoulder, elbow moves more than one unit: ``sum_i lever_i · rad_per_unit_i``, with
    ``lever_i`` the sum of the link lengths (|a|, |d|) from joint i to the wrist centre."""
    j = model.joints
    rpu = model.rad_per_unit
    total = 0.0
    for i in range(3):
        lever = sum(abs(j[k].a) for k in range(i, 3)) + sum(abs(j[k].d) for k in range(i + 1, 3))
        total += lever * float(rpu[i])
    return total


def _check_structure(model: ArmModel) -> None:
    j = model.joints
    ok = (has_planar_arm(model)
          and abs(j[3].alpha + math.pi / 2) < _TOL and abs(j[4].alpha - math.pi / 2) < _TOL
          and abs(j[1].a) > _TOL and abs(j[2].a) > _TOL)
    if not ok:
        raise ArmModelError(
            "inverse kinematics needs the MA2000 structure: a1 = 0, alpha1 = +90°, d2 = d3 = 0, "
            "alpha2 = alpha3 = 0, alpha4 = -90°, alpha5 = +90°, a2, a3 non-zero")


def _into_range(angle: float, lo: float, hi: float) -> float | None:
    """The representative of ``angle`` (mod 2π) inside [lo, hi], or None."""
    k = math.floor((angle - lo) / (2 * math.pi))
    candidate = angle - k * 2 * math.pi
    if candidate > hi + 1e-9 and candidate - 2 * math.pi >= lo - 1e-9:
        candidate -= 2 * math.pi
    return candidate if lo - 1e-9 <= candidate <= hi + 1e-9 else None


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def _split_wrist_lock(pitch: Joint, roll: Joint, m: NDArray[np.float64], *,
                      locked_straight: bool) -> tuple[float, float]:
    """Share the one defined angle between pitch and roll so both are in range if possible.

    With t5 = 0, ``m = Rz(t4 + t6)``; with t5 = π, ``m = Rz(t4) · Ry(π) · Rz(t6)`` and only
    ``t4 − t6 = atan2(−m10, −m00)`` is defined. Of the splits of that angle (and of it
    ± 2π) the even one is tried first; failing that, the one that puts pitch at its limit.
    """
    sign = 1.0 if locked_straight else -1.0  # t6 = sign · (total − t4)
    total = (math.atan2(m[1, 0], m[0, 0]) if locked_straight
             else math.atan2(-m[1, 0], -m[0, 0]))
    # in joint terms: q4 + sign·q6 = total − o4 − sign·o6
    target = total - pitch.offset - sign * roll.offset
    for wrapped in (target, target - 2 * math.pi, target + 2 * math.pi):
        for q4 in (wrapped / 2, pitch.lo, pitch.hi):
            q6 = sign * (wrapped - q4)
            if pitch.lo - 1e-12 <= q4 <= pitch.hi + 1e-12 and roll.lo - 1e-12 <= q6 <= roll.hi + 1e-12:
                return q4 + pitch.offset, q6 + roll.offset
    q4 = target / 2
    return q4 + pitch.offset, sign * (target - q4) + roll.offset


def ik_candidates(model: ArmModel, pose: Pose) -> list[IkSolution]:
    """Every solution of the pose regardless of joint limits (angles wrapped to (−π, π]).

    Raises :class:`UnreachablePose` when the wrist centre is out of the arm's reach.
    """
    _check_structure(model)
    j = model.joints
    a2, a3, d1 = j[1].a, j[2].a, j[0].d
    x, y, z = pose.x, pose.y, pose.z
    s = z - d1
    rho = math.hypot(x, y)
    reach_sq = rho * rho + s * s
    c3 = (reach_sq - a2 * a2 - a3 * a3) / (2 * a2 * a3)
    if c3 > 1 + 1e-12 or c3 < -1 - 1e-12:
        dist = math.sqrt(reach_sq)
        raise UnreachablePose(
            f"wrist centre ({x:g}, {y:g}, {z:g}) mm is {dist:.1f} mm from the shoulder; "
            f"the arm reaches {abs(abs(a2) - abs(a3)):.1f} to {abs(a2) + abs(a3):.1f} mm")
    c3 = max(-1.0, min(1.0, c3))
    r06 = orientation_matrix(pose.azimuth, pose.meridian, pose.roll)
    waist = math.atan2(y, x) if rho > 1e-9 else 0.0
    solutions = []
    for front in (True, False):
        t1 = waist if front else waist + math.pi
        r = rho if front else -rho
        for elbow_sign in (-1.0, 1.0):
            t3 = elbow_sign * math.acos(c3)
            t2 = math.atan2(s, r) - math.atan2(a3 * math.sin(t3), a2 + a3 * math.cos(t3))
            elbow = (a2 * math.cos(t2), a2 * math.sin(t2))
            cross = r * elbow[1] - s * elbow[0]
            elbow_up = cross * (1.0 if front else -1.0) > 0 if rho > 1e-9 else elbow_sign < 0
            thetas = [t1, t2, t3]
            r03 = np.eye(3)
            for theta, joint in zip(thetas, j[:3]):
                r03 = r03 @ dh_transform(theta, joint.d, joint.a, joint.alpha)[:3, :3]
            m = r03.T @ r06  # = Rz(t4) Ry(t5) Rz(t6), t5 in [0, π]
            t5 = math.atan2(math.hypot(m[0, 2], m[1, 2]), m[2, 2])
            if math.sin(t5) > 1e-9:
                t4 = math.atan2(m[1, 2], m[0, 2])
                t6 = math.atan2(m[2, 1], -m[2, 0])
            else:  # wrist lock: only t4 + t6 (t5 = 0) or t4 - t6 (t5 = π) is defined
                t4, t6 = _split_wrist_lock(j[3], j[5], m, locked_straight=m[2, 2] > 0)
            thetas += [t4, t5, t6]
            q = np.array([_wrap(t - jt.offset) for t, jt in zip(thetas, j)])
            solutions.append(IkSolution(q=q, front=front, elbow_up=bool(elbow_up)))
    return solutions


def ik(model: ArmModel, pose: Pose) -> list[IkSolution]:
    """All solutions of ``pose`` inside the joint limits (up to four), angles in range.

    Raises :class:`UnreachablePose` when no configuration reaches the wrist centre, and
    :class:`JointLimitError` naming the joint when every solution breaks a joint limit.
    """
    inside: list[IkSolution] = []
    violations: list[tuple[str, float, float, float]] = []
    for sol in ik_candidates(model, pose):
        q = []
        for name, angle, joint in zip(JOINT_NAMES, sol.q, model.joints):
            fitted = _into_range(angle, joint.lo, joint.hi)
            if fitted is None:
                violations.append((name, angle, joint.lo, joint.hi))
                break
            q.append(min(max(fitted, joint.lo), joint.hi))
        else:
            inside.append(IkSolution(q=np.array(q), front=sol.front, elbow_up=sol.elbow_up))
    if not inside:
        name, angle, lo, hi = violations[0]
        raise JointLimitError(
            f"pose {pose} has no solution inside the joint limits: e.g. {name} would be "
            f"{math.degrees(angle):.1f}° (range {math.degrees(lo):.1f}° to {math.degrees(hi):.1f}°)",
            joint=name, value=math.degrees(angle), limits=(math.degrees(lo), math.degrees(hi)))
    return inside


def ik_nearest(model: ArmModel, pose: Pose, near: ArrayLike) -> IkSolution:
    """The solution of ``pose`` nearest to joint angles ``near`` (radians, (6,)).

    Nearness is the time to move there: the largest joint change in reference units
    (the same Chebyshev measure the planner uses). Ties go to the earlier branch in the
    order front/up, front/down, back/up, back/down.
    """
    near_u = model.rad_to_units(np.asarray(near, dtype=np.float64).reshape(6))
    best = min(ik(model, pose),
               key=lambda sol: float(np.max(np.abs(model.rad_to_units(sol.q) - near_u))))
    return best
