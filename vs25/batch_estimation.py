"""From N images to N partial poses at once: the paper's linear homography (§4), its
analytical decomposition (Malis & Vargas 2007, as cv2.decomposeHomographyMat computes it),
the visibility filter and the paper's choice of normal — the batched twin of
vs25/homography.py, decomposition.py and estimation.py, branch for branch.

Failures are reported per run in `failed` (N,) bool instead of raising DegenerateInput.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vs25.analytic_decomposition import decompose_inria
from vs25.batch_lie import log_so3
from vs25.decomposition import PURE_ROTATION_TOL

_RANK_TOL = 1e-7  # as decomposition._RANK_TOL: σ3/σ1 below this, H is singular


class BatchEstimate(NamedTuple):
    """What M images tell the 2½-D controller.

    R (M, 3, 3) = cRc*; t_over_d (M, 3) = c t_c* / d*; n_star (M, 3) the chosen normal in
    C*; n (M, 3) = R n* the normal in C (eq. 9); r (M,) = d/d* (eq. 11); thetau (M, 3) θu of
    c*Rc; failed (M,) where the image did not determine them (DegenerateInput single-run).
    """

    R: np.ndarray
    t_over_d: np.ndarray
    n_star: np.ndarray
    n: np.ndarray
    r: np.ndarray
    thetau: np.ndarray
    failed: np.ndarray


def homogeneous(xy: np.ndarray) -> np.ndarray:
    """(..., n, 2) normalised points → (..., n, 3) with a last coordinate of 1."""
    out = np.ones((*xy.shape[:-1], 3))
    out[..., :2] = xy
    return out


class PaperLinearSystems:
    """The paper's linear system (§4) for M runs: α_j p_j = H p*_j with α_0 = 1, 3n
    equations in the 9 entries of H and the n − 1 unknown α_j, in least squares.

    The single run solves it by QR (cv2.solve). Here the α_j are eliminated from the
    normal equations (a Schur complement: for fixed H the best α_j projects H p*_j on p_j),
    which leaves 9 × 9 systems Σ_j (P_j ⊗ p*_j p*_jᵀ) h = p_0 ⊗ p*_0, with P_j = I − p̂_j p̂_jᵀ
    for j ≥ 1 and P_0 = I. The same least-squares solution: within ~2e-13 of the QR's on
    H for the paper's board (the QR's own error is ~2e-14), at a third of the cost of a
    batched QR of the (3n, n + 8) system; tests/test_batch.py compares the twists.
    """

    def __init__(self, desired_xy: np.ndarray) -> None:
        ps = homogeneous(desired_xy)  # (N, n, 3)
        self._outer = ps[:, :, :, None] * ps[:, :, None, :]  # (N, n, 3, 3): p*_j p*_jᵀ
        self._p0 = ps[:, 0]

    def solve(self, idx: np.ndarray, current_xy: np.ndarray) -> np.ndarray:
        """H (M, 3, 3), scaled so that α_0 = 1, for runs idx (M,) seeing current_xy (M, n, 2)."""
        p = homogeneous(current_xy)  # (M, n, 3)
        P = np.eye(3) - p[:, :, :, None] * p[:, :, None, :] / (p * p).sum(axis=2)[:, :, None, None]
        P[:, 0] = np.eye(3)
        S = np.einsum("mjrs,mjcd->mrcsd", P, self._outer[idx]).reshape(-1, 9, 9)
        g = (p[:, 0, :, None] * self._p0[idx, None, :]).reshape(-1, 9, 1)
        return np.linalg.solve(S, g)[:, :, 0].reshape(-1, 3, 3)


def normalise(H: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H (M, 3, 3) scaled to σ2 = 1, its singular values (M, 3) on that scale, and (M,)
    `singular` where σ3 ≤ 1e-7 σ1 (a camera in the target plane)."""
    s = np.linalg.svd(H, compute_uv=False)
    singular = ~(s[:, 2] > _RANK_TOL * s[:, 0])
    scale = np.where(s[:, 1] > 0, s[:, 1], 1.0)
    return H / scale[:, None, None], s / scale[:, None], singular


