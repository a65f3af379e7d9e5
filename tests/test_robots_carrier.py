"""The arm as a camera carrier: faithful motion, hand-eye error, limits, IK, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from robots import ARM_NAMES, ArmCarrier, UnreachablePose, build_arm_carrier, load_arm
from robots.hand_eye import SCALAR_ERROR_AXIS, hand_eye_error
from robots.motion import damped_pinv
from vs25.carrier import CarrierStop
from vs25.errors import InputError
from vs25.lie import exp_se3, exp_so3, inverse, log_so3, make_pose, skew

# The built-in `paper` scenario: camera 20 cm from the board, then the paper's displacement.
DESIRED = inverse(make_pose(np.eye(3), np.array([0.004, -0.003, 0.200])))
PAPER_INITIAL = DESIRED @ make_pose(
    exp_so3(np.radians([28.1, -34.0, 96.1])), np.array([-0.038, 0.236, -0.059])
)
TWIST = np.array([0.02, -0.015, 0.03, 0.10, -0.20, 0.15])  # moderate: m/s, rad/s
DT = 0.1


def _pose_gap(A: np.ndarray, B: np.ndarray) -> tuple[float, float]:
    """(metres, radians) between two poses."""
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3])), float(
        np.linalg.norm(log_so3(A[:3, :3].T @ B[:3, :3]))
    )


def _body_twist(A: np.ndarray, B: np.ndarray, dt: float) -> np.ndarray:
    """The constant body twist (6,) taking A to B in dt, inverting exp_se3 (small motions)."""
    D = inverse(A) @ B
    w = log_so3(D[:3, :3])
    theta = float(np.linalg.norm(w))
    k = skew(w)
    V = (
        np.eye(3)
        + (1 - math.cos(theta)) / theta**2 * k
        + (theta - math.sin(theta)) / theta**3 * (k @ k)
    )
    return np.concatenate([np.linalg.solve(V, D[:3, 3]), w]) / dt


@pytest.fixture(scope="module")
def panda_paper() -> ArmCarrier:
    return build_arm_carrier("panda", DESIRED, PAPER_INITIAL)


def test_panda_reaches_the_paper_initial_pose(panda_paper):
    gap_m, gap_rad = _pose_gap(panda_paper.camera_pose(), PAPER_INITIAL)
    assert gap_m < 1e-6 and gap_rad < 1e-6
    lim = panda_paper.arm.limits
    q = panda_paper.q
    assert np.all(q[lim.idx_q] >= lim.lower) and np.all(q[lim.idx_q] <= lim.upper)


def test_board_lies_flat_and_desired_pose_is_reachable(panda_paper):
    wMo = panda_paper.wMo
    assert np.allclose(wMo[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)  # O's z points into the table
    carrier = build_arm_carrier("panda", DESIRED, DESIRED)
    gap_m, gap_rad = _pose_gap(carrier.camera_pose(), DESIRED)
    assert gap_m < 1e-6 and gap_rad < 1e-6


@pytest.mark.parametrize("name", ARM_NAMES)
def test_one_move_follows_the_twist_exactly(name):
    """No saturation: the camera ends at oMc · exp(dt · twist), as the free-flying camera."""
    carrier = build_arm_carrier(name, DESIRED, DESIRED @ make_pose(np.eye(3), [0.02, 0.01, -0.03]))
    oMc = carrier.camera_pose()
    carrier.move(TWIST, DT)
    assert carrier.last_velocity_scale == 1.0
    gap_m, gap_rad = _pose_gap(carrier.camera_pose(), oMc @ exp_se3(DT * TWIST))
    assert gap_m < 1e-6 and gap_rad < 1e-6


def test_velocity_limits_scale_the_twist_but_keep_its_direction(panda_paper):
    carrier = build_arm_carrier("panda", DESIRED, PAPER_INITIAL)
    fast = 20.0 * TWIST
    oMc = carrier.camera_pose()
    q_before = carrier.q
    carrier.move(fast, DT)
    s = carrier.last_velocity_scale
    assert 0.0 < s < 1.0
    qdot = (carrier.q - q_before) / DT
    assert np.all(np.abs(qdot) <= carrier.arm.velocity_limit * (1 + 1e-6))
    realised = _body_twist(oMc, carrier.camera_pose(), DT)
    assert np.allclose(realised, s * fast, atol=1e-6)


def test_hand_eye_error_turns_the_realised_twist():
    """With ΔM = cMĉ the true camera realises Ad(ΔM)·twist: ω' = R ω, v' = R v + t × R ω."""
    rot_deg = np.array([3.0, -2.0, 4.0])
    trans_mm = np.array([5.0, -3.0, 8.0])
    carrier = build_arm_carrier("panda", DESIRED, PAPER_INITIAL, rot_deg, trans_mm)
    R = exp_so3(np.radians(rot_deg))
    t = trans_mm / 1000.0
    oMc = carrier.camera_pose()
    carrier.move(TWIST, DT)
    realised = _body_twist(oMc, carrier.camera_pose(), DT)
    omega = R @ TWIST[3:]
    expected = np.concatenate([R @ TWIST[:3] + np.cross(t, omega), omega])
    assert np.allclose(realised, expected, atol=1e-7)
    assert not np.allclose(realised, TWIST, atol=1e-3)  # the error is really there
    assert np.allclose(carrier.eMc_controller, carrier.eMc @ make_pose(R, t))


def test_scalar_hand_eye_error_lies_along_the_documented_axis():
    err = hand_eye_error(5.0, 2.0)
    assert np.allclose(err.rotation_deg, 5.0 * SCALAR_ERROR_AXIS)
    assert np.allclose(err.translation_mm, 2.0 * SCALAR_ERROR_AXIS)
    assert np.isclose(np.linalg.norm(err.rotation_deg), 5.0)


def test_describe_is_json_ready(panda_paper):
    d = json.loads(json.dumps(panda_paper.describe()))
    assert d["arm"] == "panda"
    assert np.allclose(d["eMc"], load_arm("panda").eMc_default)
    assert d["hand_eye_error"] == {"rotation_deg": [0.0] * 3, "translation_mm": [0.0] * 3}
    assert np.allclose(d["wMo"], panda_paper.wMo)
    assert len(d["q0"]) == 7 and len(panda_paper.joint_names) == 7


def test_holding_a_rotation_ends_at_a_joint_limit_never_beyond():
    """Spinning about the optical axis winds the wrist up to its limit: `joint_limit`."""
    for name in ("panda", "ur5"):
        carrier = build_arm_carrier(name, DESIRED, DESIRED)
        lim = carrier.arm.limits
        spin = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.5])
        with pytest.raises(CarrierStop) as info:
            for _ in range(200):
                carrier.move(spin, DT)
                q = carrier.q[lim.idx_q]
                assert np.all(q >= lim.lower) and np.all(q <= lim.upper)
        assert info.value.status == "joint_limit"
        assert "limit" in info.value.message and "\n" not in info.value.message
        q = carrier.q[lim.idx_q]
        assert np.all(q >= lim.lower) and np.all(q <= lim.upper)


def test_redundancy_moves_a_joint_out_of_its_limit_zone_without_disturbing_the_camera():
    """Panda joint 1 near its upper limit, a twist that plain J⁺ would solve by raising it."""
    arm = load_arm("panda")
    angles = arm.angles(arm.q_home)
    angles[0] = 2.55  # above 2.897 − 0.1·5.79 = 2.318: in ViSP's activation zone
    q = arm.q_from_angles(angles)
    carrier = ArmCarrier(arm, np.eye(4), arm.eMc_default, hand_eye_error(), q, q)
    J = pin.computeFrameJacobian(
        carrier.model, carrier.model.createData(), q, carrier.controller_frame_id, pin.LOCAL
    )
    twist = J[:, 0] * 0.02  # camera motion of joint 1 turning up slowly
    assert (damped_pinv(J).J_pinv @ twist)[0] > 0  # the primary task alone raises joint 1
    oMc = carrier.camera_pose()
    carrier.move(twist, DT)
    assert carrier.q[0] < q[0]  # the secondary task lowered it instead
    gap_m, gap_rad = _pose_gap(carrier.camera_pose(), oMc @ exp_se3(DT * twist))
    assert gap_m < 1e-6 and gap_rad < 1e-6


def test_reset_to_a_new_initial_pose_and_back():
    carrier = build_arm_carrier("panda", DESIRED, PAPER_INITIAL)
    nearer = DESIRED @ make_pose(exp_so3(np.radians([0, 0, 30])), [0.01, 0.05, -0.02])
    carrier.reset_to(nearer)
    assert _pose_gap(carrier.camera_pose(), nearer)[0] < 1e-6
    carrier.move(TWIST, DT)
    carrier.reset()
    assert _pose_gap(carrier.camera_pose(), nearer)[0] < 1e-6
    q_before = carrier.q
    with pytest.raises(UnreachablePose):
        carrier.reset_to(DESIRED @ make_pose(np.eye(3), [0.0, 0.0, -3.0]))
    assert np.array_equal(carrier.q, q_before)  # a failed reset changes nothing


# --- bad input: one clear line each --------------------------------------------------------


def test_unknown_arm():
    with pytest.raises(InputError) as info:
        build_arm_carrier("pa10", DESIRED, PAPER_INITIAL)
    assert "'pa10'" in str(info.value) and "panda" in str(info.value)


def test_non_rigid_hand_eye_transform():
    eMc = np.diag([1.0, 1.0, 1.2, 1.0])
    with pytest.raises(InputError) as info:
        build_arm_carrier("panda", DESIRED, PAPER_INITIAL, eMc=eMc)
    assert str(info.value).startswith("eMc") and "\n" not in str(info.value)


def test_unreachable_initial_pose_says_how_far_ik_got():
    far = DESIRED @ make_pose(np.eye(3), [0.0, 0.0, -2.5])  # 2.5 m back from the board
    with pytest.raises(UnreachablePose) as info:
        build_arm_carrier("ur5", DESIRED, far)
    err = info.value
    assert isinstance(err, ValueError) and err.status == "unreachable"
    assert err.position_error_mm > 500.0
    message = str(err)
    assert "initial camera pose" in message and "mm" in message and "deg" in message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"hand_eye_rotation_error_deg": [1.0, 2.0]}, "hand_eye_rotation_error_deg"),
        ({"hand_eye_rotation_error_deg": 200.0}, "below 180"),
        ({"hand_eye_translation_error_mm": "lots"}, "hand_eye_translation_error_mm"),
        ({"initial_pose": np.eye(3)}, "initial_pose"),
    ],
)
def test_bad_arguments(kwargs, fragment):
    args = {"arm_name": "panda", "desired_pose": DESIRED, "initial_pose": PAPER_INITIAL}
    args.update(kwargs)
    with pytest.raises(InputError, match=fragment):
        build_arm_carrier(**args)


def test_bad_twist_and_dt(panda_paper):
    with pytest.raises(InputError, match="6 finite numbers"):
        panda_paper.move(np.zeros(5), DT)
    with pytest.raises(InputError, match="dt must be a positive"):
        panda_paper.move(np.zeros(6), 0.0)
