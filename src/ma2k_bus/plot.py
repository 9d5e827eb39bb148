"""The figure of a plan, after the original thesis's figure of its solved reference task:
joints along the path, the wrist-centre path among the obstacles with the arm's links drawn
at several poses (side and top views), and the distance to each obstacle and to the floor
along the path (the wrist centre's under the wrist-centre model; each link's surface under
the whole-arm model). Needs matplotlib (the ``plot`` extra)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ma2k_bus.arm.model import JOINT_NAMES, ArmModel
from ma2k_bus.errors import ConfigError
from ma2k_bus.extras import require
from ma2k_bus.planner import PlanResult
from ma2k_bus.world.collision import WristCentreModel
from ma2k_bus.world.scenario import Scenario

_VIEW = 700.0  # mm: half-width of the drawn workspace when a box is unbounded
FORMATS = (".png", ".svg", ".pdf")  # what matplotlib writes by itself, told apart by the suffix
# one colour per obstacle, none of those the path, its ends and the floor are drawn in
_OBSTACLE_COLOURS = ("tab:red", "tab:orange", "tab:olive", "tab:cyan", "tab:pink", "tab:gray")


def _distance_mm(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Euclidean distance (mm) from each point (n, 3) to the box [lo, hi]; 0 inside."""
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.sqrt((gap * gap).sum(axis=1))


#: How many poses of the arm panels b and c draw (start and goal included).
POSES = 6


def link_points(arm: ArmModel, steps: np.ndarray, per_link: int = 24) -> dict[str, tuple[np.ndarray, float]]:
    """Points (n, per_link·k, 3) along each link's axis at every micro-step, and its radius:
    upper arm, forearm, hand (wrist centre to the tool point)."""
    from ma2k_bus.arm.kinematics import fk_frames
    q = arm.units_to_rad(np.asarray(steps, dtype=np.float64))
    f = np.array([fk_frames(arm, row) for row in q])
    o = f[:, :, :3, 3]
    tip = o[:, 6] + arm.links.tool * f[:, 6, :3, 2]
    t = np.linspace(0.0, 1.0, per_link)[None, :, None]
    def along(*pts: np.ndarray) -> np.ndarray:
        return np.concatenate([a[:, None] + (b - a)[:, None] * t for a, b in zip(pts[:-1], pts[1:])], axis=1)
    links = arm.links
    return {"upper arm": (along(o[:, 1], o[:, 2]), links.upper_arm_radius),
            "forearm": (along(o[:, 2], o[:, 3]), links.forearm_radius),
            "hand": (along(o[:, 3], o[:, 4], o[:, 6], tip), links.hand_radius)}