def with_known_normal(Hn: np.ndarray, n_star: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (M, 3, 3), t/d* (M, 3)) from H = R + t n*ᵀ with n* (M, 3) given (the pure-rotation
    fallback of decomposition.with_known_normal): R agrees with H on the plane ⟂ n*."""
    ref = np.where((np.abs(n_star[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    a = np.cross(n_star, ref)
    a /= np.linalg.norm(a, axis=1)[:, None]
    b = np.cross(n_star, a)
    Ra = (Hn @ a[:, :, None])[:, :, 0]
    Rb = (Hn @ b[:, :, None])[:, :, 0]
    Mx = np.stack([Ra, Rb, np.cross(Ra, Rb)], axis=2) @ np.stack([a, b, n_star], axis=2).transpose(
        0, 2, 1
    )
    u, _, vt = np.linalg.svd(Mx)
    D = np.zeros((len(Hn), 3, 3))
    D[:, 0, 0] = 1.0
    D[:, 1, 1] = 1.0
    D[:, 2, 2] = np.linalg.det(u @ vt)
    R = u @ D @ vt
    t = (Hn @ n_star[:, :, None])[:, :, 0] - (R @ n_star[:, :, None])[:, :, 0]
    return R, t


def estimate(
    H: np.ndarray,
    desired_h: np.ndarray,
    current_xy: np.ndarray,
    previous_normal: np.ndarray,
) -> BatchEstimate:
    """The partial poses of M homographies H (M, 3, 3) (any scale), as
    PartialPoseEstimator.estimate: normalise, fix the sign (α_j > 0), decompose, keep the
    candidates that put the target in front of both cameras, pick n* closest to
    previous_normal (M, 3) (the optical axis at the first image); near-pure rotations fall
    back on previous_normal. desired_h (M, n, 3) and current_xy (M, n, 2)."""
    M = len(H)
    Hn, sv, failed = normalise(H)
    flip = (Hn[:, 2, :] * desired_h.sum(axis=1)).sum(axis=1) < 0.0
    Hn[flip] *= -1.0
    Rs, ts, ns, cv_rotation = decompose_inria(Hn)
    pure = cv_rotation | ((sv[:, 0] - sv[:, 2]) < PURE_ROTATION_TOL)
    current_h = homogeneous(current_xy)
    # Visibility (n*ᵀ p* > 0 in C*, (R n*)ᵀ p > 0 in C) for each of the 4 candidates.
    front_desired = (desired_h @ ns.transpose(0, 2, 1)).min(axis=1) > 0.0  # (M, 4)
    n_current = (Rs @ ns[:, :, :, None])[:, :, :, 0]  # (M, 4, 3)
    front_current = (current_h @ n_current.transpose(0, 2, 1)).min(axis=1) > 0.0
    keep = front_desired & front_current
    failed |= ~pure & ~keep.any(axis=1)
    score = np.where(keep, (ns * previous_normal[:, None, :]).sum(axis=2), -np.inf)
    k = np.argmax(score, axis=1)
    rows = np.arange(M)
    R = Rs[rows, k].copy()
    t_over_d = ts[rows, k].copy()
    n_star = ns[rows, k].copy()
    if pure.any():
        Rp, tp = with_known_normal(Hn[pure], previous_normal[pure])
        R[pure], t_over_d[pure], n_star[pure] = Rp, tp, previous_normal[pure]
    n = (R @ n_star[:, :, None])[:, :, 0]
    r = 1.0 + (n * t_over_d).sum(axis=1)
    return BatchEstimate(
        R=R,
        t_over_d=t_over_d,
        n_star=n_star,
        n=n,
        r=r,
        thetau=log_so3(R.transpose(0, 2, 1)),
        failed=failed,
    )
