"""Twist → joints pieces: damped pseudo-inverse, ViSP-style joint-limit avoidance, scaling."""

from __future__ import annotations

import numpy as np

from robots.motion import (
    DAMPING_MAX,
    SIGMA_DAMPING,
    damped_pinv,
    joint_limit_avoidance,
    velocity_scale,
)


def test_pinv_is_the_exact_pseudo_inverse_away_from_singularities():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(6, 7))
    inv = damped_pinv(J)
    assert inv.damping == 0.0
    assert np.allclose(inv.J_pinv, np.linalg.pinv(J), atol=1e-12)
    assert np.allclose(J @ inv.null_projector, 0.0, atol=1e-12)


def test_pinv_damps_a_near_singular_jacobian():
    """σ_min → 0: J⁺ stays bounded, by λ = λ_max √(1 − (σ/ε)²) (Nakamura's damping)."""
    rng = np.random.default_rng(1)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    s = np.array([1.0, 0.8, 0.5, 0.3, 0.1, 1e-5])
    J = U @ np.diag(s) @ V.T
    inv = damped_pinv(J)
    lam2 = (1 - (1e-5 / SIGMA_DAMPING) ** 2) * DAMPING_MAX**2
    expected = V @ np.diag(s / (s**2 + lam2)) @ U.T
    assert np.isclose(inv.sigma_min, 1e-5)
    assert np.allclose(inv.J_pinv, expected, atol=1e-10)
    assert np.abs(inv.J_pinv).max() < 1.0 / DAMPING_MAX


def test_avoidance_pushes_away_from_the_limit_inside_the_null_space():
    rng = np.random.default_rng(2)
    J = rng.normal(size=(6, 7))
    inv = damped_pinv(J)
    lower, upper = -np.ones(7), np.ones(7)
    q = np.zeros(7)
    q[2] = 0.95  # in the upper activation zone (above 1 − 0.1·2 = 0.8)
    q[5] = -0.9  # in the lower zone
    dq = inv.J_pinv @ rng.normal(size=6)
    P = inv.null_projector
    dq *= 0.5 * min(P[2, 2], P[5, 5]) / np.abs(dq).max()  # ViSP acts only when |dq_i| < P_ii
    q2 = joint_limit_avoidance(q, dq, lower, upper, np.arange(7), inv.null_projector)
    assert np.allclose(J @ q2, 0.0, atol=1e-10)  # the camera twist is untouched
    assert np.linalg.norm(q2) > 0.0
    # each active joint alone would be pushed away from its limit
    for i, sign in ((2, -1.0), (5, 1.0)):
        qi = np.zeros(7)
        qi[i] = q[i]
        q2i = joint_limit_avoidance(qi, dq, lower, upper, np.arange(7), inv.null_projector)
        assert np.sign(q2i[i]) == sign
        assert abs(q2i[i]) > abs(dq[i])  # more than cancels the primary motion


def test_avoidance_is_zero_in_the_safe_zone():
    J = np.random.default_rng(3).normal(size=(6, 7))
    inv = damped_pinv(J)
    q2 = joint_limit_avoidance(
        np.full(7, 0.1), np.ones(7), -np.ones(7), np.ones(7), np.arange(7), inv.null_projector
    )
    assert not np.any(q2)


def test_velocity_scale_keeps_direction_and_respects_every_limit():
    qdot = np.array([1.0, -4.0, 0.5])
    vmax = np.array([2.0, 2.0, 2.0])
    s = velocity_scale(qdot, vmax)
    assert s == 0.5
    assert np.all(np.abs(s * qdot) <= vmax + 1e-15)
    assert velocity_scale(np.array([0.1, 0.2, 0.3]), vmax) == 1.0
