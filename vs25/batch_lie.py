"""Rotations and rigid motions for N runs at once: the batched twins of vs25/lie.py.

Each function follows its single-run counterpart operation by operation (same branches,
same thresholds), so that a batch of runs reproduces N single runs to rounding.
"""

from __future__ import annotations

import numpy as np


def skew(w: np.ndarray) -> np.ndarray:
    """[w]× (N, 3, 3) of w (N, 3)."""
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def exp_so3(thetau: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) of the axis-angle vectors θu (N, 3) (Rodrigues' formula)."""
    wx, wy, wz = thetau[:, 0], thetau[:, 1], thetau[:, 2]
    theta = np.sqrt(wx * wx + wy * wy + wz * wz)
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    k = skew(thetau / safe[:, None])
    R = (
        np.eye(3)
        + np.sin(theta)[:, None, None] * k
        + (1.0 - np.cos(theta))[:, None, None] * (k @ k)
    )
    if small.any():
        R[small] = np.eye(3) + skew(thetau[small])
    return R


def log_so3(R: np.ndarray) -> np.ndarray:
    """θu (N, 3) of rotations R (N, 3, 3), θ in [0, π]; the branches of lie.log_so3."""
    c = np.clip((R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0) * 0.5, -1.0, 1.0)
    sxyz = np.stack(
        [
            (R[:, 2, 1] - R[:, 1, 2]) * 0.5,
            (R[:, 0, 2] - R[:, 2, 0]) * 0.5,
            (R[:, 1, 0] - R[:, 0, 1]) * 0.5,
        ],
        axis=1,
    )
    s = np.sqrt((sxyz * sxyz).sum(axis=1))
    theta = np.arctan2(s, c)
    out = sxyz.copy()  # first order below 1e-8: R ≈ I + [θu]×
    mid = (theta >= 1e-8) & (theta < np.pi - 1e-4)
    out[mid] = sxyz[mid] * (theta[mid] / s[mid])[:, None]
    near_pi = theta >= np.pi - 1e-4
    if near_pi.any():
        # The antisymmetric part vanishes near π: the axis from the symmetric part.
        Rp = R[near_pi]
        B = (Rp + Rp.transpose(0, 2, 1)) * 0.5 - c[near_pi, None, None] * np.eye(3)
        diag = np.diagonal(B, axis1=1, axis2=2)
        i = np.argmax(diag, axis=1)
        rows = np.arange(len(i))
        u = B[rows, :, i] / np.sqrt(np.maximum(diag[rows, i], 1e-300))[:, None]
        u /= np.linalg.norm(u, axis=1)[:, None]
        flip = (u * sxyz[near_pi]).sum(axis=1) < 0.0
        u[flip] = -u[flip]
        out[near_pi] = u * theta[near_pi, None]
    return out


def exp_se3(twist: np.ndarray) -> np.ndarray:
    """The motions (N, 4, 4) exp([v, ω]^) of constant body twists (N, 6) held for unit time."""
    v, w = twist[:, :3], twist[:, 3:]
    theta = np.linalg.norm(w, axis=1)
    k = skew(w)
    small = theta < 1e-9
    t = np.where(small, 1.0, theta)
    a = ((1.0 - np.cos(theta)) / t**2)[:, None, None]
    b = ((theta - np.sin(theta)) / t**3)[:, None, None]
    V = np.eye(3) + a * k + b * (k @ k)
    if small.any():
        V[small] = np.eye(3) + 0.5 * k[small]
    M = np.zeros((len(twist), 4, 4))
    M[:, :3, :3] = exp_so3(w)
    M[:, :3, 3] = (V @ v[:, :, None])[:, :, 0]
    M[:, 3, 3] = 1.0
    return M


def inverse(aMb: np.ndarray) -> np.ndarray:
    """bMa (N, 4, 4), the inverses of rigid motions aMb (N, 4, 4)."""
    Rt = aMb[:, :3, :3].transpose(0, 2, 1)
    M = np.zeros_like(aMb)
    M[:, :3, :3] = Rt
    M[:, :3, 3] = -(Rt @ aMb[:, :3, 3, None])[:, :, 0]
    M[:, 3, 3] = 1.0
    return M


def check_poses(M: np.ndarray, name: str, tol: float = 1e-6) -> np.ndarray:
    """M as float (N, 4, 4) rigid motions, or ValueError naming the first bad one."""
    from vs25.errors import InputError

    try:
        M = np.asarray(M, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an (N, 4, 4) array of numbers.") from None
    if M.ndim != 3 or M.shape[1:] != (4, 4):
        raise InputError(f"{name} must be an (N, 4, 4) array, got shape {M.shape}.")
    bad = ~np.isfinite(M).all(axis=(1, 2))
    bad |= np.abs(M[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) > 1e-9
    R = M[:, :3, :3]
    bad |= np.abs(R.transpose(0, 2, 1) @ R - np.eye(3)).max(axis=(1, 2)) > tol
    bad |= np.linalg.det(R) < 0
    if bad.any():
        raise InputError(
            f"{name}[{int(np.flatnonzero(bad)[0])}] is not a rigid motion "
            "(finite, orthonormal rotation with det +1, last row [0, 0, 0, 1])."
        )
    return M
