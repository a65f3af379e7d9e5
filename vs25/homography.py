"""Homography between the desired and current images of coplanar points: p ~ H p* (eq. 7).

Points are normalised image coordinates (x, y) of the controller's camera. Three
estimators: the paper's linear system (§4), a Hartley-normalised DLT, and OpenCV's RANSAC.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations

import cv2
import numpy as np

from vs25.errors import DegenerateInput, InputError

ESTIMATORS = ("linear", "dlt", "ransac")

# A normalised-coordinate triangle whose area is below this (relative to the spread of the
# points) is called degenerate: about 1e-6 of the image for a 640×480 camera at f = 800.
_COLLINEAR_TOL = 1e-6
# Up to this many points every quadruple is tried (C(12, 4) = 495); beyond, a greedy pick.
_EXHAUSTIVE_MAX = 12


def homography_from_pose(
    R: np.ndarray, t: np.ndarray, n_star: np.ndarray, d_star: float
) -> np.ndarray:
    """H = R + t n*ᵀ / d* (eq. 8 with the outer product in the order that maps p* to p)."""
    return R + np.outer(t, n_star) / d_star


def check_point_configuration(points_xy: np.ndarray, name: str = "points") -> None:
    """Raise DegenerateInput unless points_xy (n, 2) has n ≥ 4, no two points coincide,
    and some 4 are in general position (no three collinear), so that H is determined."""
    n = len(points_xy)
    if n < 4:
        raise DegenerateInput(f"{name}: a homography needs at least 4 points, got {n}.")
    if not np.isfinite(points_xy).all():
        raise DegenerateInput(f"{name}: some coordinates are NaN or infinite.")
    span = float(np.ptp(points_xy, axis=0).max())
    if span <= 0.0:
        raise DegenerateInput(f"{name}: all points coincide.")
    pairs, triples, quads = _index_sets(n)
    d = points_xy[pairs[:, 0]] - points_xy[pairs[:, 1]]
    d2 = (d * d).sum(axis=1)
    if float(d2.min()) <= (1e-9 * span) ** 2:
        i, j = pairs[int(np.argmin(d2))]
        raise DegenerateInput(f"{name}: points {i} and {j} coincide.")
    a = points_xy[triples[:, 1]] - points_xy[triples[:, 0]]
    b = points_xy[triples[:, 2]] - points_xy[triples[:, 0]]
    area = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    if quads is None:
        general = _greedy_general_quadruple(points_xy, area, triples, _COLLINEAR_TOL * span**2)
    else:
        general = float(area[quads].min(axis=1).max()) > _COLLINEAR_TOL * span * span
    if not general:
        raise DegenerateInput(
            f"{name}: no 4 of the {n} points are in general position "
            "(the points are collinear, or three of every four are), "
            "so the homography is undetermined."
        )


@lru_cache(maxsize=64)
def _index_sets(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Index arrays for point pairs (m, 2), triples (k, 3), and, for small n, every
    quadruple's four triangles as rows into the triples (q, 4)."""
    pairs = np.array(list(combinations(range(n), 2)), dtype=np.intp)
    if n > _EXHAUSTIVE_MAX:
        # Only the triangles through the two farthest-apart candidates are needed later.
        return pairs, np.array(list(combinations(range(n), 3)), dtype=np.intp), None
    triples = list(combinations(range(n), 3))
    index = {t: i for i, t in enumerate(triples)}
    quads = np.array(
        [[index[t] for t in combinations(q, 3)] for q in combinations(range(n), 4)],
        dtype=np.intp,
    )
    return pairs, np.array(triples, dtype=np.intp), quads


def _greedy_general_quadruple(
    points_xy: np.ndarray, area: np.ndarray, triples: np.ndarray, tol: float
) -> bool:
    """For many points: the largest triangle plus the point keeping all four triangles
    largest; a general quadruple exists if that one is."""
    i, j, k = triples[int(np.argmax(area))]
    if area.max() <= tol:
        return False
    p = points_xy

    def tri(a: int, b: int, c: np.ndarray) -> np.ndarray:
        u = p[b] - p[a]
        w = p[c] - p[a]
        return np.abs(u[0] * w[:, 1] - u[1] * w[:, 0])

    others = np.setdiff1d(np.arange(len(p)), [i, j, k])
    m = np.minimum(np.minimum(tri(i, j, others), tri(i, k, others)), tri(j, k, others))
    return float(m.max()) > tol


def _homogeneous(points_xy: np.ndarray) -> np.ndarray:
    out = np.ones((len(points_xy), 3))
    out[:, :2] = points_xy
    return out


class PaperLinearSystem:
    """The paper's method (§4) for a fixed desired image: α_j p_j = H p*_j with α_0 = 1,
    3n equations in the 9 entries of H and the n − 1 unknown α_j, least squares (QR).

    The p* blocks of the matrix are built once; each image only fills in its −p_j column.
    """

    def __init__(self, desired_xy: np.ndarray) -> None:
        n = len(desired_xy)
        ps = _homogeneous(desired_xy)
        A = np.zeros((3 * n, n + 8))
        A[0::3, 0:3] = ps
        A[1::3, 3:6] = ps
        A[2::3, 6:9] = ps
        self._A = A
        # The −p_j column of α_j (j ≥ 1) holds A[3j + c, 8 + j] for c = 0, 1, 2: a writable
        # (n − 1, 3) strided view into A, so that one call per image fills it in.
        row, col = A.strides
        self._minus_p = np.lib.stride_tricks.as_strided(
            A[3:, 9:], shape=(n - 1, 3), strides=(3 * row + col, row)
        )
        self._minus_p[:, 2] = -1.0
        self._minus_xy = self._minus_p[:, :2]  # −(x_j, y_j), refilled per image
        self._b = np.zeros((3 * n, 1))
        self._b[2, 0] = 1.0
        self._p0 = self._b[0:2, 0]  # α_0 p_0 = p_0: (x_0, y_0, 1) on the right-hand side

    def solve(self, current_xy: np.ndarray) -> np.ndarray:
        """H (3, 3), scaled so that α_0 = 1, for current_xy (n, 2)."""
        np.negative(current_xy[1:], out=self._minus_xy)
        self._p0[:] = current_xy[0]
        ok, x = cv2.solve(self._A, self._b, flags=cv2.DECOMP_QR)
        if not ok:
            raise DegenerateInput("the paper's linear system for H is rank deficient.")
        return x[:9, 0].reshape(3, 3)


def estimate_linear(current_xy: np.ndarray, desired_xy: np.ndarray) -> np.ndarray:
    """H (3, 3) by the paper's linear method (§4), scaled so that α_0 = 1."""
    return PaperLinearSystem(desired_xy).solve(current_xy)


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
