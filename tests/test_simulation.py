"""The servo loop end to end: the paper's results, exponential decrease at the rate λ,
calibration robustness, determinism, and 200 random starts in the half space."""

from __future__ import annotations

import collections
import itertools

import numpy as np
import pytest

from vs25.presets import PRESETS, load_scenario
from vs25.simulation import Simulation, run

from .conftest import random_visible_pose


def test_paper_25d_converges_with_every_mark_in_the_image(paper) -> None:
    result = run(paper)
    assert result.status == "converged"
    assert result.final_max_error_px < 0.5
    assert all(step.visible.all() for step in result.steps)
    assert np.allclose(result.steps[-1].pose, paper.desired_pose, atol=2e-3)


def test_paper_ibvs_loses_the_target_as_in_figs_9_10(paper) -> None:
    result = run(paper.with_changes(law="ibvs"))
    assert result.status == "features_left_image"
    assert result.iterations < 20


def test_pbvs_is_reported_whatever_it_does(paper) -> None:
    result = run(paper.with_changes(law="pbvs"))
    assert result.status in {"converged", "features_left_image"}
    assert not result.steps[-1].visible.all() or result.status == "converged"


def test_exponential_decrease_at_rate_lambda(paper) -> None:
    """With exact calibration and a small dt, every 2½-D feature error ∝ e^(−λt); θu
    exactly at the discrete rate (1 − λ dt) since Ω is parallel to u."""
    s = load_scenario("near-goal", {"dt": 0.01, "gain": 1.0})
    sim = Simulation(s)
    errors = []
    for _ in range(150):
        sim.step()
        errors.append(sim.steps[-1].law_error)
    E = np.array(errors)
    ratios = np.abs(E[1:, 3:]) / np.abs(E[:-1, 3:])
    assert np.allclose(ratios, 1 - s.gain * s.dt, atol=1e-9)
    t = np.arange(len(E)) * s.dt
    for i in range(3):  # x, y, r − 1: slope of log|e| is −λ
        slope = np.polyfit(t[20:], np.log(np.abs(E[20:, i])), 1)[0]
        assert slope == pytest.approx(-s.gain, rel=0.02)


def test_coarse_calibration_still_converges_and_first_estimate_is_close() -> None:
    result = run(load_scenario("paper-coarse-calibration"))
    assert result.status == "converged"
    first = result.first_estimate()
    err = np.abs(np.subtract(first["rotation_thetau_deg"], first["true_rotation_thetau_deg"]))
    assert err.max() < 4.0  # the paper reports about 2° for its coarse calibration
    cos = np.dot(first["translation_direction"], first["true_translation_direction"])
    assert np.degrees(np.arccos(min(1.0, cos))) < 6.0


def test_first_estimate_is_exact_with_exact_calibration(paper) -> None:
    first = run(paper).first_estimate()
    assert np.allclose(first["rotation_thetau_deg"], [28.1, -34.0, 96.1], atol=1e-9)
    assert np.allclose(
        first["translation_direction"], first["true_translation_direction"], atol=1e-9
    )


def test_runs_are_deterministic_for_a_seed(paper) -> None:
    noisy = paper.with_changes(noise_px=0.3, seed=7)
    a, b = run(noisy), run(noisy)
    assert a.status == b.status and a.iterations == b.iterations
    assert np.array_equal(a.steps[-1].points_px, b.steps[-1].points_px)
    c = run(paper.with_changes(noise_px=0.3, seed=8))
    assert not np.array_equal(a.steps[3].points_px, c.steps[3].points_px)


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_runs_with_every_law(name: str) -> None:
    for law in ("2.5d", "ibvs", "pbvs"):
        result = run(load_scenario(name, {"law": law}))
        assert result.status in {"converged", "features_left_image", "diverged", "max_iterations"}
    assert run(load_scenario(name)).status == "converged"  # 2½-D converges on every preset


def test_rotation_180_defeats_every_ibvs_variant() -> None:
    """The classic π-rotation about the optical axis (Chaumette 1998): with L(s*)⁺ the camera
    lunges forward and the marks leave the image; with the current L it retreats to
    infinity; the mean of the two is singular. 2½-D just turns."""
    desired = run(load_scenario("rotation-180", {"law": "ibvs", "ibvs_matrix": "desired"}))
    assert desired.status == "features_left_image"
    assert abs(desired.steps[-1].pose[2, 3]) < 0.2  # moved towards the board
    current = run(load_scenario("rotation-180", {"law": "ibvs", "ibvs_matrix": "current"}))
    assert current.status == "diverged"
    z = [abs(st.pose[2, 3]) for st in current.steps]
    assert all(b > a for a, b in itertools.pairwise(z))  # backing off all the way
    mean = run(load_scenario("rotation-180", {"law": "ibvs", "ibvs_matrix": "mean"}))
    assert mean.status == "singular"
    turn = run(load_scenario("rotation-180"))
    assert turn.status == "converged"
    # The camera's centre stays put but for the sampling's small tracking error (mm).
    start = turn.steps[0].pose[:3, 3]
    assert max(np.linalg.norm(st.pose[:3, 3] - start) for st in turn.steps) < 0.01


def test_200_random_starts_in_the_half_space() -> None:
    """The paper's claim: 2½-D converges from the whole half space in front of the board.

    It holds for the law: in an unbounded image every start converges. In the 640×480
    image some runs end with a mark crossing the border while the image turns; a wrong d̂*
    makes most of them, through the tracking error of the rotation's compensation (§4's
    last paragraph): with the exact d* about 98 % of these starts converge, with d̂* drawn
    in [0.5, 2] × d* about 72 %.
    """
    base = load_scenario("paper", {"max_iterations": 2000})
    rng = np.random.default_rng(1)
    bounded, unbounded = collections.Counter(), collections.Counter()
    for _ in range(200):
        oMc = random_visible_pose(rng, base)
        d_star = 0.2 * np.exp(rng.uniform(np.log(0.5), np.log(2.0)))  # 0.5× to 2× the truth
        s = base.with_changes(initial_pose=oMc, d_star_guess=d_star)
        result = run(s)
        bounded[result.status] += 1
        if result.status != "converged":
            assert result.status == "features_left_image"
            lost = ~result.steps[-1].visible
            assert lost.any()
            free = Simulation(s, field_of_view=False).run()
            unbounded[free.status] += 1
    print(
        f"2.5d from 200 random starts: {dict(bounded)}; the failures, unbounded: {dict(unbounded)}"
    )
    assert bounded["converged"] >= 130
    assert set(unbounded) <= {"converged"}


@pytest.mark.parametrize("noise_px", [0.1, 0.5])
def test_pixel_noise_near_the_goal_does_not_break_the_estimation(noise_px: float) -> None:
    """Near the goal the translation's share of H drowns in the noise; the decomposition then
    keeps the prior normal instead of failing, and the run settles at the noise level."""
    for seed in range(8):
        s = load_scenario("paper", {"noise_px": noise_px, "seed": seed, "stop_px": 4.5 * noise_px})
        result = run(s)
        assert result.status == "converged", (seed, result.message)
