"""A servoing task, fully resolved: cameras, board, poses, law and its settings.

Scenarios come from a built-in preset or a JSON/TOML file whose keys follow the run
contract (CONVENTIONS.md); keys left out take the `paper` defaults. Every value is
checked here, with a one-line error naming the key and its valid range.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from vs25.camera import Intrinsics, project
from vs25.control import DEPTH_FEATURES, IBVS_MATRICES, LAWS
from vs25.errors import DegenerateInput, InputError
from vs25.homography import ESTIMATORS, check_point_configuration
from vs25.lie import check_pose, exp_so3, inverse, log_so3, make_pose
from vs25.render import check_marks

MEASUREMENTS = ("ideal", "image")

# Alternative spellings of one input: giving any of a group in a file replaces the others.
ALTERNATIVES = (
    ("initial_pose", "initial_pose_in_desired"),
    ("controller_camera", "calibration_error"),
)


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs; poses are oMc (4, 4), target_points (n, 3) in O (z = 0)."""

    name: str
    camera: Intrinsics
    controller_camera: Intrinsics
    target_points: np.ndarray
    desired_pose: np.ndarray
    initial_pose: np.ndarray
    law: str = "2.5d"
    dt: float = 0.1  # [s]
    gain: float = 1.0  # [1/s]
    max_iterations: int = 1000
    stop_px: float = 0.5
    d_star_guess: float = 0.2  # [m]
    reference_point: int = 0
    noise_px: float = 0.0
    seed: int = 0
    estimator: str = "linear"
    depth_feature: str = "r"
    ibvs_matrix: str = "desired"
    robot: str | None = None
    hand_eye_rotation_error_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hand_eye_translation_error_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    measurement: str = "ideal"  # "ideal" projected points or "image" (rendered, extracted)
    mark_radius: float = 0.006  # [m] radius of the round marks (image measurement)
    blur_px: float = 0.0  # [px] σ of the Gaussian blur of the rendered image
    intensity_noise: float = 0.0  # [grey levels] σ of the image's Gaussian noise
    outlier_fraction: float = 0.0  # share of the marks replaced by wrong positions per image
    description: str = field(default="", compare=False)

    @property
    def desired_in_target(self) -> np.ndarray:
        """c*Mo (4, 4)."""
        return inverse(self.desired_pose)

    @property
    def initial_in_desired(self) -> np.ndarray:
        """c*Mc0 (4, 4): the displacement the servo has to undo."""
        return inverse(self.desired_pose) @ self.initial_pose

    def with_changes(self, **changes: Any) -> Scenario:
        """A copy with some fields replaced, validated again."""
        return validate(replace(self, **changes))

    def to_dict(self) -> dict:
        """The resolved scenario in the run contract's shape (JSON-ready)."""
        return {
            "name": self.name,
            "description": self.description,
            "law": self.law,
            "dt": self.dt,
            "gain": self.gain,
            "max_iterations": self.max_iterations,
            "stop_px": self.stop_px,
            "d_star_guess": self.d_star_guess,
            "reference_point": self.reference_point,
            "camera": self.camera.to_dict(),
            "controller_camera": self.controller_camera.to_dict(),
            "target_points": self.target_points.tolist(),
            "desired_pose": self.desired_pose.tolist(),
            "initial_pose": self.initial_pose.tolist(),
            "noise_px": self.noise_px,
            "seed": self.seed,
            "estimator": self.estimator,
            "depth_feature": self.depth_feature,
            "ibvs_matrix": self.ibvs_matrix,
            "robot": self.robot,
            "hand_eye_rotation_error_deg": list(self.hand_eye_rotation_error_deg),
            "hand_eye_translation_error_mm": list(self.hand_eye_translation_error_mm),
            "measurement": self.measurement,
            "mark_radius": self.mark_radius,
            "blur_px": self.blur_px,
            "intensity_noise": self.intensity_noise,
            "outlier_fraction": self.outlier_fraction,
        }


