"""The three control laws behind one interface: image in, camera twist out.

2½-D (§4, eq. 24), 2-D / IBVS (§3, eq. 6) and 3-D / PBVS (§2). Each controller sees only
what a real one would: measured pixels, its own (possibly wrong) intrinsics, its d* guess;
PBVS also the board model. The IBVS option `current` uses the true depths (an oracle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import cv2
import numpy as np

from vs25.camera import Intrinsics
from vs25.errors import DegenerateInput, InputError, SingularLaw
from vs25.estimation import Estimate, PartialPoseEstimator
from vs25.interaction import (
    m_omega,
    m_omega_log_depth,
    m_v_inverse,
    m_v_log_depth_inverse,
    point_interaction,
)
from vs25.lie import inverse, log_so3, make_pose

LAWS = ("2.5d", "ibvs", "pbvs")
DEPTH_FEATURES = ("r", "log_z")
IBVS_MATRICES = ("desired", "current", "mean")


@dataclass
class ControlOutput:
    """A law's answer for one image: twist (6,) = (V, Ω) in C [m/s, rad/s]; the 2½-D
    estimate when the law made one; `error` (m,) the law's own task error."""

    twist: np.ndarray
    estimate: Estimate | None = None
    error: np.ndarray = field(default_factory=lambda: np.zeros(0))


class Controller(Protocol):
    def compute(self, points_px: np.ndarray, depths: np.ndarray) -> ControlOutput:
        """Twist from the measured points_px (n, 2); depths (n,) only for oracle options."""
        ...


class HalfwayController:
    """2½-D visual servoing, eq. (24): Ω = −λ θu, V = d̂* M_v⁻¹ (−λ e − M_ω Ω),
    e = (x − x*, y − y*, r − 1) for the reference point, or log(Z/Z*) for r (T-RA 1999)."""

    def __init__(
        self,
        camera: Intrinsics,
        desired_px: np.ndarray,
        gain: float,
        d_star: float,
        reference_point: int,
        estimator: str = "linear",
        depth_feature: str = "r",
    ) -> None:
        if depth_feature not in DEPTH_FEATURES:
            raise InputError(
                f"depth_feature must be one of {', '.join(DEPTH_FEATURES)}; got {depth_feature!r}."
            )
        self.camera = camera
        self.gain = gain
        self.d_star = d_star
        self.reference_point = reference_point
        self.depth_feature = depth_feature
        desired_xy = camera.to_normalised(desired_px)
        self.estimator = PartialPoseEstimator(desired_xy, estimator)
        self.ref_desired = desired_xy[reference_point].copy()
        self._ref_desired_xy = self.ref_desired.tolist()  # (x*, y*) as plain floats

    def compute(self, points_px: np.ndarray, depths: np.ndarray | None = None) -> ControlOutput:
        # The 3-vectors of the law are handled as plain floats (a numpy call on a 3-vector
        # costs more than its arithmetic); the two 3×3 products stay numpy's, as before.
        xy = self.camera.to_normalised(points_px)
        est = self.estimator.estimate(xy)
        x, y = xy[self.reference_point].tolist()
        nx, ny, nz = est.n.tolist()
        r = est.r
        ntp = nx * x + ny * y + nz
        gamma = ntp / r  # eq. (15)
        if r <= 0.0 or gamma <= 0.0:
            raise SingularLaw(
                "the estimated plane is behind the camera (r ≤ 0 or γ ≤ 0): M_v is not usable."
            )
        xd, yd = self._ref_desired_xy
        if self.depth_feature == "r":
            e3 = r - 1.0
            Mv_inv = m_v_inverse(x, y, gamma, est.n)
            Mw = m_omega(x, y)
        else:
            ns, ps = est.pose.n_star, self.ref_desired
            z_ratio = r * float(ns[0] * ps[0] + ns[1] * ps[1] + ns[2]) / ntp
            e3 = float(np.log(z_ratio))
            Mv_inv = m_v_log_depth_inverse(x, y, gamma)
            Mw = m_omega_log_depth(x, y)
        e = [x - xd, y - yd, e3]
        thetau = est.thetau.tolist()
        minus_gain = -self.gain
        omega = [minus_gain * c for c in thetau]
        w0, w1, w2 = (Mw @ omega).tolist()  # M_ω Ω
        b = [minus_gain * e[0] - w0, minus_gain * e[1] - w1, minus_gain * e[2] - w2]
        v = [self.d_star * c for c in (Mv_inv @ b).tolist()]
        return ControlOutput(twist=np.array(v + omega), estimate=est, error=np.array(e + thetau))


