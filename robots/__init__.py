"""Robot arms that carry the camera (eye-in-hand), through Pinocchio; nothing of viser here.

`build_arm_carrier` gives a `vs25.carrier.CameraCarrier` whose camera is a frame of an
example-robot-data arm: the simulation drives it exactly like the free-flying camera.
"""

from robots.arms import ARM_NAMES, Arm, load_arm
from robots.carrier import ArmCarrier, build_arm_carrier
from robots.errors import UnreachablePose

__all__ = ["ARM_NAMES", "Arm", "ArmCarrier", "UnreachablePose", "build_arm_carrier", "load_arm"]
