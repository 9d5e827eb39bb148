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
from ma2k_bus.world.scenario import ORIGINAL, WHOLE_ARM_TASKS


@pytest.mark.parametrize("name", ORIGINAL)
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


@pytest.mark.parametrize("name", WHOLE_ARM_TASKS)
def test_a_whole_arm_figure_draws_the_links_and_each_links_distance(name: str) -> None:
    from ma2k_bus.world.collision import WholeArmModel
    arm, scenario = load_arm(), load_scenario(name)
    result = plan(scenario, arm=arm)
    assert result.solved
    fig = figure(result, scenario, arm)
    try:
        _, side, top, distances = fig.axes[:4]
        chains = WholeArmModel(arm, scenario.world).chains(result.micro_steps.astype(float))
        for view, (i, j) in ((side, (0, 2)), (top, (0, 1))):
            (first,) = [line for line in view.lines if line.get_label().startswith("the arm at micro-steps 0,")]
            # the first pose drawn is the start: shoulder, elbow, wrist centre
            np.testing.assert_allclose(first.get_xdata(), chains[0, :3, i], atol=1e-6)
            np.testing.assert_allclose(first.get_ydata(), chains[0, :3, j], atol=1e-6)
        curves = {line.get_label(): np.asarray(line.get_ydata(), dtype=float) for line in distances.lines}
        for link in ("upper arm", "forearm", "hand"):
            assert len(curves[link]) == len(result.micro_steps)
            # sampled along the link, never nearer than the model keeps it: the padding
            assert curves[link].min() >= scenario.padding_mm - 1e-6, link
    finally:
        plt.close(fig)
