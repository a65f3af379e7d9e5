"""Partial pose from a homography: H = R + (t/d*) n*ᵀ → (R, t/d*, n*) (§4, after eq. 8).

OpenCV's `decomposeHomographyMat` (Malis & Vargas' analytical method) gives up to four
candidates; visibility leaves two, and the paper's rule (n* closest to the desired optical
axis) or, during a run, closeness to the previous normal picks one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vs25.errors import DegenerateInput

_EYE3 = np.eye(3)
_OPTICAL_AXIS = np.array([0.0, 0.0, 1.0])

# Below this spread of the normalised singular values (σ1 − σ3), H is a rotation to within
# measurement noise: t/d* is nought and n* is not observable (§ "near-pure rotation").
PURE_ROTATION_TOL = 1e-4


@dataclass(frozen=True)
class PartialPose:
    """One decomposition of H: R = cRc* (3, 3), t_over_d = c t_c* / d* (3,), n_star (3,)
    the unit plane normal in C*; `pure_rotation` marks an H indistinguishable from R."""

    R: np.ndarray
    t_over_d: np.ndarray
    n_star: np.ndarray
    pure_rotation: bool = False


def normalise_homography(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H scaled so that its middle singular value is 1 (then H = R + t n*ᵀ/d* exactly), and
    its singular values (3,). The sign is left as given; the decomposition fixes it."""
    s = cv2.SVDecomp(H, flags=cv2.SVD_NO_UV)[0].ravel()
    return H / s[1], s / s[1]


def decompose_homography(
    H: np.ndarray,
    desired_xy: np.ndarray,
    current_xy: np.ndarray,
    normal_prior: np.ndarray | None = None,
) -> list[PartialPose]:
    """Every physically valid (R, t/d*, n*) of H (3, 3).

    Valid: each desired point is in front of C* (n*ᵀ p* > 0) and each current point in front
    of C ((R n*)ᵀ p > 0); desired_xy and current_xy are (n, 2) normalised points. When H is
    a rotation to within PURE_ROTATION_TOL the normal cannot be seen: one candidate is
    returned, built on `normal_prior` (default: the desired optical axis).
    """
    Hn, sv = normalise_homography(H)
    ps = np.ones((len(desired_xy), 3))
    ps[:, :2] = desired_xy
    p = np.ones((len(current_xy), 3))
    p[:, :2] = current_xy
    # H is known up to sign: the right one maps p* in front to p in front (α_j > 0).
    if float(((ps @ Hn.T)[:, 2] * p[:, 2]).sum()) < 0.0:
        Hn = -Hn
    if sv[0] - sv[2] < PURE_ROTATION_TOL:
        prior = _OPTICAL_AXIS if normal_prior is None else normal_prior
        return [_with_known_normal(Hn, prior)]
    _, Rs, ts, ns = cv2.decomposeHomographyMat(Hn, _EYE3)
    if float(np.abs(ns[0]).sum()) < 0.5:
        # OpenCV's own pure-rotation branch (|HᵀH − I| < 1e-3) returns R = H, n = 0.
        prior = _OPTICAL_AXIS if normal_prior is None else normal_prior
        return [_with_known_normal(Hn, prior)]
    out = []
    for R, t, n in zip(Rs, ts, ns, strict=True):
        n = n.ravel()
        if float((ps @ n).min()) <= 0.0:
            continue
        if float((p @ (R @ n)).min()) <= 0.0:
            continue
        out.append(PartialPose(R=R, t_over_d=t.ravel(), n_star=n))
    if not out:
        raise DegenerateInput(
            "no decomposition of the homography keeps the target in front of both cameras."
        )
    return out


def _with_known_normal(Hn: np.ndarray, n_star: np.ndarray) -> PartialPose:
    """(R, t/d*) from H = R + t n*ᵀ with n* given: R agrees with H on the plane ⟂ n*."""
    a = np.cross(n_star, [1.0, 0.0, 0.0] if abs(n_star[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n_star, a)
    Ra, Rb = Hn @ a, Hn @ b
    # Closest rotation mapping (a, b, n*) to (Ha, Hb, Ha × Hb), by polar decomposition.
    M = np.column_stack([Ra, Rb, np.cross(Ra, Rb)]) @ np.column_stack([a, b, n_star]).T
    u, _, vt = np.linalg.svd(M)
    R = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    t = Hn @ n_star - R @ n_star
    return PartialPose(R=R, t_over_d=t, n_star=np.array(n_star, dtype=float), pure_rotation=True)


def select_solution(
    candidates: list[PartialPose], previous_normal: np.ndarray | None = None
) -> PartialPose:
    """The paper's choice: n* as co-linear as possible with the desired optical axis; once a
    run has chosen, the candidate whose n* is closest to the previous one (n* is constant)."""
    ref = _OPTICAL_AXIS if previous_normal is None else previous_normal
    best = max(candidates, key=lambda c: float(c.n_star @ ref))
    return best


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle in degrees between two vectors (3,)."""
    c = float(a @ b) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))
