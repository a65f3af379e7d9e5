"""Rotations and rigid motions: θu (axis-angle), SO(3)/SE(3) exponentials, pose inverse.

Poses are 4x4 homogeneous matrices `aMb` (frame b expressed in frame a); twists are
(6,) vectors (v, ω), linear then angular, in the moving frame.
"""

from __future__ import annotations

import math

import numpy as np

from vs25.errors import InputError

_ORTHO_TOL = 1e-6


def skew(w: np.ndarray) -> np.ndarray:
    """The (3, 3) matrix [w]× such that [w]× a = w × a."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_so3(thetau: np.ndarray) -> np.ndarray:
    """Rotation matrix of the axis-angle vector θu (3,), by Rodrigues' formula."""
    wx, wy, wz = (float(c) for c in thetau)
    theta = math.sqrt(wx * wx + wy * wy + wz * wz)
    if theta < 1e-12:
        return np.eye(3) + skew(np.array([wx, wy, wz]))
    k = skew(np.array([wx, wy, wz]) / theta)
    return np.eye(3) + math.sin(theta) * k + (1.0 - math.cos(theta)) * (k @ k)


def log_so3(R: np.ndarray) -> np.ndarray:
    """θu (3,) of the rotation matrix R, θ in [0, π]; exact near 0 and near π."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    c = min(1.0, max(-1.0, (r00 + r11 + r22 - 1.0) * 0.5))
    sx, sy, sz = (r21 - r12) * 0.5, (r02 - r20) * 0.5, (r10 - r01) * 0.5
    s = math.sqrt(sx * sx + sy * sy + sz * sz)
    theta = math.atan2(s, c)
    if theta < 1e-8:
        return np.array([sx, sy, sz])  # first order: R ≈ I + [θu]×
    if theta < math.pi - 1e-4:
        k = theta / s
        return np.array([sx * k, sy * k, sz * k])
    # Near π the antisymmetric part vanishes: read the axis off the symmetric part
    # R + Rᵀ = 2 I cos θ + 2 (1 − cos θ) u uᵀ, then fix its sign with the antisymmetric one.
    B = (R + R.T) * 0.5 - c * np.eye(3)
    i = int(np.argmax(np.diag(B)))
    u = B[:, i] / math.sqrt(max(B[i, i], 1e-300))
    u /= np.linalg.norm(u)
    if float(u @ np.array([sx, sy, sz])) < 0.0:
        u = -u
    return u * theta


def thetau_jacobian(thetau: np.ndarray) -> np.ndarray:
    """L_ω (3, 3) with d(θu)/dt = L_ω Ω, for θu of c*Rc and Ω the camera's rate in C.

    L_ω = I + θ/2 [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×², the inverse right Jacobian of
    SO(3) (Malis et al. 1999 print it with −θ/2 for θu of cRc*). L_ω u = u, which is why
    the law Ω = −λ θu decreases θu exactly exponentially.
    """
    theta = float(np.linalg.norm(thetau))
    if theta < 1e-9:
        return np.eye(3) + 0.5 * skew(thetau)
    u = thetau / theta
    k = skew(u)
    sinc = math.sin(theta) / theta
    sinc_half = math.sin(theta / 2) / (theta / 2)
    return np.eye(3) + 0.5 * theta * k + (1.0 - sinc / sinc_half**2) * (k @ k)


def exp_se3(twist: np.ndarray) -> np.ndarray:
    """The 4x4 motion exp([v, ω]^) of a constant body twist (6,) held for unit time."""
    v = np.asarray(twist[:3], dtype=float)
    w = np.asarray(twist[3:], dtype=float)
    theta = float(np.linalg.norm(w))
    M = np.eye(4)
    R = exp_so3(w)
    k = skew(w)
    if theta < 1e-9:
        V = np.eye(3) + 0.5 * k
    else:
        V = (
            np.eye(3)
            + (1.0 - math.cos(theta)) / theta**2 * k
            + (theta - math.sin(theta)) / theta**3 * (k @ k)
        )
    M[:3, :3] = R
    M[:3, 3] = V @ v
    return M


def inverse(aMb: np.ndarray) -> np.ndarray:
    """bMa (4, 4), the inverse of a rigid motion."""
    R = aMb[:3, :3]
    M = np.eye(4)
    M[:3, :3] = R.T
    M[:3, 3] = -R.T @ aMb[:3, 3]
    return M


def make_pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4x4 pose from a (3, 3) rotation and a (3,) translation."""
    M = np.eye(4)
    M[:3, :3] = rotation
    M[:3, 3] = translation
    return M


def check_pose(M: np.ndarray, name: str) -> np.ndarray:
    """M as a float (4, 4) rigid motion, or InputError naming `name` and what is wrong."""
    try:
        M = np.asarray(M, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a 4x4 matrix of numbers.") from None
    if M.shape != (4, 4):
        raise InputError(f"{name} must be a 4x4 matrix, got shape {M.shape}.")
    if not np.all(np.isfinite(M)):
        raise InputError(f"{name} contains NaN or infinite values.")
    if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise InputError(f"{name} must have [0, 0, 0, 1] as its last row.")
    R = M[:3, :3]
    err = float(np.abs(R.T @ R - np.eye(3)).max())
    if err > _ORTHO_TOL or np.linalg.det(R) < 0:
        raise InputError(
            f"{name} has a rotation part that is not orthonormal with determinant +1 "
            f"(|RᵀR − I| = {err:.2g}, det = {np.linalg.det(R):.3f})."
        )
    return M
