"""Planar pose of the board for N images at once: IPPE (Collins & Bartoli 2014) as
cv2.solvePnP(SOLVEPNP_IPPE) computes it, for the batched 3-D (PBVS) law.

The board-to-image homography (Harker & O'Leary's estimator, as OpenCV's), the two
rotations from its Jacobian at the board's centroid, their least-squares translations,
the one with the smaller reprojection error (single precision, as OpenCV), and the
rvec round trip (IPPE's rot2vec, then cv2.Rodrigues) the single run goes through.
"""

from __future__ import annotations

import numpy as np

_FLT_EPS = float(np.finfo(np.float32).eps)


def _isotropic(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centred, scaled points (M, n, 2) (mean distance² 2), T (M, 3, 3) and T⁻¹ (M, 3, 3)."""
    n = points.shape[1]
    m = points.mean(axis=1)
    h = points - m[:, None, :]
    kappa = (h * h).sum(axis=(1, 2))
    beta = np.sqrt(2 * n / kappa)
    T = np.zeros((len(points), 3, 3))
    T[:, 0, 0] = T[:, 1, 1] = 1.0 / beta
    T[:, :2, 2] = m
    T[:, 2, 2] = 1.0
    Ti = np.zeros_like(T)
    Ti[:, 0, 0] = Ti[:, 1, 1] = beta
    Ti[:, :2, 2] = -beta[:, None] * m
    Ti[:, 2, 2] = 1.0
    return h * beta[:, None, None], T, Ti


def homography_ho(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """H (M, 3, 3), H[2, 2] = 1, mapping src (M, n, 2) to dst (M, n, 2) (Harker & O'Leary)."""
    A, _, TAi = _isotropic(src)
    B, TB, _ = _isotropic(dst)
    C1 = -B[:, :, 0] * A[:, :, 0]
    C2 = -B[:, :, 0] * A[:, :, 1]
    C3 = -B[:, :, 1] * A[:, :, 0]
    C4 = -B[:, :, 1] * A[:, :, 1]
    mC = np.stack([C1.mean(1), C2.mean(1), C3.mean(1), C4.mean(1)], axis=1)
    Mx = np.stack([C1 - mC[:, 0:1], C2 - mC[:, 1:2], -B[:, :, 0]], axis=2)  # (M, n, 3)
    My = np.stack([C3 - mC[:, 2:3], C4 - mC[:, 3:4], -B[:, :, 1]], axis=2)
    DA = A.transpose(0, 2, 1)  # (M, 2, n)
    Pp = np.linalg.inv(DA @ A) @ DA
    Bx, By = Pp @ Mx, Pp @ My  # (M, 2, 3)
    D = np.concatenate([Mx - A @ Bx, My - A @ By], axis=1)  # (M, 2n, 3)
    h789 = np.linalg.svd(D)[2][:, 2, :]  # (M, 3)
    H = np.empty((len(src), 3, 3))
    H[:, 0, :2] = -(Bx @ h789[:, :, None])[:, :, 0]
    H[:, 1, :2] = -(By @ h789[:, :, None])[:, :, 0]
    H[:, 0, 2] = -(mC[:, 0] * h789[:, 0] + mC[:, 1] * h789[:, 1])
    H[:, 1, 2] = -(mC[:, 2] * h789[:, 0] + mC[:, 3] * h789[:, 1])
    H[:, 2, :] = h789
    H = TB @ H @ TAi
    return H / H[:, 2:3, 2:3]


def _rotate_to_z(v: np.ndarray) -> np.ndarray:
    """Ra (M, 3, 3) of IPPE's rotateVec2ZAxis for v (M, 3) with v_z > 0."""
    a = v / np.sqrt((v * v).sum(axis=1))[:, None]
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    d = 1.0 / (1.0 + az)
    Ra = np.empty((len(v), 3, 3))
    Ra[:, 0] = np.stack([-ax * ax * d + 1.0, -ax * ay * d, -ax], axis=1)
    Ra[:, 1] = np.stack([-ax * ay * d, -ay * ay * d + 1.0, -ay], axis=1)
    Ra[:, 2] = np.stack([ax, ay, 1.0 - (ax * ax + ay * ay) * d], axis=1)
    return Ra


def _rotations(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """IPPE's two rotations (M, 3, 3) from the Jacobian of H (M, 3, 3) at the origin."""
    j00 = H[:, 0, 0] - H[:, 2, 0] * H[:, 0, 2]
    j01 = H[:, 0, 1] - H[:, 2, 1] * H[:, 0, 2]
    j10 = H[:, 1, 0] - H[:, 2, 0] * H[:, 1, 2]
    j11 = H[:, 1, 1] - H[:, 2, 1] * H[:, 1, 2]
    p, q = H[:, 0, 2], H[:, 1, 2]
    Rv = _rotate_to_z(np.stack([p, q, np.ones_like(p)], axis=1)).transpose(0, 2, 1)
    b00 = Rv[:, 0, 0] - p * Rv[:, 2, 0]
    b01 = Rv[:, 0, 1] - p * Rv[:, 2, 1]
    b10 = Rv[:, 1, 0] - q * Rv[:, 2, 0]
    b11 = Rv[:, 1, 1] - q * Rv[:, 2, 1]
    dtinv = 1.0 / (b00 * b11 - b01 * b10)
    bi00, bi01, bi10, bi11 = dtinv * b11, -dtinv * b01, -dtinv * b10, dtinv * b00
    a00 = bi00 * j00 + bi01 * j10
    a01 = bi00 * j01 + bi01 * j11
    a10 = bi10 * j00 + bi11 * j10
    a11 = bi10 * j01 + bi11 * j11
    ata00 = a00 * a00 + a01 * a01
    ata01 = a00 * a10 + a01 * a11
    ata11 = a10 * a10 + a11 * a11
    gamma = np.sqrt(
        0.5 * (ata00 + ata11 + np.sqrt((ata00 - ata11) * (ata00 - ata11) + 4.0 * ata01 * ata01))
    )
    r00, r01, r10, r11 = a00 / gamma, a01 / gamma, a10 / gamma, a11 / gamma
    with np.errstate(invalid="ignore"):
        b0 = np.sqrt(-r00 * r00 - r10 * r10 + 1)
        b1 = np.sqrt(-r01 * r01 - r11 * r11 + 1)
    b1 = np.where(-r00 * r01 - r10 * r11 < 0, -b1, b1)
    c2 = r00 * r11 - r01 * r10
    out = []
    for s in (1.0, -1.0):
        # columns of the canonical rotation before Rv: (r̃0, b0), (r̃1, b1), their cross product
        col0 = np.stack([r00, r10, s * b0], axis=1)
        col1 = np.stack([r01, r11, s * b1], axis=1)
        col2 = np.stack([s * (b1 * r10 - b0 * r11), s * (b0 * r01 - b1 * r00), c2], axis=1)
        Rc = np.stack([col0, col1, col2], axis=2)
        out.append(Rv @ Rc)
    return out[0], out[1]


def _translation(obj: np.ndarray, img: np.ndarray, R: np.ndarray) -> np.ndarray:
    """IPPE's least-squares t (M, 3) for rotation R (M, 3, 3), canonical board points obj
    (n, 2) and normalised image points img (M, n, 2)."""
    n = obj.shape[0]
    rx = R[:, 0, 0, None] * obj[:, 0] + R[:, 0, 1, None] * obj[:, 1]
    ry = R[:, 1, 0, None] * obj[:, 0] + R[:, 1, 1, None] * obj[:, 1]
    rz = R[:, 2, 0, None] * obj[:, 0] + R[:, 2, 1, None] * obj[:, 1]
    a2, b2 = -img[:, :, 0], -img[:, :, 1]
    ata00 = ata11 = float(n)
    ata02 = ata20 = a2.sum(axis=1)
    ata12 = ata21 = b2.sum(axis=1)
    ata22 = (a2 * a2 + b2 * b2).sum(axis=1)
    bx = -a2 * rz - rx
    by = -b2 * rz - ry
    atb0, atb1 = bx.sum(axis=1), by.sum(axis=1)
    atb2 = (a2 * bx + b2 * by).sum(axis=1)
    det_inv = 1.0 / (ata00 * ata11 * ata22 - ata00 * ata12 * ata21 - ata02 * ata11 * ata20)
    t0 = (ata11 * ata22 - ata12 * ata21) * atb0 + ata02 * ata21 * atb1 - ata02 * ata11 * atb2
    t1 = ata12 * ata20 * atb0 + (ata00 * ata22 - ata02 * ata20) * atb1 - ata00 * ata12 * atb2
    t2 = -ata11 * ata20 * atb0 - ata00 * ata21 * atb1 + ata00 * ata11 * atb2
    return det_inv[:, None] * np.stack([t0, t1, t2], axis=1)


def rot2vec(R: np.ndarray) -> np.ndarray:
    """IPPE's rotation vector (M, 3) of R (M, 3, 3): θ from acos, zero below float ε."""
    trace = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.arccos((trace - 1.0) / 2.0)
        d = 1 / (2 * np.sin(w)) * w
    c = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], 1)
    return np.where((w < _FLT_EPS)[:, None], 0.0, d[:, None] * c)


def rodrigues(rvec: np.ndarray) -> np.ndarray:
    """R (M, 3, 3) of rotation vectors (M, 3), as cv2.Rodrigues."""
    theta = np.sqrt((rvec * rvec).sum(axis=1))
    small = theta < np.finfo(float).eps
    safe = np.where(small, 1.0, theta)
    r = rvec / safe[:, None]
    c, s = np.cos(theta)[:, None, None], np.sin(theta)[:, None, None]
    rrt = r[:, :, None] * r[:, None, :]
    r_x = np.zeros((len(r), 3, 3))
    r_x[:, 0, 1], r_x[:, 0, 2] = -r[:, 2], r[:, 1]
    r_x[:, 1, 0], r_x[:, 1, 2] = r[:, 2], -r[:, 0]
    r_x[:, 2, 0], r_x[:, 2, 1] = -r[:, 1], r[:, 0]
    R = c * np.eye(3) + (1.0 - c) * rrt + s * r_x
    R[small] = np.eye(3)
    return R


def _reprojection_error(model: np.ndarray, img: np.ndarray, R: np.ndarray, t: np.ndarray):
    """IPPE's single-precision RMS reprojection error (M,) float32 of the pose (R, t)."""
    Rr = rodrigues(rot2vec(R))
    X = model @ Rr.transpose(0, 2, 1) + t[:, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        proj = X[:, :, :2] / X[:, :, 2:3]
    diff = (proj - img).astype(np.float32)
    err = np.zeros(len(R), dtype=np.float32)
    for i in range(model.shape[0]):  # float accumulation in OpenCV's order
        err = err + (diff[:, i, 0] * diff[:, i, 0] + diff[:, i, 1] * diff[:, i, 1])
    return np.sqrt(err / np.float32(2.0 * model.shape[0]))


def solve_pnp_ippe(model: np.ndarray, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cMo of M images: (R (M, 3, 3), t (M, 3)) from board points model (n, 3) (z = 0) and
    normalised image points img (M, n, 2), as cv2.solvePnP(SOLVEPNP_IPPE) then
    cv2.Rodrigues."""
    centroid = model.mean(axis=0)
    canon = (model - centroid)[:, :2]
    H = homography_ho(np.broadcast_to(canon, img.shape), img)
    Ra, Rb = _rotations(H)
    ta = _translation(canon, img, Ra)
    tb = _translation(canon, img, Rb)
    # The canonical frame is the board's, shifted to its centroid: t ← t − R c.
    ta = ta - (Ra @ centroid)
    tb = tb - (Rb @ centroid)
    ea = _reprojection_error(model, img, Ra, ta)
    eb = _reprojection_error(model, img, Rb, tb)
    pick_a = ea < eb
    R = np.where(pick_a[:, None, None], Ra, Rb)
    t = np.where(pick_a[:, None], ta, tb)
    return rodrigues(rot2vec(R)), t