class ImageBasedController:
    """2-D visual servoing, eq. (6): T = −λ C (s − s*) on every point's (x, y).

    C = L(s*, Z*)⁺ with Z* = d̂* for every point ("desired", the paper's experiment),
    L(s, Z)⁺ with the true depths ("current"), or the pseudo-inverse of their mean ("mean").
    """

    def __init__(
        self,
        camera: Intrinsics,
        desired_px: np.ndarray,
        gain: float,
        d_star: float,
        matrix: str = "desired",
    ) -> None:
        if matrix not in IBVS_MATRICES:
            raise InputError(
                f"ibvs_matrix must be one of {', '.join(IBVS_MATRICES)}; got {matrix!r}."
            )
        self.camera = camera
        self.gain = gain
        self.matrix = matrix
        self.desired_xy = camera.to_normalised(desired_px)
        self.L_desired = point_interaction(self.desired_xy, d_star)
        self.C_desired = _pinv_checked(self.L_desired)

    def compute(self, points_px: np.ndarray, depths: np.ndarray | None = None) -> ControlOutput:
        xy = self.camera.to_normalised(points_px)
        e = (xy - self.desired_xy).ravel()
        if self.matrix == "desired":
            C = self.C_desired
        else:
            if depths is None:
                raise InputError("ibvs_matrix 'current' and 'mean' need the points' depths.")
            L = point_interaction(xy, depths)
            C = _pinv_checked(L if self.matrix == "current" else 0.5 * (L + self.L_desired))
        return ControlOutput(twist=-self.gain * (C @ e), error=e)


def _pinv_checked(L: np.ndarray) -> np.ndarray:
    s = np.linalg.svd(L, compute_uv=False)
    if s[-1] < 1e-9 * s[0]:
        raise SingularLaw("the interaction matrix is singular: its pseudo-inverse is unusable.")
    return np.linalg.pinv(L)


class PoseBasedController:
    """3-D visual servoing (§2): the pose c*Mc from the image and the board model
    (cv2.solvePnP, the controller's intrinsics), s = (c*t_c, θu); V = −λ c*Rcᵀ c*t_c,
    Ω = −λ θu, so that the camera's centre goes in a straight line to its goal."""

    def __init__(
        self,
        camera: Intrinsics,
        desired_px: np.ndarray,
        gain: float,
        target_points: np.ndarray,
    ) -> None:
        self.camera = camera
        self.gain = gain
        self.model = np.ascontiguousarray(target_points, dtype=np.float64)
        self.K = camera.K
        self.cdMo = self.pose_from_image(desired_px)  # estimated from the taught image

    def pose_from_image(self, points_px: np.ndarray) -> np.ndarray:
        """cMo (4, 4) by IPPE (planar PnP); degenerate images raise DegenerateInput."""
        ok, rvec, tvec = cv2.solvePnP(
            self.model,
            np.ascontiguousarray(points_px, dtype=np.float64),
            self.K,
            None,
            flags=cv2.SOLVEPNP_IPPE,
        )
        if not ok:
            raise DegenerateInput("solvePnP could not compute the camera pose from the image.")
        return make_pose(cv2.Rodrigues(rvec)[0], tvec.ravel())

    def compute(self, points_px: np.ndarray, depths: np.ndarray | None = None) -> ControlOutput:
        cMo = self.pose_from_image(points_px)
        cdMc = self.cdMo @ inverse(cMo)
        R = cdMc[:3, :3]
        t = cdMc[:3, 3]
        thetau = log_so3(R)
        v = -self.gain * (R.T @ t)
        omega = -self.gain * thetau
        return ControlOutput(twist=np.concatenate([v, omega]), error=np.concatenate([t, thetau]))
