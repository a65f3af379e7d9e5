"""The three control laws for N runs at once: the batched twins of vs25/control.py.

Each law holds per-run state (desired features, the chosen normal) for all N runs and
computes the twists of the M runs still going, `idx` (M,) into the N. A run whose law
cannot answer gets a failure code instead of an exception: FAIL_SINGULAR (SingularLaw
single-run), FAIL_ESTIMATION (DegenerateInput).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from vs25.batch_estimation import PaperLinearSystems, estimate, homogeneous
from vs25.batch_lie import inverse, log_so3
from vs25.batch_pnp import solve_pnp_ippe
from vs25.errors import InputError, SingularLaw

FAIL_NONE, FAIL_SINGULAR, FAIL_ESTIMATION = 0, 1, 2


class LawOutput(NamedTuple):
    """twist (M, 6) = (V, Ω) in C [m/s, rad/s]; failure (M,) int (FAIL_*)."""

    twist: np.ndarray
    failure: np.ndarray


class BatchLaw(Protocol):
    def compute(self, idx: np.ndarray, points_px: np.ndarray, depths: np.ndarray) -> LawOutput:
        """Twists of runs idx (M,) from measured points_px (M, n, 2), true depths (M, n)."""
        ...


class ControllerCameras(NamedTuple):
    """The intrinsics each run's controller believes: fx, fy, cx, cy, each (N,)."""

    fx: np.ndarray
    fy: np.ndarray
    cx: np.ndarray
    cy: np.ndarray

    def to_normalised(self, idx: np.ndarray | slice, points_px: np.ndarray) -> np.ndarray:
        """points_px (M, n, 2) → normalised (M, n, 2), x = (u − cx)·(1/fx) as Intrinsics."""
        c = np.stack([self.cx[idx], self.cy[idx]], axis=1)[:, None, :]
        inv_f = np.stack([1.0 / self.fx[idx], 1.0 / self.fy[idx]], axis=1)[:, None, :]
        return (points_px - c) * inv_f

    def K(self, idx: np.ndarray | slice) -> np.ndarray:
        """(M, 3, 3) calibration matrices."""
        fx = self.fx[idx]
        K = np.zeros((len(fx), 3, 3))
        K[:, 0, 0], K[:, 1, 1] = fx, self.fy[idx]
        K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = self.cx[idx], self.cy[idx], 1.0
        return K


class BatchHalfway:
    """2½-D servoing, eq. (24), for N runs: Ω = −λ θu, V = d̂* M_v⁻¹ (−λ e − M_ω Ω) with
    e = (x − x*, y − y*, r − 1) (or log(Z/Z*), T-RA 1999) for the reference point."""

    def __init__(
        self,
        cameras: ControllerCameras,
        desired_px: np.ndarray,
        gain: float,
        d_star: np.ndarray,
        reference_point: int,
        depth_feature: str = "r",
    ) -> None:
        self.cameras = cameras
        self.gain = gain
        self.d_star = d_star
        self.ref = reference_point
        self.depth_feature = depth_feature
        self.desired_xy = cameras.to_normalised(slice(None), desired_px)  # (N, n, 2)
        self.desired_h = homogeneous(self.desired_xy)
        self.systems = PaperLinearSystems(self.desired_xy)
        self.previous_normal = np.tile([0.0, 0.0, 1.0], (len(desired_px), 1))  # (N, 3)

    def compute(self, idx: np.ndarray, points_px: np.ndarray, depths: np.ndarray) -> LawOutput:
        xy = self.cameras.to_normalised(idx, points_px)
        M = len(idx)
        failure = np.zeros(M, dtype=int)
        failure[~np.isfinite(xy).all(axis=(1, 2))] = FAIL_ESTIMATION
        H = self.systems.solve(idx, np.nan_to_num(xy))
        est = estimate(H, self.desired_h[idx], xy, self.previous_normal[idx])
        failure[(failure == FAIL_NONE) & est.failed] = FAIL_ESTIMATION
        ok = failure == FAIL_NONE
        self.previous_normal[idx[ok]] = est.n_star[ok]
        x, y = xy[:, self.ref, 0], xy[:, self.ref, 1]
        n = est.n
        ntp = n[:, 0] * x + n[:, 1] * y + n[:, 2]
        r = est.r
        with np.errstate(divide="ignore", invalid="ignore"):
            gamma = ntp / r  # eq. (15)
            bad = (r <= 0.0) | (gamma <= 0.0)  # NaN passes, then diverges: as single-run
            if self.depth_feature == "r":
                bad |= (np.abs(ntp) < 1e-9) | (np.abs(gamma) < 1e-9)
                e3 = r - 1.0
                Mv_inv = _m_v_inverse(x, y, gamma, n)
                Mw = _m_omega(x, y, log_depth=False)
            else:
                bad |= np.abs(gamma) < 1e-9
                ns, ps = est.n_star, self.desired_xy[idx, self.ref]
                z_ratio = r * (ns[:, 0] * ps[:, 0] + ns[:, 1] * ps[:, 1] + ns[:, 2]) / ntp
                e3 = np.log(z_ratio)
                Mv_inv = _m_v_log_depth_inverse(x, y, gamma)
                Mw = _m_omega(x, y, log_depth=True)
            failure[(failure == FAIL_NONE) & bad] = FAIL_SINGULAR
            ref_d = self.desired_xy[idx, self.ref]
            e = np.stack([x - ref_d[:, 0], y - ref_d[:, 1], e3], axis=1)
            omega = -self.gain * est.thetau
            rhs = -self.gain * e - (Mw @ omega[:, :, None])[:, :, 0]
            v = self.d_star[idx, None] * (Mv_inv @ rhs[:, :, None])[:, :, 0]
        return LawOutput(np.concatenate([v, omega], axis=1), failure)