def pose_from_spec(spec: Any, key: str) -> np.ndarray:
    """A pose from a 4x4 nested list or {"translation": [3], "thetau_deg": [3]}."""
    if isinstance(spec, dict):
        unknown = set(spec) - {"translation", "thetau_deg"}
        if unknown:
            raise InputError(
                f"{key}: unknown keys {sorted(unknown)}; use 'translation' (m) and 'thetau_deg'."
            )
        t = _vector(spec.get("translation", [0, 0, 0]), f"{key}.translation", 3)
        w = _vector(spec.get("thetau_deg", [0, 0, 0]), f"{key}.thetau_deg", 3)
        return make_pose(exp_so3(np.radians(w)), t)
    return check_pose(_array(spec, key), key)


def pose_to_spec(M: np.ndarray) -> dict:
    """{"translation", "thetau_deg"} of a pose, the friendly form of pose_from_spec."""
    return {
        "translation": M[:3, 3].tolist(),
        "thetau_deg": np.degrees(log_so3(M[:3, :3])).tolist(),
    }


def _array(value: Any, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{key} must be numbers, got {value!r}.") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{key} contains NaN or infinite values.")
    return arr


def _vector(value: Any, key: str, size: int) -> np.ndarray:
    arr = _array(value, key)
    if arr.shape == ():
        raise InputError(f"{key} must be a list of {size} numbers, got a single number.")
    if arr.shape != (size,):
        raise InputError(f"{key} must be a list of {size} numbers, got shape {arr.shape}.")
    return arr


def _number(d: dict, key: str, *, low: float | None = None, strict: bool = True) -> float:
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{key} must be a number, got {value!r}.")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{key} must be a finite number, got {value}.")
    if low is not None and (value <= low if strict else value < low):
        raise InputError(f"{key} must be {'>' if strict else '≥'} {low:g}, got {value:g}.")
    return value


def _integer(d: dict, key: str, low: int) -> int:
    value = d[key]
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{key} must be a whole number, got {value!r}.")
    if value < low:
        raise InputError(f"{key} must be ≥ {low}, got {value}.")
    return value


def _choice(d: dict, key: str, choices: tuple[str, ...]) -> str:
    value = d[key]
    if value not in choices:
        raise InputError(f"{key} must be one of {', '.join(choices)}; got {value!r}.")
    return value


def _intrinsics(value: Any, key: str) -> Intrinsics:
    if not isinstance(value, dict):
        raise InputError(f"{key} must be a table with fx, fy, cx, cy, width, height.")
    missing = {"fx", "fy", "cx", "cy", "width", "height"} - set(value)
    if missing:
        raise InputError(f"{key} is missing {', '.join(sorted(missing))}.")
    try:
        return Intrinsics(**{k: value[k] for k in ("fx", "fy", "cx", "cy", "width", "height")})
    except InputError as exc:
        raise InputError(str(exc).replace("camera.", f"{key}.")) from None


def _controller_camera(d: dict, camera: Intrinsics) -> Intrinsics:
    if "controller_camera" in d:
        return _intrinsics(d["controller_camera"], "controller_camera")
    err = d.get("calibration_error") or {}
    if not isinstance(err, dict):
        raise InputError("calibration_error must be a table: focal_percent, principal_offset_px.")
    unknown = set(err) - {"focal_percent", "principal_offset_px"}
    if unknown:
        raise InputError(
            f"calibration_error: unknown keys {sorted(unknown)}; "
            "use focal_percent and principal_offset_px."
        )
    pct = _number(
        {"calibration_error.focal_percent": err.get("focal_percent", 0.0)},
        "calibration_error.focal_percent",
    )
    if pct <= -100.0:
        raise InputError(f"calibration_error.focal_percent must be > -100, got {pct:g}.")
    off = _vector(
        err.get("principal_offset_px", [0.0, 0.0]), "calibration_error.principal_offset_px", 2
    )
    return camera.miscalibrated(1.0 + pct / 100.0, (float(off[0]), float(off[1])))


