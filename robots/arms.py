"""The arms the lab knows: where their example-robot-data models lie, and loading them once.

Each arm is built from the URDF/SRDF files of the `example-robot-data` package through
Pinocchio, with its gripper joints locked, so that every remaining joint is actuated.
"""

from __future__ import annotations

import math
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from vs25.errors import InputError

_DATA_SUBDIR = Path("cmeel.prefix") / "share" / "example-robot-data" / "robots"


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _pose(rotation: np.ndarray, translation: tuple[float, float, float]) -> np.ndarray:
    M = np.eye(4)
    M[:3, :3] = rotation
    M[:3, 3] = translation
    return M


# z1's tool axis is the x-axis of link06 (its last joint rolls about x): the camera's
# optical axis (z) is that x; its x is -z of link06, its y is y of link06.
_Z1_TOOL = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class ArmSpec:
    """Where an arm's files are and how the lab uses it (flange, home posture, camera)."""

    name: str
    urdf: str  # relative to the example-robot-data `robots` folder
    srdf: str | None
    flange: str  # Pinocchio frame the camera is bolted to
    home: tuple[float, ...]  # joint angles (rad) of the actuated joints, camera looking down
    eMc: np.ndarray = field(repr=False)  # default hand-eye pose (4, 4) in the flange
    locked: tuple[tuple[str, float], ...] = ()  # gripper joints and their fixed values
    description: str = ""


