"""The estimator's inside in the lab, server-side: decomposition ghosts, the forced
solution, the pure-rotation warning, the live numbers and the rendered image pane."""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.decomposition_view import chosen_index, ghosts
from app.image_pane import BACKGROUND
from app.numbers_panel import numbers_markdown
from app.session import Session
from vs25.diagnostics import panel
from vs25.lie import inverse
from vs25.simulation import Simulation


def _centre_cd(s) -> np.ndarray:
    """The board's centre in C* (perfect calibration: the true point)."""
    c = np.array([*s.target_points[:, :2].mean(axis=0), 0.0, 1.0])
    return (inverse(s.desired_pose) @ c)[:3]


def test_the_chosen_ghost_is_the_true_camera_and_board(paper):
    sim = Simulation(paper)
    step = sim.step()
    centre = _centre_cd(paper)
    items = ghosts(step.estimate, paper.desired_pose, centre)
    assert len(items) == 2 and sum(g.chosen for g in items) == 1
    chosen = items[chosen_index(step.estimate)]
    assert np.allclose(chosen.oMc, step.pose, atol=1e-6)  # ideal points, true calibration
    # its plane is the board's: z = 0 in O, through the board's centre
    assert np.allclose(chosen.plane_oMp[:3, 2], [0.0, 0.0, 1.0], atol=1e-6)
    assert abs(chosen.plane_oMp[2, 3]) < 1e-9
    other = next(g for g in items if not g.chosen)
    # the other solution: a plane tilted about the same centre, a camera elsewhere
    assert np.allclose(other.plane_oMp[:3, 3], chosen.plane_oMp[:3, 3], atol=1e-9)
    assert np.degrees(np.arccos(other.n_star @ chosen.n_star)) > 30.0
    assert np.linalg.norm(other.oMc[:3, 3] - step.pose[:3, 3]) > 0.05


def test_numbers_text_shows_r_equal_to_det_h(paper):
    sim = Simulation(paper)
    for _ in range(5):
        step = sim.step()
    text = numbers_markdown(panel(sim), step.estimate, step.k)
    r = re.search(r"r = d/d\* = \*\*([-+0-9.]+)\*\*", text).group(1)
    det = re.search(r"det H = \*\*([-+0-9.]+)\*\*", text).group(1)
    assert r == det and float(r) == pytest.approx(step.estimate.r, abs=1e-4)
    assert "stable**</span>: all real parts > 0" in text and "cond(M_v)" in text
    assert "H (scaled to σ₂ = 1)" in text and "γ = " in text and "θu = " in text


@pytest.fixture()
def lab(lab):
    """The shared lab, once it has drawn its first frame."""
    assert lab.wait_for(lambda s: s.frames > 0 and s.status.word == "ready")
    return lab


def _step(session: Session, k: int) -> None:
    session.command("step")
    assert session.wait_for(lambda s: s.status.iteration == k), session.status


def _chosen_normal(session: Session) -> np.ndarray:
    return session.sim.steps[-1].estimate.pose.n_star


def test_forcing_the_other_solution_changes_the_chosen_normal(lab):
    _step(lab, 1)
    assert np.allclose(_chosen_normal(lab), [0.0, 0.0, 1.0], atol=1e-6)
    assert lab.wait_for(
        lambda s: s.ghosts.shown == 2 and "using **A**" in s.controls.decomposition.content
    )
    lab.controls.force_other.value = True
    assert lab.wait_for(lambda s: s.sim.estimator.forced_index == 1)
    _step(lab, 2)
    n = _chosen_normal(lab)
    assert np.degrees(np.arccos(n[2])) > 30.0, n  # the tilted normal of solution B
    assert lab.wait_for(lambda s: "forced" in s.controls.decomposition.content)
    lab.controls.gain.value = 2.0  # a restart keeps the choice
    assert lab.wait_for(lambda s: s.scenario.gain == 2.0 and s.sim.estimator.forced_index == 1)
    lab.controls.force_other.value = False
    assert lab.wait_for(lambda s: s.sim.estimator.forced_index is None)
    lab.controls.show_decomposition.value = False
    _step(lab, 1)
    assert lab.wait_for(
        lambda s: s.ghosts.shown == 0 and not any(c.visible for c in s.ghosts.cameras)
    )


def test_a_pure_rotation_warns_that_the_normal_is_undetermined(lab):
    for h, v in zip(lab.controls.translation_cm, (0.0, 0.0, 0.0), strict=True):
        h.value = v
    for h, v in zip(lab.controls.rotation_deg, (0.0, 0.0, 30.0), strict=True):
        h.value = v
    assert lab.wait_for(
        lambda s: s.status.word == "ready" and abs(s.settings.thetau_deg[2] - 30) < 1e-9
    )
    _step(lab, 1)
    assert lab.wait_for(lambda s: "pure rotation" in s.numbers.text, 5), lab.numbers.text
    assert lab.wait_for(lambda s: "pure rotation" in s.controls.decomposition.content, 5)


def test_the_numbers_panel_follows_the_run_at_a_modest_rate(lab):
    assert "No image processed yet" in lab.numbers.text
    lab.controls.speed.value = 20.0
    lab.command("run")
    assert lab.wait_for(lambda s: s.status.word == "converged", 30), lab.status
    assert lab.wait_for(lambda s: s.numbers.text.startswith("**Image 65**"), 5), lab.numbers.text
    r = re.search(r"r = d/d\* = \*\*([-+0-9.]+)\*\*", lab.numbers.text).group(1)
    det = re.search(r"det H = \*\*([-+0-9.]+)\*\*", lab.numbers.text).group(1)
    assert r == det
    assert "pure rotation" in lab.numbers.text  # at the goal H ≈ I


def test_image_measurement_shows_the_rendered_image_with_outliers(lab):
    c = lab.controls

    def corner() -> np.ndarray:  # the table, bottom right, at the start
        return c.image.image[400:470, 560:630].astype(float)

    assert c.blur_px.disabled and c.intensity_noise.disabled  # ideal measurement
    assert corner().std(axis=(0, 1)).max() < 1.0  # the drawn (ideal) view is flat
    c.measurement.value = "image"
    c.intensity_noise.value = 20.0
    c.outlier_marks.value = 1
    c.estimator.value = "ransac"
    assert lab.wait_for(
        lambda s: (
            s.scenario.measurement == "image"
            and s.scenario.outlier_fraction == pytest.approx(1 / 7)
            and s.scenario.estimator == "ransac"
            and s.status.word == "ready"
        )
    ), lab.status
    assert not c.blur_px.disabled and not c.intensity_noise.disabled
    # intensity noise: the rendered image is not (the pane is pushed after the rebuild)
    assert lab.wait_for(lambda s: corner().std(axis=(0, 1)).min() > 10.0)
    corner = corner()
    assert np.abs(corner.mean(axis=(0, 1)) - BACKGROUND).max() < 6.0
    assert np.abs(corner[..., 0] - corner[..., 2]).max() < 1e-9  # grey: R = G = B
    lab.controls.speed.value = 20.0
    lab.command("run")
    assert lab.wait_for(lambda s: s.status.word == "converged", 30), lab.status  # RANSAC survives
    assert lab.sim.last_image is not None and lab.sim.steps[-1].outliers.sum() == 1
