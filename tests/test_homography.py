"""Homography estimators against the H built from the true (R, t, n*, d*), and the
degenerate inputs that must raise instead of returning garbage."""

from __future__ import annotations

import numpy as np
import pytest

from vs25.errors import DegenerateInput
from vs25.homography import ESTIMATORS, estimate_homography, homography_from_pose
from vs25.lie import inverse

from .conftest import random_visible_pose


def true_homography(scenario, oMc) -> np.ndarray:
    """H = R + t n*ᵀ/d* from the simulator's poses (R = cRc*, t = c t_c*)."""
    cMcd = inverse(oMc) @ scenario.desired_pose
    cdMo = inverse(scenario.desired_pose)
    n_star = cdMo[:3, 2]  # the board's z axis in C*: points away from the camera
    d_star = float(n_star @ cdMo[:3, 3])
    return homography_from_pose(cMcd[:3, :3], cMcd[:3, 3], n_star, d_star)


def normalised_points(scenario, oMc) -> np.ndarray:
    X = (scenario.target_points - oMc[:3, 3]) @ oMc[:3, :3]
    return X[:, :2] / X[:, 2:]


def same_up_to_scale(A: np.ndarray, B: np.ndarray) -> float:
    a = A / np.linalg.norm(A)
    b = B / np.linalg.norm(B)
    return min(np.abs(a - b).max(), np.abs(a + b).max())


# OpenCV's RANSAC refines with Levenberg–Marquardt, which stops near 1e-8.
TOLERANCE = {"linear": 1e-10, "dlt": 1e-10, "ransac": 1e-6}


@pytest.mark.parametrize("method", ESTIMATORS)
def test_estimators_recover_the_true_homography(paper, method: str) -> None:
    rng = np.random.default_rng(2)
    desired = normalised_points(paper, paper.desired_pose)
    for _ in range(20):
        oMc = random_visible_pose(rng, paper)
        current = normalised_points(paper, oMc)
        H = estimate_homography(current, desired, method)
        assert same_up_to_scale(H, true_homography(paper, oMc)) < TOLERANCE[method]


def test_linear_method_scales_h_so_that_alpha0_is_one(paper) -> None:
    desired = normalised_points(paper, paper.desired_pose)
    current = normalised_points(paper, paper.initial_pose)
    H = estimate_homography(current, desired, "linear")
    p0 = H @ np.array([*desired[0], 1.0])
    assert np.allclose(p0, [*current[0], 1.0], atol=1e-12)


def test_ransac_survives_an_outlier_that_breaks_the_linear_method(paper) -> None:
    desired = normalised_points(paper, paper.desired_pose)
    current = normalised_points(paper, paper.initial_pose)
    current[3] += [0.05, -0.04]  # one mark mismatched by about 50 px
    H_true = true_homography(paper, paper.initial_pose)
    assert same_up_to_scale(estimate_homography(current, desired, "ransac"), H_true) < 1e-6
    assert same_up_to_scale(estimate_homography(current, desired, "linear"), H_true) > 1e-3


SQUARE = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1], [0.05, 0.02]])


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (SQUARE[:3], "at least 4 points"),
        (np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.0, 0.1]]), "general position"),
        (np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.5, 0.5]]), "collinear"),
        (np.vstack([SQUARE[:4], SQUARE[1:2]]), "points 1 and 4 coincide"),
        (np.zeros((5, 2)), "all points coincide"),
        (np.vstack([SQUARE[:4], [[np.nan, 0.0]]]), "NaN"),
    ],
)
def test_degenerate_input_raises(points: np.ndarray, message: str) -> None:
    other = SQUARE[: len(points)] if len(points) <= len(SQUARE) else points
    for method in ESTIMATORS:
        with pytest.raises(DegenerateInput, match=message):
            estimate_homography(other if len(other) == len(points) else points, points, method)
