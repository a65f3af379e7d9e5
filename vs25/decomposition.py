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

from vs25.analytic_decomposition import decompose_inria
from vs25.errors import DegenerateInput

_EYE3 = np.eye(3)
_OPTICAL_AXIS = np.array([0.0, 0.0, 1.0])

# Below this spread of the normalised singular values (σ1 − σ3), H is a rotation to within
# rounding: t/d* is nought and n* is not observable. OpenCV has its own, wider test.
PURE_ROTATION_TOL = 1e-4
# σ3/σ1 below this: H maps the plane onto a line (the current points are collinear).
_RANK_TOL = 1e-7


@dataclass(frozen=True)
class PartialPose:
    """One decomposition of H: R = cRc* (3, 3), t_over_d = c t_c* / d* (3,), n_star (3,)
    the unit plane normal in C*; `pure_rotation` marks an H that does not show the normal
    (a rotation to within rounding, or a translation lost in the image noise): its n_star
    is then the prior it was given, not a measurement."""

    R: np.ndarray
    t_over_d: np.ndarray
    n_star: np.ndarray
    pure_rotation: bool = False


def normalise_homography(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H scaled so that its middle singular value is 1 (then H = R + t n*ᵀ/d* exactly, up to
    sign), and its singular values (3,) on that scale. Rank-deficient H: DegenerateInput."""
    # Plain floats: three numpy scalars would cost more than the SVD itself.
    s0, s1, s2 = cv2.SVDecomp(H, flags=cv2.SVD_NO_UV)[0].ravel().tolist()
    if not s2 > _RANK_TOL * s0:
        raise DegenerateInput(
            "the homography is singular: the points are collinear in one of the images "
            "(a camera lies in the target plane)."
        )
    return H / s1, np.array([s0 / s1, s1 / s1, s2 / s1])


def homogeneous(points_xy: np.ndarray) -> np.ndarray:
    """(n, 2) normalised points → (n, 3) rows (x, y, 1)."""
    out = np.ones((len(points_xy), 3))
    out[:, :2] = points_xy
    return out


def decompose_homography(
    H: np.ndarray,
    desired_xy: np.ndarray,
    current_xy: np.ndarray,
    normal_prior: np.ndarray | None = None,
) -> list[PartialPose]:
    """Every physically valid (R, t/d*, n*) of H (3, 3), any scale.

    Valid: each desired point is in front of C* (n*ᵀ p* > 0) and each current point in front
    of C ((R n*)ᵀ p > 0); desired_xy and current_xy are (n, 2) normalised points. When H is
    a rotation to within rounding the normal cannot be seen: one candidate is returned,
    built on `normal_prior` (default: the desired optical axis), so nothing jumps.
    """
    Hn, sv = normalise_homography(H)
    return decompose_normalised(
        Hn, sv, homogeneous(desired_xy), homogeneous(current_xy), normal_prior
    )


def decompose_normalised(
    Hn: np.ndarray,
    singular_values: np.ndarray,
    desired_h: np.ndarray,
    current_h: np.ndarray,
    normal_prior: np.ndarray | None = None,
) -> list[PartialPose]:
    """decompose_homography for Hn and its singular_values (3,) from normalise_homography,
    and homogeneous points (n, 3)."""
    return decompose_with_desired_sum(
        Hn,
        float(singular_values[0] - singular_values[2]),
        desired_h.sum(axis=0).tolist(),
        desired_h,
        current_h,
        normal_prior,
    )


def decompose_with_desired_sum(
    Hn: np.ndarray,
    spread: float,
    desired_sum: list[float],
    desired_h: np.ndarray,
    current_h: np.ndarray,
    normal_prior: np.ndarray | None = None,
) -> list[PartialPose]:
    """decompose_normalised given spread = σ1 − σ3 of Hn and desired_sum = Σ p*_j (3,)
    (x, y, z), which an estimator with a fixed desired image computes once."""
    # H is known up to sign: the right one maps p* in front to p in front (α_j > 0).
    # Σ_j (H p*_j)_z = H[2] · Σ_j p*_j, in plain floats (only its sign is used).
    h0, h1, h2 = Hn[2].tolist()
    if h0 * desired_sum[0] + h1 * desired_sum[1] + h2 * desired_sum[2] < 0.0:
        Hn = -Hn
    _, Rs, ts, ns = cv2.decomposeHomographyMat(Hn, _EYE3)
    if spread < PURE_ROTATION_TOL or _is_zero(ns[0]):
        # OpenCV's own pure-rotation branch (|HᵀH − I| < 1e-3) returns R = H and n = 0.
        prior = _OPTICAL_AXIS if normal_prior is None else normal_prior
        return [with_known_normal(Hn, prior)]
    N = np.concatenate(ns, axis=1)  # (3, k): one normal a column
    if not np.isfinite(N).all():
        # OpenCV took the square root of a minor that rounding made slightly negative
        # (t ∥ n*, e.g. turning about the optical axis while backing off): the same
        # analytical method with the minors clamped at 0, as the batch runs use.
        R4, t4, n4, _ = decompose_inria(Hn[None])
        Rs = tuple(R4[0])
        ts = tuple(t4[0][:, :, None])
        ns = tuple(n4[0][:, :, None])
        N = n4[0].T.copy()
    keep = visible_candidates(Rs, ns, N, desired_h, current_h)
    if len(keep) == 0:
        # Near the goal, image noise can outweigh the translation's share of H: then no
        # normal it suggests is physical, but R still is. Keep the prior normal, as for a
        # pure rotation, unless even that puts the target behind a camera.
        prior = _OPTICAL_AXIS if normal_prior is None else normal_prior
        fallback = with_known_normal(Hn, prior)
        if min((desired_h @ prior).min(), (current_h @ (fallback.R @ prior)).min()) <= 0.0:
            raise DegenerateInput(
                "no decomposition of the homography keeps the target in front of both cameras."
            )
        return [fallback]
    return [PartialPose(R=Rs[k], t_over_d=ts[k].ravel(), n_star=N[:, k]) for k in keep]


def _is_zero(v: np.ndarray) -> bool:
    """not v.any() for a (3, 1) normal (−0 is zero, NaN is not), cheaper in plain floats."""
    return v.ravel().tolist() == [0.0, 0.0, 0.0]


def visible_candidates(
    Rs: tuple[np.ndarray, ...],
    ns: tuple[np.ndarray, ...],
    N: np.ndarray,
    desired_h: np.ndarray,
    current_h: np.ndarray,
) -> list[int]:
    """Indices k of the candidates (Rs[k], ns[k] (3, 1), N[:, k] = ns[k]) that keep every
    desired point in front of C* (n*ᵀ p* > 0) and every current point in front of C
    ((R n*)ᵀ p > 0, R n* = n being the normal in C); points are homogeneous rows (n, 3)."""
    # Every candidate at once (a few numpy calls per image, not a few per candidate).
    N_current = np.matmul(Rs, ns)[:, :, 0].T  # (3, k): R_k n*_k, a column each
    signed = np.concatenate((desired_h @ N, current_h @ N_current))  # (n* + n, k)
    nearest = signed.min(axis=0)  # the point nearest to (or farthest behind) each plane
    return [k for k, d in enumerate(nearest.tolist()) if d > 0.0]


def with_known_normal(Hn: np.ndarray, n_star: np.ndarray) -> PartialPose:
    """(R, t/d*) from H = R + t n*ᵀ with n* given: R agrees with H on the plane ⟂ n*."""
    n_star = np.asarray(n_star, dtype=float)
    a = np.cross(n_star, [1.0, 0.0, 0.0] if abs(n_star[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n_star, a)
    Ra, Rb = Hn @ a, Hn @ b
    # Closest rotation mapping (a, b, n*) to (Ha, Hb, Ha × Hb), by polar decomposition.
    M = np.column_stack([Ra, Rb, np.cross(Ra, Rb)]) @ np.column_stack([a, b, n_star]).T
    u, _, vt = np.linalg.svd(M)
    R = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    t = Hn @ n_star - R @ n_star
    return PartialPose(R=R, t_over_d=t, n_star=n_star, pure_rotation=True)


def select_solution(
    candidates: list[PartialPose], previous_normal: np.ndarray | None = None
) -> PartialPose:
    """The paper's choice: n* as co-linear as possible with the desired optical axis; once a
    run has chosen, the candidate whose n* is closest to the previous one (n* is constant)."""
    if len(candidates) == 1:
        return candidates[0]
    rx, ry, rz = _floats(_OPTICAL_AXIS if previous_normal is None else previous_normal)
    best, best_cos = None, 0.0
    for c in candidates:  # plain floats: a numpy dot per candidate costs more
        nx, ny, nz = _floats(c.n_star)
        cos = nx * rx + ny * ry + nz * rz
        if best is None or cos > best_cos:  # the first of equals wins, as with max()
            best, best_cos = c, cos
    return best


def _floats(v: np.ndarray) -> list[float]:
    """A vector's entries as Python floats (cheap for an ndarray, also takes a sequence)."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(c) for c in v]


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle in degrees between two vectors (3,)."""
    c = float(a @ b) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))
