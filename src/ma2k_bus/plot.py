"""The figure of a plan, after the original thesis's figure of its solved reference task:
joints along the path, the wrist-centre path among the obstacles (side and top views), and
the wrist centre's distance to each obstacle and to the floor along the path. Needs
matplotlib (the ``plot`` extra)."""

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
    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    ax = axes[0, 0]
    for j, name in enumerate(JOINT_NAMES):
        ax.plot(steps[:, j], label=name)
    ax.set(title="a) joint references along the path", xlabel="micro-step", ylabel="reference (0–999)")
    ax.legend(fontsize="small", ncol=3)
    for ax, (i, j), title in ((axes[0, 1], (0, 2), "b) wrist centre, side view (x–z)"),
                              (axes[1, 0], (0, 1), "c) wrist centre, top view (x–y)")):
        lo_view = np.minimum(wrist.min(axis=0), 0.0) - 100.0
        hi_view = np.maximum(wrist.max(axis=0), 0.0) + 100.0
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
                       label="floor clearance")
        ax.plot(wrist[:, i], wrist[:, j], "-", color="tab:blue", lw=1.5, label="wrist centre")
        ax.plot(wrist[0, i], wrist[0, j], "o", color="tab:green", label="start")
        ax.plot(wrist[-1, i], wrist[-1, j], "s", color="tab:purple", label="goal")
        ax.plot(0, 0 if j == 1 else arm.joints[0].d, "k^", label="shoulder" if j == 2 else "waist axis")
        ax.set(title=title, xlabel="xyz"[i] + " (mm)", ylabel="xyz"[j] + " (mm)",
               xlim=(lo_view[i], hi_view[i]), ylim=(lo_view[j], hi_view[j]))
        ax.set_aspect("equal", adjustable="box")
        ax.legend(fontsize="small")
    ax = axes[1, 1]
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
    fig.suptitle(f"{scenario.name}: K1 = {result.config.k1:g}, K2 = {result.config.k2:g}, "
                 f"step {result.config.step}, {len(steps)} micro-steps, "
                 f"T = {result.stats.nodes_generated} nodes generated")
    fig.tight_layout()
    return fig
