"""Homography between the desired and current images of coplanar points: p ~ H p* (eq. 7).

Points are normalised image coordinates (x, y) of the controller's camera. Three
estimators: the paper's linear system (§4), a Hartley-normalised DLT, and OpenCV's RANSAC.
"""

from __future__ import annotations

import cv2
import numpy as np

from vs25.errors import DegenerateInput, InputError

ESTIMATORS = ("linear", "dlt", "ransac")

# A normalised-coordinate triangle whose area is below this (relative to the spread of the
# points) is called degenerate: about 1e-6 of the image for a 640×480 camera at f = 800.
_COLLINEAR_TOL = 1e-6


def homography_from_pose(
    R: np.ndarray, t: np.ndarray, n_star: np.ndarray, d_star: float
) -> np.ndarray:
    """H = R + t n*ᵀ / d* (eq. 8 with the outer product in the order that maps p* to p)."""
    return R + np.outer(t, n_star) / d_star


def check_point_configuration(points_xy: np.ndarray, name: str = "points") -> None:
    """Raise DegenerateInput unless points_xy (n, 2) has n ≥ 4, no duplicates, and 4 in
    general position (no three of them collinear) so that a homography is determined."""
    n = len(points_xy)
    if n < 4:
        raise DegenerateInput(f"{name}: a homography needs at least 4 points, got {n}.")
    if not np.all(np.isfinite(points_xy)):
        raise DegenerateInput(f"{name}: some coordinates are NaN or infinite.")
    span = float(np.ptp(points_xy, axis=0).max())
    if span <= 0.0:
        raise DegenerateInput(f"{name}: all points coincide.")
    d2 = ((points_xy[:, None, :] - points_xy[None, :, :]) ** 2).sum(-1)
    d2[np.diag_indices(n)] = np.inf
    if float(d2.min()) <= (1e-9 * span) ** 2:
        i, j = np.unravel_index(int(np.argmin(d2)), d2.shape)
        raise DegenerateInput(f"{name}: points {i} and {j} coincide.")
    if not _has_general_quadruple(points_xy, _COLLINEAR_TOL * span * span):
        raise DegenerateInput(
            f"{name}: no 4 of the {n} points are in general position "
            "(three of every four are collinear), so the homography is undetermined."
        )


def _has_general_quadruple(points_xy: np.ndarray, area_tol: float) -> bool:
    """True if some 4 points have no 3 collinear (every triangle area above area_tol)."""
    n = len(points_xy)
    p = points_xy - points_xy.mean(axis=0)
    # Greedy: two farthest points, then the one farthest from their line, then the point
    # that keeps every triangle of the four largest. Exact for the small boards used here.
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    a, b = np.unravel_index(int(np.argmax(d2)), d2.shape)

    def area(i: np.ndarray | int, j: int, k: int) -> np.ndarray:
        u = p[j] - p[i]
        w = p[k] - p[i]
        return 0.5 * np.abs(u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0])

    areas_ab = np.array([area(a, b, k) for k in range(n)])
    c = int(np.argmax(areas_ab))
    if areas_ab[c] <= area_tol:
        return False
    best = 0.0
    for k in range(n):
        if k in (a, b, c):
            continue
        m = min(areas_ab[k], area(a, c, k), area(b, c, k))
        best = max(best, float(m))
    return best > area_tol


def _homogeneous(points_xy: np.ndarray) -> np.ndarray:
    out = np.ones((len(points_xy), 3))
    out[:, :2] = points_xy
    return out


