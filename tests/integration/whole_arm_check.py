"""An independent dense check of plans under the whole-arm model.

It shares no code with the planner's collision model or kinematics: the arm's DH table and
[links] are read straight from the arm TOML, the obstacles, floor and padding straight
from the scenario TOML; the frames are 4×4 matrix products in numpy; every micro-step
motion is cut into ``substeps`` pieces (all six joints interpolated, as the controller
moves them) and, at each, points are sampled along each link's axis every ``spacing`` mm;
a point collides when it is within radius + padding of a box (the box grown by them) or
lower than the floor plus radius + padding.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from typing import Any

import numpy as np

LINKS = ("upper arm", "forearm", "hand")


def arm_file() -> dict[str, Any]:
    return tomllib.loads(resources.files("ma2k_bus.arm").joinpath("data", "ma2000.toml").read_text())


def scenario_file(name: str) -> dict[str, Any]:
    return tomllib.loads(resources.files("ma2k_bus.world").joinpath("data", f"{name}.toml").read_text())


def frames(units: np.ndarray, arm: dict[str, Any]) -> np.ndarray:
    """(N, 6) references -> (N, 7, 4, 4) frames 0..6 (standard DH, angles from the ranges)."""
    u = np.asarray(units, dtype=np.float64).reshape(-1, 6)
    n = len(u)
    umax = float(arm.get("units_max", 999))
    out = np.empty((n, 7, 4, 4))
    out[:, 0] = np.eye(4)
    for i, j in enumerate(arm["joint"]):
        lo, hi = (math.radians(v) for v in j["range_deg"])
        th = lo + u[:, i] * (hi - lo) / umax + math.radians(j["offset_deg"])
        al = math.radians(j["alpha_deg"])
        a, d = j["a_mm"], j["d_mm"]
        m = np.zeros((n, 4, 4))
        ct, st = np.cos(th), np.sin(th)
        m[:, 0, 0], m[:, 0, 1], m[:, 0, 2], m[:, 0, 3] = ct, -st * math.cos(al), st * math.sin(al), a * ct
        m[:, 1, 0], m[:, 1, 1], m[:, 1, 2], m[:, 1, 3] = st, ct * math.cos(al), -ct * math.sin(al), a * st
        m[:, 2, 1], m[:, 2, 2], m[:, 2, 3] = math.sin(al), math.cos(al), d
        m[:, 3, 3] = 1.0
        out[:, i + 1] = out[:, i] @ m
    return out


def link_polylines(units: np.ndarray, arm: dict[str, Any]) -> list[tuple[str, np.ndarray, float]]:
    """Each link's axis as (name, (N, k, 3) polyline vertices, radius): upper arm from frame 1
    to 2, forearm 2 to 3, hand 3 to 4 to 5 to 6 to the tool point."""
    f = frames(units, arm)
    links = arm.get("links", {})
    tool = float(links.get("tool_mm", 0.0))
    tip = f[:, 6, :3, 3] + tool * f[:, 6, :3, 2]
    o = f[:, :, :3, 3]
    return [("upper arm", o[:, [1, 2]], float(links["upper_arm_radius_mm"])),
            ("forearm", o[:, [2, 3]], float(links["forearm_radius_mm"])),
            ("hand", np.concatenate([o[:, 3:7], tip[:, None]], axis=1), float(links["hand_radius_mm"]))]


def sample_axis(poly: np.ndarray, spacing: float) -> np.ndarray:
    """Points (N, m, 3) along each polyline (N, k, 3), no farther apart than ``spacing``."""
    pts = []
    for s in range(poly.shape[1] - 1):
        a, b = poly[:, s], poly[:, s + 1]
        length = float(np.linalg.norm(b - a, axis=1).max())
        m = max(1, math.ceil(length / spacing))
        t = np.linspace(0.0, 1.0, m + 1)
        pts.append(a[:, None] + (b - a)[:, None] * t[None, :, None])
    return np.concatenate(pts, axis=1)


def hits(points: np.ndarray, reach: float, scenario: dict[str, Any]) -> tuple[np.ndarray, list[str]]:
    """For points (M, 3): which are within ``reach`` of a box or below floor + reach, and the
    name of what each such point is in ('' for free)."""
    floor = float(scenario.get("floor_clearance_mm", 50.0))
    what = np.full(len(points), "", dtype=object)
    bad = points[:, 2] < floor + reach
    what[bad] = "floor"
    for ob in scenario.get("obstacle", []):
        lo, hi = np.array(ob["min"], dtype=float), np.array(ob["max"], dtype=float)
        gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
        inside = (gap * gap).sum(axis=1) <= reach * reach
        what[inside & ~bad] = ob.get("name", "obstacle")
        bad |= inside
    return bad, list(what)


def dense_problems(steps: np.ndarray, scenario: dict[str, Any], *, padding: float | None = None,
                   substeps: int = 4, spacing: float = 5.0, arm: dict[str, Any] | None = None,
                   first: bool = True) -> list[str]:
    """What collides along the micro-steps (N, 6), each motion cut into ``substeps``: a list
    of 'micro-step k (t): the LINK is in NAME' (the first only, unless ``first`` is False).
    Under the scenario's own model: a wrist-centre scenario checks its wrist centre alone
    (unless a ``padding`` asks for the whole arm), any other the whole arm."""
    arm = arm or arm_file()
    pad = float(scenario.get("padding_mm", 20.0)) if padding is None else padding
    s = np.asarray(steps, dtype=np.float64).reshape(-1, 6)
    if len(s) > 1:
        t = np.arange(substeps) / substeps
        q = (s[:-1, None, :] + (s[1:] - s[:-1])[:, None, :] * t[None, :, None]).reshape(-1, 6)
        q = np.vstack([q, s[-1:]])
    else:
        q = s
    out = []
    if scenario.get("collision", "whole-arm") == "wrist-centre" and padding is None:
        # the original model: the wrist centre alone, boxes as they are
        w = frames(q, arm)[:, 3, :3, 3]
        bad, what = hits(w, 0.0, scenario)
        return [f"micro-step {k / substeps:.2f}: the wrist centre is in {what[k]}" for k in np.nonzero(bad)[0]][:1]
    for name, poly, radius in link_polylines(q, arm):
        pts = sample_axis(poly, spacing)
        bad, what = hits(pts.reshape(-1, 3), radius + pad, scenario)
        bad = bad.reshape(len(q), -1)
        for row in np.nonzero(bad.any(axis=1))[0]:
            col = int(np.argmax(bad[row]))
            out.append(f"micro-step {row / substeps:.2f}: the {name} is in {what[row * bad.shape[1] + col]}")
            if first:
                break
    return out
