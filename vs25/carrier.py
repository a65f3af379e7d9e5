"""What carries the camera: a protocol the simulation drives, and the free-flying camera.

The simulation only asks a carrier where the camera is (`oMc`) and tells it to follow a
camera twist for one sampling period. A robot arm (package `robots`) is another carrier.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from vs25.lie import exp_se3


class CarrierStop(Exception):
    """The carrier cannot follow the twist; `status` is the run's final status word."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class CameraCarrier(Protocol):
    """Anything that moves the camera: free-flying, or an arm through its kinematics."""

    def camera_pose(self) -> np.ndarray:
        """oMc (4, 4): the true camera pose in the target frame O, now."""
        ...

    def move(self, twist: np.ndarray, dt: float) -> None:
        """Hold the camera twist (6,) (V, Ω in C, m/s and rad/s) for dt seconds.

        Raises CarrierStop when it cannot (joint limit, singularity...).
        """
        ...


class FreeFlyingCamera:
    """A camera with no robot: oMc ← oMc · exp(dt · twist), exactly."""

    def __init__(self, oMc: np.ndarray) -> None:
        self._oMc = np.array(oMc, dtype=float)

    def camera_pose(self) -> np.ndarray:
        return self._oMc.copy()

    def move(self, twist: np.ndarray, dt: float) -> None:
        self._oMc = self._oMc @ exp_se3(np.asarray(twist, dtype=float) * dt)
