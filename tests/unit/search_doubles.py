"""C-space worlds for the tests of the search core (``ma2k_bus.search``).

A :class:`BoxWorld` is a C-space with closed axis-aligned forbidden boxes given directly
in reference units (no arm, no kinematics). The search takes it as ``model``: the
product's own C-space kind (:class:`~ma2k_bus.world.collision.CSpaceBoxes`, compiled like
every model). Beside it, computed here in numpy and independent of the kernel,
``clearance`` is the exact Chebyshev distance to the nearest box minus a hair (negative
inside or on a box) and ``motion_free`` an exact segment-against-box (slab) test, so the
tests can check the kernel against them. ``in_any_box`` and ``segment_hits_by_sampling``
are a further, deliberately naive check for the tests to audit a planner's output with.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ma2k_bus.world.collision import CSpaceBoxes

HAIR = 1e-9
FAR = 1e9


class BoxWorld:
    """Forbidden closed boxes ``lo <= q <= hi`` (componentwise) in unit coordinates."""

    def __init__(self, boxes: Sequence[tuple[ArrayLike, ArrayLike]] = ()) -> None:
        lo = [np.asarray(b[0], dtype=np.float64) for b in boxes]
        hi = [np.asarray(b[1], dtype=np.float64) for b in boxes]
        self.lo = np.array(lo, dtype=np.float64).reshape(-1, 3)
        self.hi = np.array(hi, dtype=np.float64).reshape(-1, 3)
        assert np.all(self.lo <= self.hi)
        self.model = CSpaceBoxes(list(zip(self.lo, self.hi)))

    # --- the same world computed independently of the kernel ----------------------------
    def clearance(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        q = np.asarray(q, dtype=np.float64).reshape(-1, 3)
        if len(self.lo) == 0:
            return np.full(len(q), FAR)
        # per axis: > 0 outside the box's slab on that axis, <= 0 inside it
        gap = np.maximum(self.lo[None] - q[:, None], q[:, None] - self.hi[None])  # (N, M, 3)
        outside = np.maximum(gap, 0.0).max(axis=2)
        inside = gap.max(axis=2)  # <= 0 when the point is in the closed box
        dist = np.where(outside > 0, outside, inside)
        return dist.min(axis=1) - HAIR

    def motion_free(self, a: NDArray[np.float64], b: NDArray[np.float64],
                    clear_a: object = None, clear_b: object = None) -> NDArray[np.bool_]:
        a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
        if len(self.lo) == 0:
            return np.ones(len(a), dtype=bool)
        d = (b - a)[:, None, :]  # (N, 1, 3)
        a3 = a[:, None, :]
        flat = d == 0
        safe = np.where(flat, 1.0, d)
        t1 = (self.lo[None] - a3) / safe
        t2 = (self.hi[None] - a3) / safe
        within = (a3 >= self.lo[None]) & (a3 <= self.hi[None])
        t_in = np.where(flat, np.where(within, -np.inf, np.inf), np.minimum(t1, t2))
        t_out = np.where(flat, np.where(within, np.inf, -np.inf), np.maximum(t1, t2))
        enter = np.maximum(t_in.max(axis=2), 0.0)
        leave = np.minimum(t_out.min(axis=2), 1.0)
        return ~(enter <= leave).any(axis=1)

    # --- independent checks for the tests ----------------------------------------------
    def in_any_box(self, q: ArrayLike) -> NDArray[np.bool_]:
        q = np.asarray(q, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(q), dtype=bool)
        for lo, hi in zip(self.lo, self.hi):
            out |= np.all((q >= lo) & (q <= hi), axis=1)
        return out

    def segment_hits_by_sampling(self, a: ArrayLike, b: ArrayLike, spacing: float = 0.05) -> bool:
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        n = max(1, int(np.ceil(np.abs(b - a).max() / spacing)))
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        return bool(self.in_any_box(a + t * (b - a)).any())


def empty_world() -> BoxWorld:
    return BoxWorld()


def shell(center: ArrayLike, inner: float, thickness: float) -> list[tuple[NDArray, NDArray]]:
    """Six slabs forming a closed hollow cube around ``center``: the cavity is the open
    cube of half-side ``inner``, the walls are ``thickness`` thick."""
    from ma2k_bus.world.geometry import hollow_box
    return [(np.array(b.lo), np.array(b.hi)) for b in hollow_box("shell", center, inner, thickness)]


def random_box_world(rng: np.random.Generator, units_max: int, n_boxes: int,
                     size: tuple[int, int] = (8, 30)) -> BoxWorld:
    boxes = []
    for _ in range(n_boxes):
        ext = rng.integers(size[0], size[1] + 1, size=3)
        lo = rng.integers(0, units_max - ext + 1)
        boxes.append((lo, lo + ext))
    return BoxWorld(boxes)


def random_free_point(rng: np.random.Generator, world: BoxWorld, units_max: int,
                      margin: int = 0) -> NDArray[np.int64]:
    while True:
        q = rng.integers(margin, units_max - margin + 1, size=3)
        if world.clearance(q[None].astype(np.float64))[0] >= 0:
            return q