def check_plot_target(path: str | Path) -> None:
    """:class:`ConfigError` unless a plot can be drawn into ``path``: a suffix of
    :data:`FORMATS` and matplotlib installed (judged before the plan is made)."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ConfigError(f"--plot {path}: the file's suffix says its format: {', '.join(FORMATS)}, not "
                          f"{suffix or 'none'}")
    require("plot", "--plot")


def plot_plan(result: PlanResult, scenario: Scenario, arm: ArmModel, path: str | Path) -> Path:
    """Draw the figure for a solved plan into ``path`` (PNG, SVG or PDF by its suffix)."""
    check_plot_target(path)
    import matplotlib.pyplot as plt
    fig = figure(result, scenario, arm)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def figure(result: PlanResult, scenario: Scenario, arm: ArmModel) -> Any:
    """The plan's figure (a matplotlib ``Figure``; the caller closes it). Panels a-d in
    ``fig.axes`` order: joints, side view, top view, distances."""
    require("plot", "--plot")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle
    if not result.solved:
        raise ConfigError(f"nothing to plot: the plan ended with {result.status.value}")
    steps = result.micro_steps
    wrist = WristCentreModel(arm, scenario.world).wrist_centres(steps[:, :3].astype(np.float64))
    whole = scenario.collision == "whole-arm"
    from ma2k_bus.arm.kinematics import fk_frames
    poses = np.unique(np.linspace(0, len(steps) - 1, POSES).round().astype(int))
    chains = [fk_frames(arm, arm.units_to_rad(steps[k].astype(np.float64))) for k in poses]
    chains = [np.vstack([c[1:4, :3, 3], c[4, :3, 3], c[6, :3, 3] + arm.links.tool * c[6, :3, 2]]) for c in chains]
    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    ax = axes[0, 0]
    for j, name in enumerate(JOINT_NAMES):
        ax.plot(steps[:, j], label=name)
    ax.set(title="a) joint references along the path", xlabel="micro-step", ylabel="reference (0–999)")
    ax.legend(fontsize="small", ncol=3)
    drawn = np.vstack([wrist, *chains])
    for ax, (i, j), title in ((axes[0, 1], (0, 2), "b) the arm and the wrist centre, side view (x–z)"),
                              (axes[1, 0], (0, 1), "c) the arm and the wrist centre, top view (x–y)")):
        lo_view = np.minimum(drawn.min(axis=0), 0.0) - 100.0
        hi_view = np.maximum(drawn.max(axis=0), 0.0) + 100.0
        for k, box in enumerate(scenario.world.boxes):
            lo = np.clip(np.array(box.lo), -_VIEW, _VIEW)
            hi = np.clip(np.array(box.hi), -_VIEW, _VIEW)
            if i == 0 and j == 2 and box.lo[2] == -np.inf:
                lo[2] = 0.0
            ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j],
                                   color=_OBSTACLE_COLOURS[k % len(_OBSTACLE_COLOURS)], alpha=0.3,
                                   label=box.name))
        if j == 2:
            ax.axhspan(lo_view[2], scenario.world.floor_clearance, color="tab:brown", alpha=0.2,
                       label="floor" if whole else "floor clearance")
        for n, (k, c) in enumerate(zip(poses, chains)):  # the links at a few poses, fading along the path
            shade = 0.75 - 0.55 * n / max(1, len(poses) - 1)
            ax.plot(c[:3, i], c[:3, j], "-", color=str(shade), lw=4 if whole else 2, solid_capstyle="round",
                    label="the arm at micro-steps " + ", ".join(map(str, poses)) if n == 0 else None)
            ax.plot(c[2:, i], c[2:, j], "-", color=str(shade), lw=2.5 if whole else 1.2)
        ax.plot(wrist[:, i], wrist[:, j], "-", color="tab:blue", lw=1.5, label="wrist centre")
        ax.plot(wrist[0, i], wrist[0, j], "o", color="tab:green", label="start")
        ax.plot(wrist[-1, i], wrist[-1, j], "s", color="tab:purple", label="goal")
        ax.plot(0, 0 if j == 1 else arm.joints[0].d, "k^", label="shoulder" if j == 2 else "waist axis")
        ax.set(title=title, xlabel="xyz"[i] + " (mm)", ylabel="xyz"[j] + " (mm)",
               xlim=(lo_view[i], hi_view[i]), ylim=(lo_view[j], hi_view[j]))
        ax.set_aspect("equal", adjustable="box")
        ax.legend(fontsize="x-small", framealpha=0.5)
    ax = axes[1, 1]
    if whole:
        _link_distances(ax, arm, scenario, steps)
    else:
        _wrist_distances(ax, scenario, wrist)
    model = (f"whole arm, padding {scenario.padding_mm:g} mm" if whole else "wrist centre")
    fig.suptitle(f"{scenario.name} ({model}): K1 = {result.config.k1:g}, K2 = {result.config.k2:g}, "
                 f"step {result.config.step}, {len(steps)} micro-steps, "
                 f"T = {result.stats.nodes_generated} nodes generated")
    fig.tight_layout()
    return fig


def _link_distances(ax: Any, arm: ArmModel, scenario: Scenario, steps: np.ndarray) -> None:
    """Panel d under the whole-arm model: each link's surface distance (mm, its radius
    taken off) to the nearest obstacle or the floor, and the padding it must keep."""
    overall = (np.inf, 0, "")
    for colour, (name, (pts, radius)) in zip(("tab:blue", "tab:green", "tab:purple"),
                                             link_points(arm, steps).items()):
        flat = pts.reshape(-1, 3)
        d = flat[:, 2] - scenario.world.floor_clearance
        for box in scenario.world.boxes:
            d = np.minimum(d, _distance_mm(flat, np.array(box.lo), np.array(box.hi)))
        d = d.reshape(pts.shape[:2]).min(axis=1) - radius
        ax.plot(d, color=colour, label=name)
        m = int(np.argmin(d))
        if d[m] < overall[0]:
            overall = (float(d[m]), m, name)
    ax.axhline(scenario.padding_mm, color="k", ls="--", lw=1, label=f"padding {scenario.padding_mm:g} mm")
    ax.plot(overall[1], overall[0], "kv", label=f"closest: the {overall[2]}, {overall[0]:.1f} mm, "
                                               f"micro-step {overall[1]}")
    ax.set(title="d) each link's distance to the obstacles and the floor",
           xlabel="micro-step", ylabel="distance from the link's surface (mm)", ylim=(0, None))
    ax.legend(fontsize="small")


def _wrist_distances(ax: Any, scenario: Scenario, wrist: np.ndarray) -> None:
    """Panel d under the wrist-centre model: the wrist centre's distance to each obstacle."""
    floor = wrist[:, 2] - scenario.world.floor_clearance
    ax.plot(floor, color="tab:brown", label="above the floor clearance")
    nearest = floor.copy()
    for k, box in enumerate(scenario.world.boxes):
        d = _distance_mm(wrist, np.array(box.lo), np.array(box.hi))
        ax.plot(d, color=_OBSTACLE_COLOURS[k % len(_OBSTACLE_COLOURS)], label=box.name)
        nearest = np.minimum(nearest, d)
    m = int(np.argmin(nearest))
    ax.plot(m, nearest[m], "kv", label=f"closest: {nearest[m]:.1f} mm, micro-step {m}")
    ax.set(title="d) wrist centre's distance to the obstacles",
           xlabel="micro-step", ylabel="distance (mm)", ylim=(0, None))
    ax.legend(fontsize="small")
