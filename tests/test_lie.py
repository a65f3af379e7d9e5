"""Rotations: θu ↔ R round trips (also near 0 and π), the θu Jacobian against finite
differences, the SE(3) exponential against a fine integration."""

from __future__ import annotations

import numpy as np
import pytest

from vs25.errors import InputError
from vs25.lie import check_pose, exp_se3, exp_so3, log_so3, skew, thetau_jacobian


@pytest.mark.parametrize("theta", [0.0, 1e-10, 1e-5, 0.3, 2.0, np.pi - 1e-3, np.pi - 1e-7, np.pi])
def test_log_inverts_exp(theta: float) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        R = exp_so3(theta * u)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        w = log_so3(R)
        assert np.allclose(exp_so3(w), R, atol=1e-9)
        assert np.linalg.norm(w) == pytest.approx(theta, abs=1e-9)


def test_exp_so3_matches_opencv_rodrigues() -> None:
    import cv2

    w = np.array([0.3, -1.1, 0.7])
    assert np.allclose(exp_so3(w), cv2.Rodrigues(w)[0], atol=1e-12)


def test_thetau_jacobian_matches_finite_differences() -> None:
    """d(θu of c*Rc)/dt = L_ω Ω when c*Rc ← c*Rc exp([Ω]× dt) (Ω in the moving frame)."""
    rng = np.random.default_rng(1)
    for _ in range(10):
        w = rng.normal(size=3)
        w *= rng.uniform(0.1, 3.0) / np.linalg.norm(w)
        R = exp_so3(w)
        L = thetau_jacobian(w)
        eps = 1e-6
        for i in range(3):
            d = np.zeros(3)
            d[i] = eps
            fd = (log_so3(R @ exp_so3(d)) - log_so3(R @ exp_so3(-d))) / (2 * eps)
            assert np.allclose(fd, L[:, i], atol=1e-6)
        assert np.allclose(L @ w, w, atol=1e-12)  # why Ω = −λθu gives exponential θu


def test_exp_se3_is_the_integral_of_a_constant_body_twist() -> None:
    twist = np.array([0.1, -0.2, 0.05, 0.4, -0.3, 0.9])
    M = np.eye(4)
    steps = 20000
    for _ in range(steps):  # first-order integration of Ṁ = M [twist]^
        xi = np.zeros((4, 4))
        xi[:3, :3] = skew(twist[3:])
        xi[:3, 3] = twist[:3]
        M = M + M @ xi / steps
    assert np.allclose(exp_se3(twist), M, atol=1e-4)


def test_check_pose_rejects_a_non_rigid_matrix() -> None:
    M = np.eye(4)
    M[0, 0] = 1.1
    with pytest.raises(InputError, match="orthonormal"):
        check_pose(M, "initial_pose")
    with pytest.raises(InputError, match="NaN"):
        check_pose(np.full((4, 4), np.nan), "initial_pose")
