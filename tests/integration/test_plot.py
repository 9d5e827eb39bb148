"""The plan's figure says what it draws: every obstacle in its own colour, and the last
panel the wrist centre's distance to each obstacle, whose minimum is the collision model's
own clearance along the micro-steps."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgb

from ma2k_bus.arm.model import load_arm
from ma2k_bus.plot import figure
from ma2k_bus.planner import plan
from ma2k_bus.world import load_scenario
from ma2k_bus.world.collision import WristCentreModel
from ma2k_bus.world.scenario import SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_the_figure_draws_each_obstacle_apart_and_the_distances_to_them(name: str) -> None:
    arm, scenario = load_arm(), load_scenario(name)
    result = plan(scenario, arm=arm)
    assert result.solved
    fig = figure(result, scenario, arm)
    try:
        joints, side, top, distances = fig.axes[:4]
        boxes = [b.name for b in scenario.world.boxes]
        for view in (side, top):
            colours = {p.get_label(): to_rgb(p.get_facecolor()) for p in view.patches}
            assert set(boxes) <= set(colours) <= set(boxes) | {"floor clearance"}
            assert len(set(colours.values())) == len(colours), colours  # no two regions alike
        curves = {line.get_label(): np.asarray(line.get_ydata(), dtype=float) for line in distances.lines}
        assert set(boxes) | {"above the floor clearance"} <= set(curves)
        steps = len(result.micro_steps)
        assert all(len(curves[b]) == steps for b in boxes)
        # the nearest of the curves, micro-step by micro-step, is the collision model's clearance
        nearest = np.min([curves[b] for b in boxes] + [curves["above the floor clearance"]], axis=0)
        model = WristCentreModel(arm, scenario.world).clearance_mm(result.micro_steps[:, :3].astype(float))
        np.testing.assert_allclose(nearest, model, atol=1e-6)
        (closest,) = [k for k in curves if k.startswith("closest:")]
        assert f"{model.min():.1f} mm, micro-step {int(model.argmin())}" in closest
        assert "cost" not in distances.get_title()
    finally:
        plt.close(fig)
