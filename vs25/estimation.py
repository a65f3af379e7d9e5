"""From an image to the 2½-D features: homography → partial pose → θu, r, n (§4, eqs. 7–11).

The estimator keeps the normal it chose, so the choice between the two decompositions
stays consistent over a run (n* is constant in C*).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vs25.decomposition import (
    PartialPose,
    decompose_with_desired_sum,
    homogeneous,
    normalise_homography,
    select_solution,
)
from vs25.errors import DegenerateInput
from vs25.homography import PaperLinearSystem, check_point_configuration, estimate_homography
from vs25.lie import log_so3


@dataclass(frozen=True)
class Estimate:
    """What one image tells the controller.

    H (3, 3): homography scaled to σ2 = 1 with det H > 0; singular_values (3,) on that scale;
    pose: the chosen partial pose; candidates: every valid one;
    thetau (3,): θu of c*Rc (the rotation to bring to identity);
    n (3,): the plane normal in C (eq. 9); r: d/d* (eq. 11), which equals det H.
    """

    H: np.ndarray
    singular_values: np.ndarray
    pose: PartialPose
    candidates: tuple[PartialPose, ...]
    thetau: np.ndarray
    n: np.ndarray
    r: float

    @property
    def translation_direction(self) -> np.ndarray:
        """c*t_c / |c*t_c| (3,), the direction of the camera from its goal, in C*."""
        t = -self.pose.R.T @ self.pose.t_over_d
        norm = float(np.linalg.norm(t))
        return t / norm if norm > 0 else t


class PartialPoseEstimator:
    """Estimates H and the partial pose from current points against a fixed desired image.

    The desired image is checked once (≥ 4 points, no duplicates, not collinear); the
    current image is the projection of that board, so its degeneracy shows as a singular
    H (a camera in the target plane), which normalise_homography reports.
    """

    def __init__(self, desired_xy: np.ndarray, method: str = "linear") -> None:
        check_point_configuration(desired_xy, "desired image")
        self.desired_xy = np.array(desired_xy, dtype=float)
        self._desired_h = homogeneous(self.desired_xy)
        self._desired_sum = self._desired_h.sum(axis=0).tolist()
        self._current_h = homogeneous(self.desired_xy)  # rows (x, y, 1), refilled per image
        self.method = method
        self._linear = PaperLinearSystem(self.desired_xy) if method == "linear" else None
        self.previous_normal: np.ndarray | None = None
        self.forced_index: int | None = None  # the app may force a given candidate

    def estimate(self, current_xy: np.ndarray) -> Estimate:
        """Estimate for current_xy (n, 2) normalised points, same order as the desired."""
        if not np.isfinite(current_xy).all():
            raise DegenerateInput("current image: some coordinates are NaN or infinite.")
        if self._linear is not None:
            H = self._linear.solve(current_xy)
        else:
            H = estimate_homography(current_xy, self.desired_xy, self.method, check=False)
        H, sv = normalise_homography(H)
        self._current_h[:, :2] = current_xy
        candidates = decompose_with_desired_sum(
            H,
            float(sv[0] - sv[2]),
            self._desired_sum,
            self._desired_h,
            self._current_h,
            self.previous_normal,
        )
        if self.forced_index is not None and len(candidates) > 1:
            ordered = sorted(candidates, key=lambda c: -float(c.n_star[2]))
            pose = ordered[min(self.forced_index, len(ordered) - 1)]
        else:
            pose = select_solution(candidates, self.previous_normal)
        self.previous_normal = pose.n_star
        n = pose.R @ pose.n_star
        r = 1.0 + float(n @ pose.t_over_d)
        return Estimate(
            H=H if r > 0 else -H,
            singular_values=sv,
            pose=pose,
            candidates=tuple(candidates),
            thetau=log_so3(pose.R.T),
            n=n,
            r=r,
        )
