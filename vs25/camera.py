"""Pinhole camera: intrinsics, projection of target points, visibility, calibration error."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from vs25.errors import InputError


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels; the image spans [0, width) × [0, height)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for key in ("fx", "fy", "cx", "cy", "width", "height"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"camera.{key} must be a finite number, got {value!r}.")
        for key in ("fx", "fy", "width", "height"):
            if getattr(self, key) <= 0:
                raise InputError(f"camera.{key} must be > 0, got {getattr(self, key)}.")

    @property
    def K(self) -> np.ndarray:
        """The (3, 3) calibration matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @cached_property
    def _principal_point(self) -> np.ndarray:
        return np.array([self.cx, self.cy], dtype=float)

    @cached_property
    def _inverse_focal(self) -> np.ndarray:
        return np.array([1.0 / self.fx, 1.0 / self.fy])

    def to_normalised(self, points_px: np.ndarray) -> np.ndarray:
        """points_px (n, 2) → normalised (x, y) (n, 2), x = (u − cx)/fx."""
        return (points_px - self._principal_point) * self._inverse_focal

    def to_pixels(self, points_xy: np.ndarray) -> np.ndarray:
        """Normalised (x, y) (n, 2) → pixels (n, 2)."""
        out = np.empty_like(points_xy, dtype=float)
        out[:, 0] = points_xy[:, 0] * self.fx + self.cx
        out[:, 1] = points_xy[:, 1] * self.fy + self.cy
        return out

    def inside(self, points_px: np.ndarray) -> np.ndarray:
        """(n,) bool: pixel inside the image rectangle."""
        u, v = points_px[:, 0], points_px[:, 1]
        return (u >= 0.0) & (u < self.width) & (v >= 0.0) & (v < self.height)

    def miscalibrated(
        self, focal_scale: float = 1.0, principal_offset_px: tuple[float, float] = (0.0, 0.0)
    ) -> Intrinsics:
        """What a controller believes: focal lengths × focal_scale, principal point shifted."""
        if not math.isfinite(focal_scale) or focal_scale <= 0:
            raise InputError(f"focal_scale must be a finite number > 0, got {focal_scale}.")
        du, dv = principal_offset_px
        return replace(
            self,
            fx=self.fx * focal_scale,
            fy=self.fy * focal_scale,
            cx=self.cx + float(du),
            cy=self.cy + float(dv),
        )

    def to_dict(self) -> dict:
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
        }


@dataclass(frozen=True)
class Projection:
    """Target points seen by a camera: pixels_px (n, 2), depths (n,) along the optical axis."""

    pixels_px: np.ndarray
    depths: np.ndarray

    def visible(self, camera: Intrinsics) -> np.ndarray:
        """(n,) bool: in front of the camera and inside the image."""
        return (self.depths > 0.0) & camera.inside(self.pixels_px)


def points_in_camera(oMc: np.ndarray, points_o: np.ndarray) -> np.ndarray:
    """Target points points_o (n, 3) in O, expressed in the camera frame C: (n, 3)."""
    R = oMc[:3, :3]
    t = oMc[:3, 3]
    return (points_o - t) @ R  # Rᵀ (X − t) for each row


def project(camera: Intrinsics, oMc: np.ndarray, points_o: np.ndarray) -> Projection:
    """Perspective projection of points_o (n, 3) through a camera at oMc."""
    X = points_in_camera(oMc, points_o)
    Z = X[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = X[:, :2] / Z[:, None]
    return Projection(pixels_px=camera.to_pixels(xy), depths=Z)


def add_pixel_noise(points_px: np.ndarray, sigma_px: float, rng: np.random.Generator) -> np.ndarray:
    """points_px (n, 2) plus independent Gaussian noise of standard deviation sigma_px."""
    if sigma_px <= 0.0:
        return points_px
    return points_px + rng.normal(0.0, sigma_px, size=points_px.shape)
