"""Arms load, their camera-frame Jacobian matches finite differences of the camera FK."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robots import ARM_NAMES, load_arm
from robots.frames import add_camera_frame, frame_jacobian_local, frame_pose
from robots.geometry import geometry_placements
from robots.placement import home_camera_pose
from vs25.errors import InputError
from vs25.lie import log_so3


def test_registry_panda_first_and_every_arm_loads():
    assert ARM_NAMES[0] == "panda"
    assert {"panda", "ur5"} <= set(ARM_NAMES)
    for name in ARM_NAMES:
        arm = load_arm(name)
        assert arm.nv in (6, 7)
        assert len(arm.joint_names) == arm.nv
        assert arm.q_home.shape == (arm.nq,)
        assert arm.velocity_limit.shape == (arm.nv,) and np.all(arm.velocity_limit > 0)


def test_load_is_cached():
    assert load_arm("panda") is load_arm("panda")


def test_panda_fingers_locked():
    arm = load_arm("panda")
    assert arm.nq == arm.nv == 7
    assert not any("finger" in name for name in arm.joint_names)


def test_unknown_arm_lists_the_available_ones():
    with pytest.raises(InputError) as info:
        load_arm("iiwa")
    message = str(info.value)
    assert "'iiwa'" in message and "\n" not in message
    for name in ARM_NAMES:
        assert name in message


@pytest.mark.parametrize("name", ARM_NAMES)
def test_home_camera_looks_down(name):
    """The home posture holds the default camera looking straight down (world −z)."""
    arm = load_arm(name)
    wMc = home_camera_pose(arm, arm.eMc_default)
    assert wMc[:3, 2] @ np.array([0.0, 0.0, -1.0]) > np.cos(np.radians(1.0))


def _random_q(arm, rng):
    """A random configuration inside the limits (continuous joints anywhere)."""
    angles = rng.uniform(-np.pi, np.pi, arm.nv)
    lim = arm.limits
    lo, hi = lim.lower, lim.upper
    angles[lim.idx_v] = lo + (hi - lo) * rng.uniform(0.05, 0.95, lo.size)
    return arm.q_from_angles(angles)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_camera_jacobian_matches_finite_differences(name):
    """J (LOCAL, camera frame) against central differences of the camera pose, per joint."""
    arm = load_arm(name)
    model = arm.model.copy()
    rng = np.random.default_rng(7)
    eMc = arm.eMc_default.copy()
    eMc[:3, 3] += (0.01, -0.02, 0.03)  # any rigid offset, not only the default
    cid = add_camera_frame(model, arm.flange_frame_id, eMc, "camera")
    data = model.createData()
    eps = 1e-6
    worst = 0.0
    for _ in range(5):
        q = _random_q(arm, rng)
        J = frame_jacobian_local(model, data, q, cid).copy()
        M0 = frame_pose(model, data, q, cid).copy()
        J_fd = np.empty_like(J)
        for i in range(model.nv):
            dv = np.zeros(model.nv)
            dv[i] = eps
            Mp = frame_pose(model, data, pin.integrate(model, q, dv), cid).copy()
            Mm = frame_pose(model, data, pin.integrate(model, q, -dv), cid).copy()
            R0 = M0[:3, :3]
            J_fd[:3, i] = R0.T @ (Mp[:3, 3] - Mm[:3, 3]) / (2 * eps)  # velocity in camera axes
            J_fd[3:, i] = (log_so3(R0.T @ Mp[:3, :3]) - log_so3(R0.T @ Mm[:3, :3])) / (2 * eps)
        worst = max(worst, float(np.abs(J - J_fd).max()))
    assert worst < 1e-8, f"{name}: |J − J_fd| = {worst:.2e}"


def test_geometry_placements_follow_the_kinematics():
    """The hand's collision geometry moves with the flange frame."""
    arm = load_arm("panda")
    data = arm.model.createData()
    q = arm.q_home.copy()
    q[0] += 0.5
    placements = geometry_placements(arm, q, "collision")
    assert placements and all(p.wMg.shape == (4, 4) for p in placements)
    meshes = [p for p in placements if p.shape == "mesh"]
    assert meshes and all(p.mesh_path.endswith((".stl", ".dae", ".obj")) for p in meshes)
    assert all(np.asarray(p.scale).shape == (3,) for p in placements)
    hand = [p for p in placements if p.name.startswith("panda_hand")]
    assert hand
    wMh = frame_pose(arm.model, data, q, arm.model.getFrameId("panda_hand"))
    # the hand mesh is attached to the hand link with an identity origin in panda.urdf
    assert np.allclose(hand[0].wMg, wMh, atol=1e-9)


def test_geometry_bad_kind_and_q():
    arm = load_arm("ur5")
    with pytest.raises(InputError, match="collision, visual"):
        geometry_placements(arm, arm.q_home, kind="wireframe")
    with pytest.raises(InputError, match="6 values"):
        geometry_placements(arm, np.zeros(3))
