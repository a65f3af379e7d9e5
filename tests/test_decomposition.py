"""Decomposition against the true pose (one candidate equals it) and OpenCV; the paper's
selection; the near-pure-rotation case without a jump."""

from __future__ import annotations

import cv2
import numpy as np

from vs25.decomposition import decompose_homography, select_solution
from vs25.estimation import PartialPoseEstimator
from vs25.homography import homography_from_pose
from vs25.lie import exp_so3, inverse, log_so3, make_pose

from .conftest import random_visible_pose
from .test_homography import normalised_points


def truth(scenario, oMc):
    cMcd = inverse(oMc) @ scenario.desired_pose
    cdMo = inverse(scenario.desired_pose)
    n_star = cdMo[:3, 2]
    d_star = float(n_star @ cdMo[:3, 3])
    return cMcd[:3, :3], cMcd[:3, 3] / d_star, n_star


def test_one_candidate_is_the_true_pose_and_all_come_from_opencv(paper) -> None:
    rng = np.random.default_rng(5)
    desired = normalised_points(paper, paper.desired_pose)
    for _ in range(30):
        oMc = random_visible_pose(rng, paper)
        R, t, n = truth(paper, oMc)
        H = 3.7 * homography_from_pose(R, t, n, 1.0)  # any scale
        current = normalised_points(paper, oMc)
        cands = decompose_homography(H, desired, current)
        assert 1 <= len(cands) <= 2
        errs = [
            max(np.abs(c.R - R).max(), np.abs(c.t_over_d - t).max(), np.abs(c.n_star - n).max())
            for c in cands
        ]
        assert min(errs) < 1e-9
        _, Rs, _ts, ns = cv2.decomposeHomographyMat(H / np.linalg.svd(H)[1][1], np.eye(3))
        for c in cands:  # each is one of OpenCV's four, and rebuilds H
            assert any(
                np.allclose(c.R, Ro) and np.allclose(c.n_star, no.ravel())
                for Ro, no in zip(Rs, ns, strict=True)
            )
            Hn = c.R + np.outer(c.t_over_d, c.n_star)
            assert np.allclose(Hn / np.linalg.norm(Hn), H / np.linalg.norm(H), atol=1e-9)


def test_paper_rule_picks_the_true_solution_from_the_first_image(paper) -> None:
    desired = normalised_points(paper, paper.desired_pose)
    current = normalised_points(paper, paper.initial_pose)
    R, t, n = truth(paper, paper.initial_pose)
    cands = decompose_homography(homography_from_pose(R, t, n, 1.0), desired, current)
    assert len(cands) == 2
    chosen = select_solution(cands)
    assert np.allclose(chosen.R, R, atol=1e-9)
    assert np.allclose(chosen.n_star, n, atol=1e-9)


def test_choice_stays_with_the_previous_normal(paper) -> None:
    desired = normalised_points(paper, paper.desired_pose)
    current = normalised_points(paper, paper.initial_pose)
    R, t, n = truth(paper, paper.initial_pose)
    cands = decompose_homography(homography_from_pose(R, t, n, 1.0), desired, current)
    wrong = min(cands, key=lambda c: c.n_star[2])
    assert select_solution(cands, previous_normal=wrong.n_star) is wrong


def test_near_pure_rotation_has_no_jump(paper) -> None:
    """As the translation shrinks to 0 the estimated rotation tends smoothly to the truth."""
    desired = normalised_points(paper, paper.desired_pose)
    est = PartialPoseEstimator(desired)
    rot = exp_so3(np.radians([5.0, -3.0, 20.0]))
    previous = None
    for scale in np.geomspace(1e-2, 1e-9, 40):
        cdMc = make_pose(rot, scale * np.array([0.3, -0.2, 1.0]))
        oMc = paper.desired_pose @ cdMc
        e = est.estimate(normalised_points(paper, oMc))
        err = np.linalg.norm(log_so3(e.pose.R @ cdMc[:3, :3]))
        assert err < 10 * scale  # the rotation error vanishes with t
        if previous is not None:
            assert np.linalg.norm(e.thetau - previous) < 1e-2 * 3  # no jump between images
        previous = e.thetau
        assert e.r > 0
    assert e.pose.pure_rotation


def test_translation_along_the_normal_where_opencv_returns_nan(paper) -> None:
    """Turning about the optical axis while backing off (t ∥ n*): rounding makes a minor of
    HᵀH − I slightly negative and OpenCV's normals NaN; the clamped analytical method
    still gives the true pose, and the run converges."""
    from vs25.sampling import optical_axis_poses
    from vs25.simulation import run

    oMc = optical_axis_poses(paper, np.array([160.0]), np.array([0.40])).reshape(4, 4)
    R, t, n = truth(paper, oMc)
    H = homography_from_pose(R, t, n, 1.0)
    Hn = H / np.linalg.svd(H)[1][1]
    _, _, _, ns = cv2.decomposeHomographyMat(Hn, np.eye(3))
    assert not np.isfinite(np.hstack(ns)).all()  # the case this test is about
    desired = normalised_points(paper, paper.desired_pose)
    cands = decompose_homography(H, desired, normalised_points(paper, oMc))
    assert min(np.abs(c.R - R).max() + np.abs(c.n_star - n).max() for c in cands) < 1e-6
    assert run(paper.with_changes(initial_pose=oMc)).status == "converged"
