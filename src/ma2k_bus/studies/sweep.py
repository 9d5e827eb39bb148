"""``ma2k sweep``: the original thesis's parameter studies, in lockstep (reproducible).

Each study writes a CSV (one row per run) and a PNG figure into the output folder:

- ``sequential_k1_k2``: sequential nodes generated and effective branching factor over a
  K1 × K2 grid (the original thesis's figures 6.4, 6.5);
- ``parallel_k1_k5``: the larger side's nodes over K1 × K5, bidirectional lockstep with the
  original thesis's heuristic B (its figure 9.1);
- ``parallel_k3_k4``: both parallelisation factors, path length and nodes over K3 × K4
  (figs 9.2–9.5);
- ``trees``: the sequential exploration tree after 10, 60, 90 and 1000 expansions with
  heuristics A, B and C, in C-space and as wrist centres in the workspace (figs 6.7–6.10);
- ``heuristics``: per workspace, the sequential C run and the bidirectional A/B/C runs
  with their speedups (the original thesis's parallel tables);
- ``limits``: per workspace, what bounds a lockstep speedup there: the sequential
  search's nodes from start to goal and from goal to start, and the best lockstep
  speedup over a K3 × K4 grid that includes 0 (no figure).
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ma2k_bus.arm.model import load_arm
from ma2k_bus.extras import require
from ma2k_bus.planner import PlanOptions, plan, plan_bidirectional, speedup
from ma2k_bus.world.scenario import load_scenario

#: the original thesis's termination (the first meeting) and schedule (lag 1): what its
#: speedup figures count
THESIS = {"meeting": "first", "lag": 1}  # and PlanOptions(polish=False): its joined path as it was


@dataclass(frozen=True, kw_only=True)
class Grid:
    """The values each study sweeps."""

    k1: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
    k2: tuple[float, ...] = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
    k5: tuple[int, ...] = (2, 3, 4, 5)
    k3: tuple[float, ...] = (1.0, 10.0, 100.0)
    k4: tuple[float, ...] = (1.0, 10.0, 100.0)
    limits: tuple[float, ...] = (0.0, 1.0, 10.0, 100.0)  # K3 and K4 of the limits study
    max_nodes: int = 100_000


QUICK = Grid(k1=(1.0, 100.0), k2=(1.0, 100.0), k5=(2, 4), k3=(1.0, 100.0), k4=(1.0, 100.0),
             limits=(0.0, 100.0), max_nodes=20_000)


def _bar(done: int, total: int, label: str) -> None:
    width = 30
    filled = int(width * done / total) if total else width
    sys.stderr.write(f"\r  {label:18} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _heatmaps(path: Path, rows: list[dict[str, Any]], x: str, y: str, values: Sequence[str],
              title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    xs = sorted({r[x] for r in rows})
    ys = sorted({r[y] for r in rows})
    fig, axes = plt.subplots(1, len(values), figsize=(5.5 * len(values), 4.5), squeeze=False)
    for ax, value in zip(axes[0], values):
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            if r[value] is not None and r[value] != "":
                grid[ys.index(r[y]), xs.index(r[x])] = float(r[value])
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        ax.set(xlabel=x.upper(), ylabel=y.upper(), title=value.replace("_", " "))
        for (i, j), v in np.ndenumerate(grid):
            if not np.isnan(v):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", color="w", fontsize=7)
        fig.colorbar(im, ax=ax)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def needs() -> None:
    """:class:`ConfigError` when what ``ma2k sweep`` needs (matplotlib) is not installed."""
    require("plot", "drawing the figures")


def sweep(out: str | Path, *, scenario: str = "one-wall", grid: Grid = Grid(),
          progress: Callable[[int, int, str], None] | None = _bar) -> dict[str, Path]:
    """Run the three studies on ``scenario``; returns the files written."""
    needs()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    arm = load_arm()
    sc = load_scenario(scenario)
    written: dict[str, Path] = {}
    tick = progress or (lambda done, total, label: None)

    rows: list[dict[str, Any]] = []
    runs = [(k1, k2) for k1 in grid.k1 for k2 in grid.k2]
    for i, (k1, k2) in enumerate(runs):
        r = plan(sc, arm=arm, options=PlanOptions(k1=k1, k2=k2, max_nodes=grid.max_nodes))
        rows.append({"k1": k1, "k2": k2, "status": r.status.value, "nodes": r.stats.nodes_generated,
                     "branching_factor": r.stats.branching_factor, "path_length": r.stats.path_length})
        tick(i + 1, len(runs), "sequential K1×K2")
    written["sequential_k1_k2.csv"] = folder / "sequential_k1_k2.csv"
    _write_csv(written["sequential_k1_k2.csv"], rows)
    written["sequential_k1_k2.png"] = folder / "sequential_k1_k2.png"
    _heatmaps(written["sequential_k1_k2.png"], rows, "k2", "k1", ("nodes", "branching_factor"),
              f"{scenario}: sequential search over K1 and K2")

    rows = []
    runs5 = [(k1, k5) for k1 in grid.k1 for k5 in grid.k5]
    for i, (k1, k5) in enumerate(runs5):
        r = plan_bidirectional(sc, arm=arm, options=PlanOptions(k1=k1, k2=100.0, max_nodes=grid.max_nodes, polish=False),
                               k3=1.0, k4=100.0, k5=k5, **THESIS)
        e = r.extra
        rows.append({"k1": k1, "k5": k5, "status": r.status.value,
                     "nodes_max": max(e.get("nodes_x", 0), e.get("nodes_y", 0)) if e else None})
        tick(i + 1, len(runs5), "parallel K1×K5")
    written["parallel_k1_k5.csv"] = folder / "parallel_k1_k5.csv"
    _write_csv(written["parallel_k1_k5.csv"], rows)
    written["parallel_k1_k5.png"] = folder / "parallel_k1_k5.png"
    _heatmaps(written["parallel_k1_k5.png"], rows, "k5", "k1", ("nodes_max",),
              f"{scenario}: bidirectional, larger side's nodes over K1 and K5")

    rows = []
    runs34 = [(k3, k4) for k3 in grid.k3 for k4 in grid.k4]
    for i, (k3, k4) in enumerate(runs34):
        r = plan_bidirectional(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0, max_nodes=grid.max_nodes, polish=False),
                               k3=k3, k4=k4, k5=4, **THESIS)
        e = r.extra
        rows.append({"k3": k3, "k4": k4, "status": r.status.value,
                     "nodes_max": max(e.get("nodes_x", 0), e.get("nodes_y", 0)) if e else None,
                     "path_length": r.stats.path_length,
                     "parallelisation_computational": e.get("parallelisation_computational"),
                     "parallelisation_longitudinal": e.get("parallelisation_longitudinal")})
        tick(i + 1, len(runs34), "parallel K3×K4")
    written["parallel_k3_k4.csv"] = folder / "parallel_k3_k4.csv"
    _write_csv(written["parallel_k3_k4.csv"], rows)
    written["parallel_k3_k4.png"] = folder / "parallel_k3_k4.png"
    _heatmaps(written["parallel_k3_k4.png"], rows, "k4", "k3",
              ("parallelisation_computational", "parallelisation_longitudinal", "path_length", "nodes_max"),
              f"{scenario}: bidirectional over K3 and K4")
    written.update(_trees(folder, sc, arm, tick))
    written.update(_heuristic_tables(folder, arm, tick, grid.max_nodes))
    written.update(_limits(folder, arm, tick, grid))
    return written


EXPANSIONS = (10, 60, 90, 1000)


def _trees(folder: Path, sc: Any, arm: Any, tick: Callable[[int, int, str], None]) -> dict[str, Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ma2k_bus.planner import HEURISTICS, Task, prepare
    from ma2k_bus.search import Tree
    rows: list[dict[str, Any]] = []
    fig, axes = plt.subplots(2 * len(HEURISTICS), len(EXPANSIONS), figsize=(4 * len(EXPANSIONS), 6.5 * len(HEURISTICS)))
    done = 0
    for h_i, (label, (k1, k2)) in enumerate(HEURISTICS.items()):
        task = prepare(sc, arm=arm, options=PlanOptions(k1=k1, k2=k2))
        assert isinstance(task, Task)
        tree = Tree(task.start_units[:3], task.goal_units[:3], task.config, task.states)
        expanded = 0
        for e_i, target in enumerate(EXPANSIONS):
            while expanded < target:
                node = tree.pop_best()
                if node is None or tree.reaches_target(node):
                    break
                tree.expand(node)
                expanded += 1
            pts = tree.coords_array()
            parents = np.array(tree.parent)
            depth = np.array(tree.depth, dtype=float)
            wc = task.states.wrist_centres(pts)
            rows += [{"heuristic": label, "expansions": target, "node": i, "waist": int(p[0]),
                      "shoulder": int(p[1]), "elbow": int(p[2]), "parent": int(parents[i]),
                      "depth": int(depth[i])} for i, p in enumerate(pts.astype(int).tolist())]
            for row, (xs, ys, names) in enumerate(((pts[:, 0], pts[:, 1], ("waist", "shoulder")),
                                                   (wc[:, 0], wc[:, 2], ("x (mm)", "z (mm)")))):
                ax = axes[2 * h_i + row, e_i]
                for i, p in enumerate(parents.tolist()):
                    if p >= 0:
                        ax.plot([xs[p], xs[i]], [ys[p], ys[i]], color="0.75", lw=0.5)
                ax.scatter(xs, ys, c=depth / max(1.0, depth.max()), s=4, cmap="viridis")
                ax.set(title=f"{label}: {expanded} expansions, max depth {int(depth.max())}",
                       xlabel=names[0], ylabel=names[1])
            done += 1
            tick(done, len(HEURISTICS) * len(EXPANSIONS), "trees")
    fig.suptitle(f"{sc.name}: exploration trees of the sequential search; colour = relative depth")
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    out = {"trees.csv": folder / "trees.csv", "trees.png": folder / "trees.png"}
    fig.savefig(out["trees.png"], dpi=80)
    plt.close(fig)
    _write_csv(out["trees.csv"], rows)
    return out


def _heuristic_tables(folder: Path, arm: Any, tick: Callable[[int, int, str], None],
                      max_nodes: int) -> dict[str, Path]:
    from ma2k_bus.studies.bench import THESIS_PARALLEL, THESIS_SEQUENTIAL_C
    from ma2k_bus.planner import BI_HEURISTICS
    from ma2k_bus.world.scenario import ORIGINAL as SHIPPED  # the original thesis's tables: its workspaces
    rows: list[dict[str, Any]] = []
    total, done = len(SHIPPED) * (1 + len(BI_HEURISTICS)), 0
    for name in SHIPPED:
        sc = load_scenario(name)
        # the baseline of the speedups runs to the end, even on a quick grid
        seq = plan(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0))
        rows.append({"workspace": name, "run": "sequential C", "nodes": seq.stats.nodes_generated,
                     "speedup": 1.0, "path_length": seq.stats.path_length,
                     "thesis_nodes": THESIS_SEQUENTIAL_C[name]})
        done += 1
        tick(done, total, "A/B/C tables")
        for label, (k3, k4) in BI_HEURISTICS.items():
            r = plan_bidirectional(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0, max_nodes=max_nodes, polish=False),
                                   k3=k3, k4=k4, k5=4, **THESIS)
            biggest = max(r.extra.get("nodes_x", 0), r.extra.get("nodes_y", 0))
            rows.append({"workspace": name, "run": f"bidirectional {label}", "nodes": biggest,
                         "speedup": speedup(seq.stats.nodes_generated, r.extra.get("nodes_x", 0), r.extra.get("nodes_y", 0)),
                         "path_length": r.stats.path_length, "thesis_nodes": THESIS_PARALLEL[name][label]})
            done += 1
            tick(done, total, "A/B/C tables")
    path = folder / "heuristics.csv"
    _write_csv(path, rows)
    return {"heuristics.csv": path}


def _limits(folder: Path, arm: Any, tick: Callable[[int, int, str], None], grid: Grid) -> dict[str, Path]:
    """Per workspace: sequential C forwards (start → goal) and backwards (goal → start),
    and the best lockstep speedup over ``grid.limits`` × ``grid.limits`` (K3, K4)."""
    from ma2k_bus.planner import Task, prepare
    from ma2k_bus.search import search
    from ma2k_bus.world.scenario import ORIGINAL as SHIPPED  # beside the thesis's tables: its workspaces
    rows: list[dict[str, Any]] = []
    pairs = [(k3, k4) for k3 in grid.limits for k4 in grid.limits]
    total, done = len(SHIPPED) * (2 + len(pairs)), 0
    for name in SHIPPED:
        sc = load_scenario(name)
        opts = PlanOptions(k1=1.0, k2=100.0, max_nodes=grid.max_nodes, polish=False)
        # the one-way searches run to the end (the planner's own limit), even on a quick grid
        task = prepare(sc, arm=arm, options=PlanOptions(k1=1.0, k2=100.0))
        assert isinstance(task, Task)
        s, g = task.start_units[:3], task.goal_units[:3]
        one_way = {}
        for label, (a, b) in (("forward", (s, g)), ("backward", (g, s))):
            r = search(a, b, config=task.config, model=task.states)
            one_way[label] = r.stats.nodes_generated if r.solved else None
            done += 1
            tick(done, total, "speedup limits")
        best: tuple[float, float, float] | None = None
        for k3, k4 in pairs:
            r = plan_bidirectional(sc, arm=arm, options=opts, k3=k3, k4=k4, k5=4, **THESIS)
            sp = speedup(one_way["forward"] or 0, r.extra.get("nodes_x", 0), r.extra.get("nodes_y", 0)) \
                if r.solved and one_way["forward"] else None
            if sp is not None and (best is None or sp > best[0]):
                best = (sp, k3, k4)
            done += 1
            tick(done, total, "speedup limits")
        rows.append({"workspace": name, "forward_nodes": one_way["forward"],
                     "backward_nodes": one_way["backward"],
                     "best_speedup": best[0] if best else None,
                     "best_k3": best[1] if best else None, "best_k4": best[2] if best else None,
                     "grid": "x".join(str(v) for v in grid.limits)})
    path = folder / "limits.csv"
    _write_csv(path, rows)
    return {"limits.csv": path}
