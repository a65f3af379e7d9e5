"""Errors of the robots package: an unreachable pose says how far inverse kinematics got."""

from __future__ import annotations

from vs25.errors import InputError


class UnreachablePose(InputError):
    """The arm cannot put the camera at the asked pose; `status` is the run's status word.

    `position_error_mm` and `rotation_error_deg` say how close the best IK attempt came.
    """

    status = "unreachable"

    def __init__(
        self, arm: str, what: str, position_error_mm: float, rotation_error_deg: float
    ) -> None:
        self.arm = arm
        self.what = what
        self.position_error_mm = float(position_error_mm)
        self.rotation_error_deg = float(rotation_error_deg)
        super().__init__(
            f"The {what} is out of reach of the {arm}: inverse kinematics (joint limits "
            f"respected) got within {self.position_error_mm:.1f} mm and "
            f"{self.rotation_error_deg:.1f} deg of it."
        )
