"""The `paper` run carried by an arm reproduces the free-flying run (vs25's simulation loop)."""

from __future__ import annotations

import numpy as np
import pytest

from robots import build_arm_carrier
from vs25.presets import load_scenario
from vs25.simulation import run


@pytest.fixture(scope="module")
def paper_runs():
    """The `paper` scenario and its free-flying run."""
    scenario = load_scenario("paper")
    return scenario, run(scenario)


@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7"])
def test_arm_reproduces_the_free_flying_image_trajectory(paper_runs, name):
    scenario, free = paper_runs
    assert free.status == "converged"
    carried = run(scenario, build_arm_carrier(name, scenario.desired_pose, scenario.initial_pose))
    assert carried.status == "converged"
    assert carried.iterations == free.iterations
    worst_px = max(
        float(np.abs(a.points_px - b.points_px).max())
        for a, b in zip(carried.steps, free.steps, strict=True)
    )
    assert worst_px < 0.01  # a fraction of a pixel at every image (measured: ~1e-8 px)
    assert carried.steps[0].q is not None  # the loop logs the joints


def test_a_few_degrees_of_hand_eye_error_still_converge(paper_runs):
    scenario, free = paper_runs
    carrier = build_arm_carrier(
        "panda",
        scenario.desired_pose,
        scenario.initial_pose,
        hand_eye_rotation_error_deg=5.0,
        hand_eye_translation_error_mm=5.0,
    )
    result = run(scenario, carrier)
    assert result.status == "converged"
    assert result.iterations > free.iterations  # the wrong Jacobian costs some images
