"""Malis & Vargas' analytical decomposition of homographies, vectorised over (M, 3, 3).

Operation for operation what cv2.decomposeHomographyMat computes, except where rounding
makes a minor of S = HᵀH − I slightly negative: OpenCV's square root then gives NaN normals,
here the minor is clamped to its exact-arithmetic bound 0. The batch runs use it for every
image, the single runs where OpenCV returned NaN.
"""

from __future__ import annotations

import numpy as np

# OpenCV's own pure-rotation test in decomposeHomographyMat: |HᵀH − I|_∞ < 1e-3.
_CV_ROTATION_EPS = 1e-3


def _opposite_of_minor(S: np.ndarray, row: int, col: int) -> np.ndarray:
    x1 = 1 if col == 0 else 0
    x2 = 1 if col == 2 else 2
    y1 = 1 if row == 0 else 0
    y2 = 1 if row == 2 else 2
    return S[:, y1, x2] * S[:, y2, x1] - S[:, y1, x1] * S[:, y2, x2]


def _signd(x: np.ndarray) -> np.ndarray:
    return np.where(x >= 0.0, 1.0, -1.0)


def decompose_inria(Hn: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The four (R, t, n) of Malis & Vargas' analytical decomposition of Hn (M, 3, 3)
    (σ2 = 1), operation for operation as cv2.decomposeHomographyMat but for rounding-negative
    minors (clamped to 0, where OpenCV gives NaN), in its order: (Ra, ta, na), (Ra, −ta, −na),
    (Rb, tb, nb), (Rb, −tb, −nb). Returns R (M, 4, 3, 3), t (M, 4, 3), n (M, 4, 3) and
    (M,) `rotation`, OpenCV's own test |HᵀH − I|_∞ < 1e-3 (then it gives no normal)."""
    M = len(Hn)
    S = Hn.transpose(0, 2, 1) @ Hn - np.eye(3)
    rotation = np.abs(S).max(axis=(1, 2)) < _CV_ROTATION_EPS
    M00 = _opposite_of_minor(S, 0, 0)
    M11 = _opposite_of_minor(S, 1, 1)
    M22 = _opposite_of_minor(S, 2, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        # The minors are ≥ 0 (Malis & Vargas 2007); OpenCV takes the square root of a
        # rounding-negative one and returns NaN normals (then no candidate is valid), which
        # happens when t ∥ n* (a turn about the optical axis while backing off): clamped here.
        rt00, rt11, rt22 = (np.sqrt(np.maximum(m, 0.0)) for m in (M00, M11, M22))
        e12 = _signd(_opposite_of_minor(S, 1, 2))
        e02 = _signd(_opposite_of_minor(S, 0, 2))
        e01 = _signd(_opposite_of_minor(S, 0, 1))
        d = np.abs(np.diagonal(S, axis1=1, axis2=2))
        indx = np.where(d[:, 0] < d[:, 1], np.where(d[:, 1] < d[:, 2], 2, 1), 0)
        indx = np.where((d[:, 0] >= d[:, 1]) & (d[:, 0] < d[:, 2]), 2, indx)
        npa = np.empty((M, 3))
        npb = np.empty((M, 3))
        for case, sel in ((0, indx == 0), (1, indx == 1), (2, indx == 2)):
            s = S[sel]
            if case == 0:
                npa[sel] = np.stack(
                    [s[:, 0, 0], s[:, 0, 1] + rt22[sel], s[:, 0, 2] + e12[sel] * rt11[sel]], 1
                )
                npb[sel] = np.stack(
                    [s[:, 0, 0], s[:, 0, 1] - rt22[sel], s[:, 0, 2] - e12[sel] * rt11[sel]], 1
                )
            elif case == 1:
                npa[sel] = np.stack(
                    [s[:, 0, 1] + rt22[sel], s[:, 1, 1], s[:, 1, 2] - e02[sel] * rt00[sel]], 1
                )
                npb[sel] = np.stack(
                    [s[:, 0, 1] - rt22[sel], s[:, 1, 1], s[:, 1, 2] + e02[sel] * rt00[sel]], 1
                )
            else:
                npa[sel] = np.stack(
                    [s[:, 0, 2] + e01[sel] * rt11[sel], s[:, 1, 2] + rt00[sel], s[:, 2, 2]], 1
                )
                npb[sel] = np.stack(
                    [s[:, 0, 2] - e01[sel] * rt11[sel], s[:, 1, 2] - rt00[sel], s[:, 2, 2]], 1
                )
        trace = S[:, 0, 0] + S[:, 1, 1] + S[:, 2, 2]
        v = 2.0 * np.sqrt(1.0 + trace - M00 - M11 - M22)
        esii = _signd(S[np.arange(M), indx, indx])
        r = np.sqrt(2.0 + trace + v)
        n_t = np.sqrt(2.0 + trace - v)
        na = npa / np.sqrt((npa * npa).sum(axis=1))[:, None]
        nb = npb / np.sqrt((npb * npb).sum(axis=1))[:, None]
        half_nt = (0.5 * n_t)[:, None]
        esii_t_r = (esii * r)[:, None]
        ta_star = half_nt * (esii_t_r * nb - n_t[:, None] * na)
        tb_star = half_nt * (esii_t_r * na - n_t[:, None] * nb)
        Ra = _r_from_tstar_n(Hn, ta_star, na, v)
        Rb = _r_from_tstar_n(Hn, tb_star, nb, v)
    ta = (Ra @ ta_star[:, :, None])[:, :, 0]
    tb = (Rb @ tb_star[:, :, None])[:, :, 0]
    R = np.stack([Ra, Ra, Rb, Rb], axis=1)
    t = np.stack([ta, -ta, tb, -tb], axis=1)
    n = np.stack([na, -na, nb, -nb], axis=1)
    return R, t, n, rotation


def _r_from_tstar_n(Hn: np.ndarray, tstar: np.ndarray, n: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R = H (I − (2/v) t* nᵀ), sign fixed to det R > 0 (Malis & Vargas, eq. 20)."""
    R = Hn @ (np.eye(3) - (2.0 / v)[:, None, None] * (tstar[:, :, None] * n[:, None, :]))
    flip = np.linalg.det(R) < 0
    R[flip] *= -1.0
    return R