def from_dict(d: dict) -> Scenario:
    """A validated Scenario from a complete mapping (defaults already merged in)."""
    camera = _intrinsics(d["camera"], "camera")
    points = _array(d["target_points"], "target_points")
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(
            f"target_points must be a list of [x, y, z] points, got shape {points.shape}."
        )
    desired = pose_from_spec(d["desired_pose"], "desired_pose")
    if "initial_pose" in d:
        initial = pose_from_spec(d["initial_pose"], "initial_pose")
    else:
        initial = desired @ pose_from_spec(d["initial_pose_in_desired"], "initial_pose_in_desired")
    robot = d.get("robot")
    if robot is not None and not isinstance(robot, str):
        raise InputError(f"robot must be an arm name or null, got {robot!r}.")
    scenario = Scenario(
        name=str(d.get("name", "custom")),
        description=str(d.get("description", "")),
        camera=camera,
        controller_camera=_controller_camera(d, camera),
        target_points=points,
        desired_pose=desired,
        initial_pose=initial,
        law=_choice(d, "law", LAWS),
        dt=_number(d, "dt", low=0.0),
        gain=_number(d, "gain", low=0.0),
        max_iterations=_integer(d, "max_iterations", 1),
        stop_px=_number(d, "stop_px", low=0.0),
        d_star_guess=_number(d, "d_star_guess", low=0.0),
        reference_point=-1
        if d.get("reference_point") in (None, "auto")
        else _integer(d, "reference_point", 0),
        noise_px=_number(d, "noise_px", low=0.0, strict=False),
        seed=_integer(d, "seed", 0),
        estimator=_choice(d, "estimator", ESTIMATORS),
        depth_feature=_choice(d, "depth_feature", DEPTH_FEATURES),
        ibvs_matrix=_choice(d, "ibvs_matrix", IBVS_MATRICES),
        robot=robot,
        hand_eye_rotation_error_deg=tuple(
            _vector(
                d.get("hand_eye_rotation_error_deg", [0, 0, 0]), "hand_eye_rotation_error_deg", 3
            )
        ),
        hand_eye_translation_error_mm=tuple(
            _vector(
                d.get("hand_eye_translation_error_mm", [0, 0, 0]),
                "hand_eye_translation_error_mm",
                3,
            )
        ),
        measurement=_choice(d, "measurement", MEASUREMENTS) if "measurement" in d else "ideal",
        mark_radius=_number(d, "mark_radius", low=0.0) if "mark_radius" in d else 0.006,
        blur_px=_optional(d, "blur_px"),
        intensity_noise=_optional(d, "intensity_noise"),
        outlier_fraction=_fraction(d, "outlier_fraction"),
    )
    return validate(scenario)


def _optional(d: dict, key: str) -> float:
    """A number ≥ 0 that defaults to 0 when the key is left out."""
    return _number(d, key, low=0.0, strict=False) if key in d else 0.0


def _fraction(d: dict, key: str) -> float:
    value = _optional(d, key)
    if value >= 1.0:
        raise InputError(f"{key} must be in [0, 1), got {value:g}.")
    return value