def estimate_linear(current_xy: np.ndarray, desired_xy: np.ndarray) -> np.ndarray:
    """The paper's method (§4): solve α_j p_j = H p*_j, α_0 = 1, for the 9 entries of H and
    the n − 1 unknown α_j in the least-squares sense (3n equations, n + 8 unknowns).

    Returns H (3, 3) scaled so that α_0 = 1.
    """
    n = len(current_xy)
    p = _homogeneous(current_xy)
    ps = _homogeneous(desired_xy)
    A = np.zeros((3 * n, n + 8))
    A[0::3, 0:3] = ps
    A[1::3, 3:6] = ps
    A[2::3, 6:9] = ps
    rows = np.arange(3, 3 * n)
    A[rows, 8 + rows // 3] = -p[1:].ravel()
    b = np.zeros((3 * n, 1))
    b[0:3, 0] = p[0]
    ok, x = cv2.solve(A, b, flags=cv2.DECOMP_QR)
    if not ok:
        raise DegenerateInput("the paper's linear system for H is rank deficient.")
    return x[:9, 0].reshape(3, 3)


def _hartley(points_xy: np.ndarray) -> np.ndarray:
    """T (3, 3) that moves the centroid to 0 and the mean distance to √2."""
    c = points_xy.mean(axis=0)
    dist = np.sqrt(((points_xy - c) ** 2).sum(axis=1)).mean()
    s = np.sqrt(2.0) / dist
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def estimate_dlt(current_xy: np.ndarray, desired_xy: np.ndarray) -> np.ndarray:
    """Normalised DLT (Hartley & Zisserman, alg. 4.2): the null vector of the 2n × 9 system
    p × (H p*) = 0 after conditioning both point sets. Returns H with H[2, 2] = 1 where it can."""
    T = _hartley(current_xy)
    Ts = _hartley(desired_xy)
    p = _homogeneous(current_xy) @ T.T
    ps = _homogeneous(desired_xy) @ Ts.T
    n = len(p)
    A = np.zeros((2 * n, 9))
    A[0::2, 3:6] = -ps
    A[0::2, 6:9] = ps * p[:, 1:2]
    A[1::2, 0:3] = ps
    A[1::2, 6:9] = -ps * p[:, 0:1]
    _, _, vt = np.linalg.svd(A)
    Hn = vt[-1].reshape(3, 3)
    H = np.linalg.solve(T, Hn @ Ts)
    return _unit_corner(H)


def estimate_ransac(
    current_xy: np.ndarray, desired_xy: np.ndarray, threshold: float = 2.5e-3
) -> np.ndarray:
    """OpenCV's RANSAC (then least squares on the inliers); threshold in normalised units
    (2.5e-3 ≈ 2 px at f = 800)."""
    H, _ = cv2.findHomography(
        desired_xy.astype(np.float64), current_xy.astype(np.float64), cv2.RANSAC, threshold
    )
    if H is None:
        raise DegenerateInput("RANSAC found no homography consistent with the points.")
    return H


def _unit_corner(H: np.ndarray) -> np.ndarray:
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H


def estimate_homography(
    current_xy: np.ndarray, desired_xy: np.ndarray, method: str = "linear", check: bool = True
) -> np.ndarray:
    """H (3, 3) with p ~ H p*, from current_xy and desired_xy (n, 2) normalised points.

    `method` is one of ESTIMATORS. The scale of H is arbitrary; the decomposition
    normalises it. Degenerate configurations raise DegenerateInput.
    """
    if current_xy.shape != desired_xy.shape or current_xy.ndim != 2 or current_xy.shape[1] != 2:
        raise InputError(
            f"current and desired points must both be (n, 2) arrays, got "
            f"{current_xy.shape} and {desired_xy.shape}."
        )
    if check:
        check_point_configuration(desired_xy, "desired points")
        check_point_configuration(current_xy, "current points")
    if method == "linear":
        H = estimate_linear(current_xy, desired_xy)
    elif method == "dlt":
        H = estimate_dlt(current_xy, desired_xy)
    elif method == "ransac":
        H = estimate_ransac(current_xy, desired_xy)
    else:
        raise InputError(f"estimator must be one of {', '.join(ESTIMATORS)}; got {method!r}.")
    if not np.all(np.isfinite(H)):
        raise DegenerateInput("the homography estimate is not finite.")
    return H
