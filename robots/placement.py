"""Where the task sits in the robot's world: the target board on a table, within easy reach.

The desired camera pose is put where the arm's home posture holds the camera (mid-workspace,
looking straight down), and the board lies flat below it: O's z-axis points down (world −z).
"""

from __future__ import annotations

import math

import numpy as np

from robots.arms import Arm
from robots.frames import frame_pose
from vs25.lie import inverse


def home_camera_pose(arm: Arm, eMc: np.ndarray) -> np.ndarray:
    """wMc (4, 4) of a camera mounted through eMc (4, 4) when the arm is at its home posture."""
    data = arm.model.createData()
    return frame_pose(arm.model, data, arm.q_home, arm.flange_frame_id) @ eMc


def place_target(arm: Arm, eMc: np.ndarray, oMc_desired: np.ndarray) -> np.ndarray:
    """wMo (4, 4): the target frame in the world, so that wMo · oMc* puts the camera at home.

    The board is horizontal (O's z = world −z), O's x-axis is the home camera's x-axis
    projected on the table, and the desired camera centre is the home camera centre; a
    fronto-parallel desired pose (c*Ro = I) is then exactly the home posture's camera pose.
    """
    wMc_home = home_camera_pose(arm, eMc)
    x = wMc_home[:3, 0]
    yaw = math.atan2(x[1], x[0])
    c, s = math.cos(yaw), math.sin(yaw)
    wRo = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
    o_t_c = np.asarray(oMc_desired, dtype=float)[:3, 3]
    wMo = np.eye(4)
    wMo[:3, :3] = wRo
    wMo[:3, 3] = wMc_home[:3, 3] - wRo @ o_t_c
    return wMo


def world_to_target(wMo: np.ndarray, wMc: np.ndarray) -> np.ndarray:
    """oMc (4, 4) from the camera's world pose wMc (4, 4) and the target's wMo (4, 4)."""
    return inverse(wMo) @ wMc


def table_height(wMo: np.ndarray) -> float:
    """Height (m, world z) of the table top the board lies on."""
    return float(wMo[2, 3])