ARM_SPECS: dict[str, ArmSpec] = {
    spec.name: spec
    for spec in (
        ArmSpec(
            name="panda",
            urdf="panda_description/urdf/panda.urdf",
            srdf="panda_description/srdf/panda.srdf",
            flange="panda_hand",
            # the SRDF `default` posture, joint 7 turned to the middle of its range
            home=(0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.0),
            eMc=_pose(np.eye(3), (0.05, 0.0, 0.05)),
            locked=(("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)),
            description="Franka Emika Panda, 7 d.o.f. (fingers locked)",
        ),
        ArmSpec(
            name="ur5",
            urdf="ur_description/urdf/ur5_robot.urdf",
            srdf="ur_description/srdf/ur5.srdf",
            flange="tool0",
            home=(0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0),
            eMc=_pose(np.eye(3), (0.05, 0.0, 0.03)),
            description="Universal Robots UR5, 6 d.o.f.",
        ),
        ArmSpec(
            name="ur10",
            urdf="ur_description/urdf/ur10_robot.urdf",
            srdf=None,
            flange="tool0",
            home=(0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0),
            eMc=_pose(np.eye(3), (0.05, 0.0, 0.03)),
            description="Universal Robots UR10, 6 d.o.f.",
        ),
        ArmSpec(
            name="xarm7",
            urdf="xarm_description/urdf/xarm7.urdf",
            srdf="xarm_description/srdf/xarm7.srdf",
            flange="link_eef",
            home=(0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0),
            eMc=_pose(np.eye(3), (0.05, 0.0, 0.03)),
            description="UFactory xArm7, 7 d.o.f.",
        ),
        ArmSpec(
            name="z1",
            urdf="z1_description/urdf/z1.urdf",
            srdf="z1_description/srdf/z1.srdf",
            flange="link06",
            home=(-0.1326, 1.7978, -1.4294, 1.2024, 0.0, -1.7033),
            eMc=_pose(_Z1_TOOL, (0.05, 0.0, 0.04)),
            locked=(("jointGripper", 0.0),),
            description="Unitree Z1, 6 d.o.f. (gripper locked)",
        ),
        ArmSpec(
            name="kinova",
            urdf="kinova_description/robots/kinova.urdf",
            srdf="kinova_description/srdf/kinova.srdf",
            flange="j2s6s200_link_6",
            home=(0.0245, 3.4263, 1.4411, math.pi, 1.9852, 0.0245),
            # the tool points along -z of link 6: turn the camera half a turn about x
            eMc=_pose(_rot_x(math.pi), (0.05, 0.0, -0.04)),
            description="Kinova Jaco2 j2s6s200, 6 d.o.f. (continuous joints 1, 4, 6)",
        ),
    )
}


@dataclass(frozen=True)
class JointLimits:
    """Position limits of the bounded joints, indexed into q (nq,) and into v (nv,).

    Continuous joints (Pinocchio stores them as cos/sin) have no limit and are left out.
    """

    names: tuple[str, ...]
    idx_q: np.ndarray  # (k,) int
    idx_v: np.ndarray  # (k,) int
    lower: np.ndarray  # (k,) rad
    upper: np.ndarray  # (k,) rad


@dataclass(eq=False)
class Arm:
    """A loaded arm: its reduced Pinocchio model and what the lab needs to drive it."""

    name: str
    model: pin.Model = field(repr=False)  # actuated joints only; no camera frame (carriers add it)
    flange_frame_id: int
    flange: str
    joint_names: tuple[str, ...]  # actuated joints, in Pinocchio's order
    q_home: np.ndarray = field(repr=False)  # (nq,) camera looking down, mid-workspace
    eMc_default: np.ndarray = field(repr=False)  # (4, 4) camera in the flange
    limits: JointLimits = field(repr=False)
    velocity_limit: np.ndarray = field(repr=False)  # (nv,) rad/s, from the URDF
    urdf_path: str = ""
    package_dir: str = ""
    full_model: pin.Model = field(repr=False, default=None)  # with the gripper joints
    locked_joint_ids: tuple[int, ...] = ()
    q_full_reference: np.ndarray = field(repr=False, default=None)  # (full nq,)
    description: str = ""
    _geometry: dict = field(default_factory=dict, repr=False)
    _geometry_lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    def q_from_angles(self, angles: np.ndarray) -> np.ndarray:
        """q (nq,) from one angle per actuated joint (continuous joints become cos/sin)."""
        return _q_from_angles(self.model, np.asarray(angles, dtype=float))

    def angles(self, q: np.ndarray) -> np.ndarray:
        """One angle (rad) per actuated joint (nv,), from q (nq,)."""
        out = np.empty(self.model.nv)
        for j in range(1, self.model.njoints):
            jm = self.model.joints[j]
            if jm.nq == 2:
                out[jm.idx_v] = math.atan2(q[jm.idx_q + 1], q[jm.idx_q])
            else:
                out[jm.idx_v] = q[jm.idx_q]
        return out


def data_dir() -> Path:
    """The example-robot-data `robots` folder shipped with the `example-robot-data` wheel."""
    for entry in sys.path:
        candidate = Path(entry or ".") / _DATA_SUBDIR
        if candidate.is_dir():
            return candidate
    raise ImportError(
        "The robot models were not found: install them with `pip install example-robot-data`."
    )


def _q_from_angles(model: pin.Model, angles: np.ndarray) -> np.ndarray:
    q = np.empty(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        a = angles[jm.idx_v]
        if jm.nq == 2:
            q[jm.idx_q : jm.idx_q + 2] = (math.cos(a), math.sin(a))
        else:
            q[jm.idx_q] = a
    return q


def _joint_limits(model: pin.Model) -> JointLimits:
    names, idx_q, idx_v, lower, upper = [], [], [], [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq != 1:
            continue  # continuous joint (cos/sin)
        names.append(model.names[j])
        idx_q.append(jm.idx_q)
        idx_v.append(jm.idx_v)
        lower.append(model.lowerPositionLimit[jm.idx_q])
        upper.append(model.upperPositionLimit[jm.idx_q])
    return JointLimits(
        names=tuple(names),
        idx_q=np.array(idx_q, dtype=int),
        idx_v=np.array(idx_v, dtype=int),
        lower=np.array(lower, dtype=float),
        upper=np.array(upper, dtype=float),
    )


def _build(spec: ArmSpec) -> Arm:
    root = data_dir()
    urdf = root / spec.urdf
    full = pin.buildModelFromUrdf(str(urdf))
    q_ref = pin.neutral(full)
    for joint_name, value in spec.locked:
        q_ref[full.joints[full.getJointId(joint_name)].idx_q] = value
    locked_ids = tuple(full.getJointId(joint_name) for joint_name, _ in spec.locked)
    model = pin.buildReducedModel(full, list(locked_ids), q_ref) if locked_ids else full
    if len(spec.home) != model.nv:
        raise RuntimeError(
            f"{spec.name}: home posture has {len(spec.home)} angles, nv = {model.nv}"
        )
    joint_names = tuple(model.names[j] for j in range(1, model.njoints))
    return Arm(
        name=spec.name,
        model=model,
        flange_frame_id=model.getFrameId(spec.flange),
        flange=spec.flange,
        joint_names=joint_names,
        q_home=_q_from_angles(model, np.array(spec.home, dtype=float)),
        eMc_default=spec.eMc.copy(),
        limits=_joint_limits(model),
        velocity_limit=np.array(model.velocityLimit, dtype=float),
        urdf_path=str(urdf),
        package_dir=str(root.parent.parent),  # resolves package://example-robot-data/...
        full_model=full,
        locked_joint_ids=locked_ids,
        q_full_reference=q_ref,
        description=spec.description,
    )


ARM_NAMES: tuple[str, ...] = tuple(ARM_SPECS)
_CACHE: dict[str, Arm] = {}
_CACHE_LOCK = threading.Lock()


def load_arm(name: str) -> Arm:
    """The arm `name` (one of ARM_NAMES), loaded once per process and shared (do not mutate)."""
    if not isinstance(name, str) or name not in ARM_SPECS:
        raise InputError(f"Unknown arm {name!r}; the available arms are: {', '.join(ARM_NAMES)}.")
    with _CACHE_LOCK:
        arm = _CACHE.get(name)
        if arm is None:
            arm = _CACHE[name] = _build(ARM_SPECS[name])
    return arm
