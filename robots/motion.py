"""From a camera twist to joint velocities: damped pseudo-inverse, joint-limit avoidance, scaling.

Plain functions on arrays, so that each piece is tested (and benchmarked) on its own.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

# Damping switches on when the smallest singular value of the (6, nv) camera Jacobian falls
# below SIGMA_DAMPING; it grows smoothly to DAMPING_MAX (Nakamura / Maciejewski's scheme).
SIGMA_DAMPING = 0.02  # [m/rad and 1, mixed rows]
DAMPING_MAX = 0.02


class DampedInverse(NamedTuple):
    """A damped pseudo-inverse and what it says about the Jacobian."""

    J_pinv: np.ndarray  # (nv, 6)
    null_projector: np.ndarray  # (nv, nv) I − J⁺J (zero when nv = 6 and J has full rank)
    sigma_min: float  # smallest singular value of J
    damping: float  # λ actually used


def damped_pinv(
    J: np.ndarray, sigma_damping: float = SIGMA_DAMPING, damping_max: float = DAMPING_MAX
) -> DampedInverse:
    """J⁺ (nv, 6) = V diag(σ / (σ² + λ²)) Uᵀ, λ² = (1 − (σ_min/ε)²) λ_max² when σ_min < ε."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    sigma_min = float(s[-1]) if s.size >= 6 else 0.0
    lam2 = 0.0
    if sigma_min < sigma_damping:
        lam2 = (1.0 - (sigma_min / sigma_damping) ** 2) * damping_max**2
    if lam2 > 0.0:
        inv_s = s / (s * s + lam2)
    else:
        inv_s = np.where(s > 1e-12, 1.0 / np.maximum(s, 1e-300), 0.0)
    J_pinv = (Vt.T * inv_s) @ U.T
    null = np.eye(J.shape[1]) - J_pinv @ J
    return DampedInverse(J_pinv, null, sigma_min, math.sqrt(lam2))


def joint_limit_avoidance(
    q: np.ndarray,
    dq: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    idx_v: np.ndarray,
    P: np.ndarray,
    rho: float = 0.1,
    rho1: float = 0.3,
    lambda_tune: float = 0.7,
) -> np.ndarray:
    """Secondary joint velocity (nv,) pushing joints out of their limit zones, inside P's range.

    ViSP's vpServo::secondaryTaskJointLimitAvoidance (Marey & Chaumette 2010): a joint within
    ρ·range of a limit gets a push of up to (1 + λ_tune)·|dq_i| away from it, projected by P
    (I − J⁺J here) so that the camera twist is not disturbed; a sigmoid ramps it in.
    q, lower, upper: (k,) over the bounded joints, idx_v (k,) their columns in v;
    dq (nv,) the primary joint velocity; P (nv, nv).
    """
    span = upper - lower
    l0_min = lower + rho * span
    l0_max = upper - rho * span
    l1_min = l0_min - rho * rho1 * span
    l1_max = l0_max + rho * rho1 * span
    q2 = np.zeros(P.shape[0])
    for i, c in enumerate(idx_v):
        if l0_min[i] < q[i] < l0_max[i]:
            continue
        g = 1.0 if q[i] >= l0_max[i] else -1.0
        Pg = P[:, c] * g
        if abs(Pg[c]) < 1e-9:
            continue  # the redundancy cannot move this joint
        b = abs(dq[c]) / abs(Pg[c])
        if b >= 1.0:
            continue  # as ViSP: a large ratio leaves the joint alone
        if q[i] < l1_min[i] or q[i] > l1_max[i]:
            weight = 1.0
        elif q[i] >= l0_max[i]:
            weight = _sigmoid((q[i] - l0_max[i]) / (l1_max[i] - l0_max[i]))
        else:
            weight = _sigmoid((q[i] - l0_min[i]) / (l1_min[i] - l0_min[i]))
        q2 -= weight * (1.0 + lambda_tune) * b * Pg
    return q2


def _sigmoid(x: float) -> float:
    """0 at x = 0, 1 at x = 1, smooth in between (ViSP's ramp)."""
    return 1.0 / (1.0 + math.exp(-12.0 * x + 6.0))


def velocity_scale(qdot: np.ndarray, velocity_limit: np.ndarray) -> float:
    """The largest s in (0, 1] with |s · qdot_i| ≤ velocity_limit_i for every joint."""
    ratio = np.abs(qdot) / velocity_limit
    worst = float(ratio.max()) if ratio.size else 0.0
    return 1.0 if worst <= 1.0 else 1.0 / worst
