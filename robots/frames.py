"""The camera as a Pinocchio frame: bolted to the flange through a hand-eye pose eMc."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def add_camera_frame(model: pin.Model, flange_frame_id: int, eMc: np.ndarray, name: str) -> int:
    """Add frame `name` at flange · eMc (4, 4) to `model` (mutated); return its frame id."""
    flange = model.frames[flange_frame_id]
    frame = pin.Frame(
        name,
        flange.parentJoint,
        flange_frame_id,
        flange.placement * pin.SE3(np.asarray(eMc, dtype=float)),
        pin.FrameType.OP_FRAME,
    )
    return model.addFrame(frame)


def frame_pose(model: pin.Model, data: pin.Data, q: np.ndarray, frame_id: int) -> np.ndarray:
    """wMf (4, 4): the pose of frame `frame_id` in the robot world frame at q (nq,)."""
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[frame_id].homogeneous


def frame_jacobian_local(
    model: pin.Model, data: pin.Data, q: np.ndarray, frame_id: int
) -> np.ndarray:
    """J (6, nv) mapping joint velocities to the frame's twist (v, ω) in its own axes (LOCAL)."""
    return pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL)