def validate(s: Scenario) -> Scenario:
    """Check the geometry (planar, non-degenerate board; both cameras see every point)
    and resolve an automatic reference point. Returns the checked scenario."""
    pts = s.target_points
    if len(pts) < 4:
        raise InputError(f"target_points: the homography needs at least 4 points, got {len(pts)}.")
    if float(np.abs(pts[:, 2]).max()) > 1e-9:
        j = int(np.argmax(np.abs(pts[:, 2])))
        raise InputError(
            f"target_points must lie in the board plane z = 0 (point {j} has z = {pts[j, 2]:g})."
        )
    try:
        check_point_configuration(pts[:, :2], "target_points")
    except DegenerateInput as exc:
        raise InputError(str(exc)) from None
    for key, pose in (("desired_pose", s.desired_pose), ("initial_pose", s.initial_pose)):
        check_pose(pose, key)
        _check_sees_board(s.camera, pose, pts, key)
    if np.sign(s.desired_pose[2, 3]) != np.sign(s.initial_pose[2, 3]):
        raise InputError("initial_pose: the camera starts behind the target plane.")
    if s.measurement not in MEASUREMENTS:
        raise InputError(
            f"measurement must be one of {', '.join(MEASUREMENTS)}; got {s.measurement!r}."
        )
    for key in ("mark_radius", "blur_px", "intensity_noise", "outlier_fraction"):
        value = getattr(s, key)
        if not (math.isfinite(value) and value >= 0.0):
            raise InputError(f"{key} must be a finite number ≥ 0, got {value!r}.")
    if not s.mark_radius > 0.0:
        raise InputError(f"mark_radius must be > 0 (metres), got {s.mark_radius:g}.")
    if not s.outlier_fraction < 1.0:
        raise InputError(f"outlier_fraction must be in [0, 1), got {s.outlier_fraction:g}.")
    if s.measurement == "image":
        check_marks(pts[:, :2], s.mark_radius)
    n = len(pts)
    ref = s.reference_point
    if ref == -1:
        desired_px = project(s.camera, s.desired_pose, pts).pixels_px
        centre = np.array([s.camera.width / 2.0, s.camera.height / 2.0])
        ref = int(np.argmin(((desired_px - centre) ** 2).sum(axis=1)))
    elif not 0 <= ref < n:
        raise InputError(f"reference_point must be in [0, {n - 1}] or 'auto', got {ref}.")
    return replace(s, reference_point=ref) if ref != s.reference_point else s


def _check_sees_board(camera: Intrinsics, oMc: np.ndarray, pts: np.ndarray, key: str) -> None:
    if abs(oMc[2, 3]) < 1e-9:
        raise InputError(f"{key}: the camera centre lies in the target plane.")
    proj = project(camera, oMc, pts)
    for j in range(len(pts)):
        if proj.depths[j] <= 0.0:
            raise InputError(f"{key}: target point {j} is behind the camera.")
        if not camera.inside(proj.pixels_px[j : j + 1])[0]:
            u, v = proj.pixels_px[j]
            raise InputError(
                f"{key}: target point {j} is outside the image (u = {u:.0f}, v = {v:.0f} px; "
                f"the image is {camera.width} × {camera.height})."
            )


def merge(defaults: dict, overrides: dict) -> dict:
    """defaults updated by overrides; an override of one spelling of an input drops the
    defaults' other spellings (e.g. initial_pose replaces initial_pose_in_desired)."""
    out = dict(defaults)
    for group in ALTERNATIVES:
        given = [k for k in group if k in overrides]
        if given:
            for k in group:
                out.pop(k, None)
    out.update(overrides)
    return out


def set_key(d: dict, dotted: str, value: Any) -> dict:
    """A copy of d with d[a][b]... = value for dotted = "a.b..." (for --set key=value)."""
    out = json.loads(json.dumps(d))
    keys = dotted.split(".")
    node = out
    for k in keys[:-1]:
        if not isinstance(node.get(k), dict):
            node[k] = {}
        node = node[k]
    node[keys[-1]] = value
    return out


def read_file(path: str | Path) -> dict:
    """The mapping in a JSON or TOML scenario file; a clear error if it cannot be read."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"scenario file not found: {p}")
    text = p.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text) if p.suffix.lower() == ".toml" else json.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(
            f"{p.name} is not valid {p.suffix.lstrip('.').upper() or 'JSON'}: {exc}"
        ) from None
    if not isinstance(data, dict):
        raise InputError(f"{p.name} must hold a table of scenario keys at its top level.")
    if isinstance(data.get("scenario"), dict):  # a run.json: replay its scenario
        data = data["scenario"]
    data.setdefault("name", p.stem)
    return data
