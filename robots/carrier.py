"""An arm as a camera carrier: the camera twist becomes joint motion through Pinocchio.

The controller maps each twist through its belief of the hand-eye pose (eMĉ, possibly wrong);
the true camera follows the true kinematics (eMc). `build_arm_carrier` places the task in
the arm's workspace and solves inverse kinematics for the initial camera pose.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from robots.arms import Arm, load_arm
from robots.errors import UnreachablePose
from robots.frames import add_camera_frame
from robots.hand_eye import HandEyeError, hand_eye_error
from robots.ik import IKResult, solve_ik_from_seeds
from robots.motion import damped_pinv, joint_limit_avoidance, velocity_scale
from robots.placement import place_target
from vs25.carrier import CarrierStop
from vs25.errors import InputError
from vs25.lie import check_pose, inverse

SUBSTEPS = 4  # Jacobian recomputations per move (plus up to CORRECTIONS Newton corrections)
CORRECTIONS = 2
CORRECTION_TOLERANCE = 1e-10  # |log6| below which a correction is skipped
SINGULAR_SIGMA = 1e-3  # below this smallest singular value damping cannot help: "singular"
VELOCITY_MARGIN = 0.95  # plan each move at this fraction of the URDF velocity limits
TRACKING_TOLERANCE = 0.2  # a move that misses its target by more than this fraction: singular


class ArmCarrier:
    """A CameraCarrier whose camera is a frame of a Pinocchio arm (eye-in-hand).

    Not thread-safe: one caller drives it (the app guards it with its simulation lock).
    """

    def __init__(
        self,
        arm: Arm,
        wMo: np.ndarray,
        eMc: np.ndarray,
        error: HandEyeError,
        q0: np.ndarray,
        q_desired: np.ndarray,
    ) -> None:
        self.arm = arm
        self._wMo = np.array(wMo, dtype=float)
        self._oMw = inverse(self._wMo)
        self._eMc = np.array(eMc, dtype=float)
        self._error = error
        self._eMc_controller = self._eMc @ error.cMc_believed
        self._model = arm.model.copy()
        self._camera_id = add_camera_frame(self._model, arm.flange_frame_id, self._eMc, "camera")
        self._controller_id = add_camera_frame(
            self._model, arm.flange_frame_id, self._eMc_controller, "camera_controller"
        )
        self._data = self._model.createData()
        self._limits = arm.limits
        self._redundant = arm.nv > 6
        self._q_desired = np.array(q_desired, dtype=float)
        self._q0 = np.array(q0, dtype=float)
        self._q = self._q0.copy()
        self.last_velocity_scale = 1.0  # s in (0, 1]: the last move ran at s · twist
        self.last_sigma_min = math.nan  # smallest singular value seen in the last move

    # --- the CameraCarrier protocol -------------------------------------------------------

    def camera_pose(self) -> np.ndarray:
        """oMc (4, 4): the TRUE camera pose in the target frame O."""
        pin.framesForwardKinematics(self._model, self._data, self._q)
        return self._oMw @ self._data.oMf[self._camera_id].homogeneous

    def move(self, twist: np.ndarray, dt: float) -> None:
        """Hold the camera twist (6,) (v, ω in the believed camera frame ĉ) for dt seconds.

        The believed camera ĉ is driven along wMĉ · exp(t · s · twist), t in [0, dt], by
        SUBSTEPS Jacobian steps toward the exact path and Newton corrections at the end;
        s ≤ 1 scales the twist so that no joint exceeds its velocity limit. Raises
        CarrierStop("joint_limit" | "singular") and leaves the arm where it stopped.
        """
        twist = self._check_twist(twist)
        dt = self._check_dt(dt)
        model, data, cid = self._model, self._data, self._controller_id
        q = self._q.copy()
        pin.framesForwardKinematics(model, data, q)
        wMc_start = data.oMf[cid].copy()
        J = pin.computeFrameJacobian(model, data, q, cid, pin.LOCAL)
        inv = self._checked_inverse(J, q)
        s = velocity_scale(inv.J_pinv @ twist, VELOCITY_MARGIN * self.arm.velocity_limit)
        xi = s * twist
        self.last_velocity_scale = s
        self.last_sigma_min = inv.sigma_min
        h = dt / SUBSTEPS
        target = wMc_start
        for i in range(1, SUBSTEPS + 1):
            target = wMc_start * pin.exp6(xi * (i * h))
            q = self._step_toward(q, target, h, avoid=self._redundant)
        for _ in range(CORRECTIONS):
            q = self._step_toward(q, target, h, avoid=False, tolerance=CORRECTION_TOLERANCE)
        self._q = q
        pin.framesForwardKinematics(model, data, q)
        miss = pin.log6(data.oMf[cid].actInv(target)).vector
        moved = dt * xi
        if np.linalg.norm(miss[:3]) > TRACKING_TOLERANCE * np.linalg.norm(moved[:3]) + 1e-4 or (
            np.linalg.norm(miss[3:]) > TRACKING_TOLERANCE * np.linalg.norm(moved[3:]) + 1e-3
        ):
            raise CarrierStop(
                "singular",
                f"The {self.arm.name} cannot follow the camera twist here: it missed the "
                f"step's pose by {1000 * np.linalg.norm(miss[:3]):.1f} mm and "
                f"{math.degrees(np.linalg.norm(miss[3:])):.2f} deg (near a singular "
                f"configuration, smallest singular value {self.last_sigma_min:.3g}).",
            )

    # --- state ----------------------------------------------------------------------------

    @property
    def q(self) -> np.ndarray:
        """(nq,) current joint configuration (a copy; continuous joints are cos/sin pairs)."""
        return self._q.copy()

    @property
    def joint_angles(self) -> np.ndarray:
        """(nv,) one angle (rad) per entry of joint_names."""
        return self.arm.angles(self._q)

    @property
    def q0(self) -> np.ndarray:
        """(nq,) the configuration at the initial camera pose."""
        return self._q0.copy()

    @property
    def q_desired(self) -> np.ndarray:
        """(nq,) a configuration that puts the true camera at the desired pose."""
        return self._q_desired.copy()

    @property
    def joint_names(self) -> list[str]:
        """The actuated joints, in the order of joint_angles (and of Pinocchio's q)."""
        return list(self.arm.joint_names)

    @property
    def wMo(self) -> np.ndarray:
        """(4, 4) the target frame O in the robot world frame."""
        return self._wMo.copy()

    @property
    def eMc(self) -> np.ndarray:
        """(4, 4) the true hand-eye pose (camera in the flange)."""
        return self._eMc.copy()

    @property
    def eMc_controller(self) -> np.ndarray:
        """(4, 4) the hand-eye pose the controller believes, eMc · ΔM."""
        return self._eMc_controller.copy()

    @property
    def model(self) -> pin.Model:
        """This carrier's Pinocchio model (the arm's, plus frames camera, camera_controller)."""
        return self._model

    @property
    def camera_frame_id(self) -> int:
        return self._camera_id

    @property
    def controller_frame_id(self) -> int:
        return self._controller_id

    def world_pose(self, frame: str = "camera") -> np.ndarray:
        """wMf (4, 4) of any frame of the model (e.g. "camera", the flange) at the current q."""
        if not self._model.existFrame(frame):
            raise InputError(f"Unknown frame {frame!r}; try 'camera' or {self.arm.flange!r}.")
        pin.framesForwardKinematics(self._model, self._data, self._q)
        return self._data.oMf[self._model.getFrameId(frame)].homogeneous

    def describe(self) -> dict:
        """JSON-ready summary of the arm set-up, for the resolved scenario of a run."""
        return {
            "arm": self.arm.name,
            "eMc": self._eMc.tolist(),
            "hand_eye_error": {
                "rotation_deg": [float(x) for x in self._error.rotation_deg],
                "translation_mm": [float(x) for x in self._error.translation_mm],
            },
            "wMo": self._wMo.tolist(),
            "q0": self._q0.tolist(),
            "controller_eMc": self._eMc_controller.tolist(),
            "joint_names": list(self.arm.joint_names),
            "q0_angles": self.arm.angles(self._q0).tolist(),
            "q_desired": self._q_desired.tolist(),
            "flange": self.arm.flange,
        }

    def reset(self) -> None:
        """Back to the initial configuration q0."""
        self._q = self._q0.copy()

    def reset_to(self, initial_pose: np.ndarray) -> None:
        """Re-solve IK for a new initial camera pose oMc0 (4, 4) and go there.

        Raises UnreachablePose (and keeps the current state) when IK fails.
        """
        oMc0 = check_pose(initial_pose, "initial_pose")
        result = _solve_camera_ik(
            self.arm,
            self._model,
            self._camera_id,
            self._wMo @ oMc0,
            [self._q0, self._q_desired, self.arm.q_home],
        )
        if not result.converged:
            raise _unreachable(self.arm.name, "initial camera pose", result)
        self._q0 = result.q
        self._q = result.q.copy()

    # --- internals ------------------------------------------------------------------------

    def _checked_inverse(self, J: np.ndarray, q: np.ndarray):
        inv = damped_pinv(J)
        if inv.sigma_min < SINGULAR_SIGMA:
            self._q = q
            raise CarrierStop(
                "singular",
                f"The {self.arm.name}'s camera Jacobian is singular here (smallest singular "
                f"value {inv.sigma_min:.2g} < {SINGULAR_SIGMA:g}); the camera cannot move freely.",
            )
        return inv

    def _step_toward(
        self, q: np.ndarray, target: pin.SE3, h: float, avoid: bool, tolerance: float = 0.0
    ) -> np.ndarray:
        """One sub-step of length h (s): joint motion taking ĉ to `target`, limits checked.

        Returns q unchanged when ĉ is already within `tolerance` (norm of log6) of target.
        """
        model, data, cid = self._model, self._data, self._controller_id
        pin.framesForwardKinematics(model, data, q)
        err = pin.log6(data.oMf[cid].actInv(target)).vector
        if tolerance > 0.0 and float(np.linalg.norm(err)) < tolerance:
            return q
        J = pin.computeFrameJacobian(model, data, q, cid, pin.LOCAL)
        inv = self._checked_inverse(J, q)
        self.last_sigma_min = min(self.last_sigma_min, inv.sigma_min)
        qdot = inv.J_pinv @ (err / h)
        lim = self._limits
        if avoid and lim.idx_q.size:
            qdot += joint_limit_avoidance(
                q[lim.idx_q], qdot, lim.lower, lim.upper, lim.idx_v, inv.null_projector
            )
        s = velocity_scale(qdot, self.arm.velocity_limit)
        q_new = pin.integrate(model, q, qdot * (s * h))
        self._check_limits(q, q_new)
        return q_new

    def _check_limits(self, q: np.ndarray, q_new: np.ndarray) -> None:
        lim = self._limits
        values = q_new[lim.idx_q]
        below = values < lim.lower
        above = values > lim.upper
        if below.any() or above.any():
            self._q = q  # stop before the crossing
            i = int(np.argmax(below | above))
            side, bound = ("lower", lim.lower[i]) if below[i] else ("upper", lim.upper[i])
            raise CarrierStop(
                "joint_limit",
                f"The {self.arm.name}'s joint {lim.names[i]} would cross its {side} limit "
                f"({bound:.3f} rad, at {q[lim.idx_q[i]]:.3f} rad now).",
            )

    @staticmethod
    def _check_twist(twist: np.ndarray) -> np.ndarray:
        try:
            arr = np.asarray(twist, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise InputError(
                f"The camera twist must be 6 finite numbers (v in m/s, ω in rad/s), got {twist!r}."
            )
        return arr

    @staticmethod
    def _check_dt(dt: float) -> float:
        try:
            value = float(dt)
        except (TypeError, ValueError):
            value = math.nan
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"dt must be a positive number of seconds, got {dt!r}.")
        return value


def _solve_camera_ik(
    arm: Arm, model: pin.Model, frame_id: int, wMc: np.ndarray, seeds: list[np.ndarray]
) -> IKResult:
    return solve_ik_from_seeds(model, frame_id, wMc, seeds, arm.limits)


def _unreachable(arm: str, what: str, result: IKResult) -> UnreachablePose:
    return UnreachablePose(
        arm, what, 1000.0 * result.position_error, math.degrees(result.rotation_error)
    )


def build_arm_carrier(
    arm_name: str,
    desired_pose: np.ndarray,
    initial_pose: np.ndarray,
    hand_eye_rotation_error_deg: np.ndarray | float = 0.0,
    hand_eye_translation_error_mm: np.ndarray | float = 0.0,
    eMc: np.ndarray | None = None,
) -> ArmCarrier:
    """An ArmCarrier for `arm_name` with the true camera at initial_pose oMc0 (4, 4).

    The board is placed (wMo) so that the desired pose oMc* (4, 4) is the arm's home camera
    pose; IK then solves oMc* and oMc0. The hand-eye error (θu (3,) degrees, translation (3,)
    mm; scalars lie along (1, 1, 1)/√3) is what the controller gets wrong. eMc (4, 4) is the
    true hand-eye pose, None for the arm's default. Raises InputError, UnreachablePose.
    """
    arm = load_arm(arm_name)
    oMc_star = check_pose(desired_pose, "desired_pose")
    oMc0 = check_pose(initial_pose, "initial_pose")
    eMc_true = arm.eMc_default.copy() if eMc is None else check_pose(eMc, "eMc")
    error = hand_eye_error(hand_eye_rotation_error_deg, hand_eye_translation_error_mm)
    wMo = place_target(arm, eMc_true, oMc_star)
    model = arm.model.copy()
    camera_id = add_camera_frame(model, arm.flange_frame_id, eMc_true, "camera")
    desired = _solve_camera_ik(arm, model, camera_id, wMo @ oMc_star, [arm.q_home])
    if not desired.converged:
        raise _unreachable(arm.name, "desired camera pose", desired)
    initial = _solve_camera_ik(arm, model, camera_id, wMo @ oMc0, [desired.q, arm.q_home])
    if not initial.converged:
        raise _unreachable(arm.name, "initial camera pose", initial)
    return ArmCarrier(arm, wMo, eMc_true, error, initial.q, desired.q)