def _m_v_inverse(x: np.ndarray, y: np.ndarray, gamma: np.ndarray, n: np.ndarray) -> np.ndarray:
    """M_v⁻¹ (M, 3, 3) in closed form (eq. 25, as interaction.m_v_inverse)."""
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    ntp = nx * x + ny * y + nz
    g = 1.0 / gamma
    k = (-1.0 / ntp)[:, None, None]
    out = np.empty((len(x), 3, 3))
    out[:, 0] = np.stack([(nz + ny * y) * g, -ny * x * g, x], axis=1)
    out[:, 1] = np.stack([-nx * y * g, (nz + nx * x) * g, y], axis=1)
    out[:, 2] = np.stack([-nx * g, -ny * g, np.ones_like(x)], axis=1)
    return k * out


def _m_v_log_depth_inverse(x: np.ndarray, y: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """Inverse of M_v with log(Z/Z*) as third feature (M, 3, 3)."""
    out = np.zeros((len(x), 3, 3))
    out[:, 0, 0] = out[:, 1, 1] = out[:, 2, 2] = -1.0
    out[:, 0, 2], out[:, 1, 2] = -x, -y
    return out / gamma[:, None, None]


def _m_omega(x: np.ndarray, y: np.ndarray, log_depth: bool) -> np.ndarray:
    """M_ω (M, 3, 3) of eq. (22); third row (−y, x, 0) for log(Z/Z*), else 0."""
    out = np.zeros((len(x), 3, 3))
    out[:, 0] = np.stack([x * y, -(1.0 + x * x), y], axis=1)
    out[:, 1] = np.stack([1.0 + y * y, -x * y, -x], axis=1)
    if log_depth:
        out[:, 2, 0], out[:, 2, 1] = -y, x
    return out


def point_interaction(xy: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """L(s, Z) (M, 2n, 6) of normalised points xy (M, n, 2) at depths Z (M, n) (eqs. 2–4)."""
    x, y = xy[:, :, 0], xy[:, :, 1]
    inv_z = 1.0 / Z
    M, n = x.shape
    L = np.zeros((M, 2 * n, 6))
    L[:, 0::2, 0] = -inv_z
    L[:, 0::2, 2] = x * inv_z
    L[:, 0::2, 3] = x * y
    L[:, 0::2, 4] = -(1.0 + x * x)
    L[:, 0::2, 5] = y
    L[:, 1::2, 1] = -inv_z
    L[:, 1::2, 2] = y * inv_z
    L[:, 1::2, 3] = 1.0 + y * y
    L[:, 1::2, 4] = -x * y
    L[:, 1::2, 5] = -x
    return L


def _pinv_checked(L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pseudo-inverses (M, 6, 2n), (M,) singular where σ_min < 1e-9 σ_max)."""
    s = np.linalg.svd(L, compute_uv=False)
    return np.linalg.pinv(L), s[:, -1] < 1e-9 * s[:, 0]


class BatchImageBased:
    """2-D servoing, eq. (6), for N runs: T = −λ C (s − s*) on every point's (x, y), C from
    L(s*, d̂*) ("desired"), L(s, Z) ("current", true depths) or their mean ("mean")."""

    def __init__(
        self,
        cameras: ControllerCameras,
        desired_px: np.ndarray,
        gain: float,
        d_star: np.ndarray,
        matrix: str = "desired",
    ) -> None:
        self.cameras = cameras
        self.gain = gain
        self.matrix = matrix
        self.desired_xy = cameras.to_normalised(slice(None), desired_px)
        Zs = np.broadcast_to(d_star[:, None], self.desired_xy.shape[:2])
        self.L_desired = point_interaction(self.desired_xy, Zs)
        self.C_desired, singular = _pinv_checked(self.L_desired)
        if singular.any():
            raise SingularLaw(
                f"run {int(np.flatnonzero(singular)[0])}: the interaction matrix is singular: "
                "its pseudo-inverse is unusable."
            )

    def compute(self, idx: np.ndarray, points_px: np.ndarray, depths: np.ndarray) -> LawOutput:
        xy = self.cameras.to_normalised(idx, points_px)
        e = (xy - self.desired_xy[idx]).reshape(len(idx), -1)
        failure = np.zeros(len(idx), dtype=int)
        if self.matrix == "desired":
            C = self.C_desired[idx]
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                L = point_interaction(xy, depths)
            if self.matrix == "mean":
                L = 0.5 * (L + self.L_desired[idx])
            finite = np.isfinite(L).all(axis=(1, 2))
            C = np.zeros((len(idx), 6, L.shape[1]))
            C[finite], singular = _pinv_checked(L[finite])
            failure[np.flatnonzero(finite)[singular]] = FAIL_SINGULAR
        twist = -self.gain * (C @ e[:, :, None])[:, :, 0]
        return LawOutput(twist, failure)


class BatchPoseBased:
    """3-D servoing (§2) for N runs: c*Mc from the image and the board model (IPPE, the
    controller's intrinsics), V = −λ c*Rcᵀ c*t_c, Ω = −λ θu."""

    def __init__(
        self,
        cameras: ControllerCameras,
        desired_px: np.ndarray,
        gain: float,
        target_points: np.ndarray,
    ) -> None:
        self.cameras = cameras
        self.gain = gain
        self.model = np.asarray(target_points, dtype=float)
        self.cdMo = self._poses(slice(None), desired_px)

    def _poses(self, idx: np.ndarray | slice, points_px: np.ndarray) -> np.ndarray:
        """cMo (M, 4, 4) of the images points_px (M, n, 2)."""
        R, t = solve_pnp_ippe(self.model, self.cameras.to_normalised(idx, points_px))
        M = np.zeros((len(R), 4, 4))
        M[:, :3, :3], M[:, :3, 3], M[:, 3, 3] = R, t, 1.0
        return M

    def compute(self, idx: np.ndarray, points_px: np.ndarray, depths: np.ndarray) -> LawOutput:
        with np.errstate(invalid="ignore", divide="ignore"):
            cMo = self._poses(idx, points_px)
        cdMc = self.cdMo[idx] @ inverse(cMo)
        R, t = cdMc[:, :3, :3], cdMc[:, :3, 3]
        thetau = log_so3(R)
        v = -self.gain * (R.transpose(0, 2, 1) @ t[:, :, None])[:, :, 0]
        failure = np.where(np.isfinite(cMo).all(axis=(1, 2)), FAIL_NONE, FAIL_ESTIMATION)
        return LawOutput(np.concatenate([v, -self.gain * thetau], axis=1), failure)


def check_law_options(scenario, law: str) -> None:
    """What the batch does not do: the 2½-D law with another estimator than the paper's
    linear one (the single run also has dlt, ransac), image measurement (rendered and
    extracted marks) and outliers — those are single-run only."""
    if law == "2.5d" and scenario.estimator != "linear":
        raise InputError(
            "the batch runs the paper's linear estimator only; "
            f"got estimator {scenario.estimator!r}."
        )
    if getattr(scenario, "measurement", "ideal") != "ideal":
        raise InputError("the batch measures ideal points only; got measurement 'image'.")
    if getattr(scenario, "outlier_fraction", 0.0) > 0.0:
        raise InputError("the batch has no outliers; set outlier_fraction to 0.")
