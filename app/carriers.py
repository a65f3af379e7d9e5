"""What carries the camera in a run: the scenario's arm (robots/), or nothing (free-flying)."""

from __future__ import annotations

from vs25.carrier import CameraCarrier
from vs25.scenario import Scenario


def make_carrier(scenario: Scenario) -> CameraCarrier | None:
    """The arm named by scenario.robot, placed for the task; None for a free-flying camera.

    Raises robots.UnreachablePose (a ValueError with status `unreachable`) when the arm
    cannot reach the initial pose, InputError for an unknown arm.
    """
    if scenario.robot is None:
        return None
    from robots import build_arm_carrier  # Pinocchio loads only when an arm is asked for

    return build_arm_carrier(
        scenario.robot,
        scenario.desired_pose,
        scenario.initial_pose,
        hand_eye_rotation_error_deg=scenario.hand_eye_rotation_error_deg,
        hand_eye_translation_error_mm=scenario.hand_eye_translation_error_mm,
    )
