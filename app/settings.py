"""What the controls say, as plain values, and turning them into a Scenario (and back).

Units are the GUI's: centimetres, degrees, pixels, percent. `scenario_from_settings`
validates through vs25 and raises ValueError with the library's one-line sentence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vs25.lie import exp_so3, log_so3, make_pose
from vs25.presets import load_scenario
from vs25.scenario import Scenario

FREE_CAMERA = "free-flying camera"  # the carrier choice meaning "no arm"
# How the initial-pose rotation sliders read: θu (the paper's) or roll-pitch-yaw (deg).
THETAU, RPY = "θu", "roll-pitch-yaw"
ROTATION_INPUTS = (THETAU, RPY)
RPY_CONVENTION = "R = Rz(yaw)·Ry(pitch)·Rx(roll)"  # fixed axes x, y, z of the goal camera
# A hand–eye error magnitude is applied along this unit axis (robots' scalar convention).
HAND_EYE_AXIS = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)


@dataclass(frozen=True)
class Settings:
    """Every value the lab's controls set (GUI units)."""

    preset: str
    law: str
    carrier: str  # FREE_CAMERA or an arm name
    translation_cm: tuple[float, float, float]  # c*t_c0, the start relative to the goal
    thetau_deg: tuple[float, float, float]  # θu of c*Rc0
    d_star_cm: float  # the controller's d* guess
    gain: float  # λ [1/s]
    dt: float  # sampling period [s]
    focal_error_pct: float  # the controller's f = true f × (1 + pct/100)
    principal_offset_px: tuple[float, float]  # the controller's (cx, cy) − the true ones
    hand_eye_rotation_deg: float  # magnitude, along (1, 1, 1)/√3
    hand_eye_translation_mm: float  # magnitude, along (1, 1, 1)/√3
    noise_px: float  # σ of the Gaussian pixel noise
    measurement: str = "ideal"  # "ideal" projected points or "image" (rendered, extracted)
    blur_px: float = 0.0  # σ of the rendered image's Gaussian blur [px]
    intensity_noise: float = 0.0  # σ of the rendered image's Gaussian noise [grey levels]
    outlier_marks: int = 0  # marks replaced by wrong positions in every image
    estimator: str = "linear"  # homography estimator: linear, dlt, ransac

    def with_changes(self, **changes: object) -> Settings:
        return replace(self, **changes)


def rotation_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) · Ry(pitch) · Rx(roll) for rpy = (roll, pitch, yaw) [rad]: roll about x
    first, then pitch about y, then yaw about z, all fixed axes (ViSP's vpRxyzVector is the
    other order, Rx · Ry · Rz)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def rpy_from_rotation(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) [rad] with R = Rz(yaw) · Ry(pitch) · Rx(roll): roll and yaw in
    (−π, π], pitch in [−π/2, π/2]; at pitch = ±π/2 (gimbal lock) yaw = 0."""
    R = np.asarray(R, dtype=float)
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    if cp < 1e-9:
        return np.array([math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def rpy_deg_from_thetau_deg(thetau_deg) -> tuple[float, float, float]:
    """The roll-pitch-yaw angles (deg, RPY_CONVENTION) of the rotation θu (deg)."""
    rpy = rpy_from_rotation(exp_so3(np.radians(np.asarray(thetau_deg, dtype=float))))
    return tuple(float(a) for a in np.degrees(rpy))


def thetau_deg_from_rpy_deg(rpy_deg) -> tuple[float, float, float]:
    """θu (deg) of the rotation given by its roll-pitch-yaw angles (deg, RPY_CONVENTION)."""
    R = rotation_from_rpy(np.radians(np.asarray(rpy_deg, dtype=float)))
    return tuple(float(a) for a in np.degrees(log_so3(R)))


def thetau_deg_from_rotation_input(values, rotation_as: str) -> tuple[float, float, float]:
    """θu (deg) from the three rotation sliders' values read as rotation_as (ROTATION_INPUTS)."""
    if rotation_as == RPY:
        return thetau_deg_from_rpy_deg(values)
    if rotation_as != THETAU:
        raise ValueError(f"rotation input must be one of {ROTATION_INPUTS}, got {rotation_as!r}.")
    return tuple(float(v) for v in values)


def rotation_input_from_thetau_deg(thetau_deg, rotation_as: str) -> tuple[float, float, float]:
    """The three rotation sliders' values, read as rotation_as, for the rotation θu (deg)."""
    if rotation_as == RPY:
        return rpy_deg_from_thetau_deg(thetau_deg)
    if rotation_as != THETAU:
        raise ValueError(f"rotation input must be one of {ROTATION_INPUTS}, got {rotation_as!r}.")
    return tuple(float(v) for v in thetau_deg)


def preset_scenario(preset: str, carrier: str | None = None) -> Scenario:
    """The preset's scenario, carried by `carrier` (an arm name, FREE_CAMERA or None: the
    preset's own)."""
    overrides: dict = {}
    if carrier is not None:
        overrides["robot"] = None if carrier == FREE_CAMERA else carrier
    return load_scenario(preset, overrides)


def settings_from_scenario(s: Scenario, preset: str) -> Settings:
    """The control values that reproduce scenario s."""
    cdMc0 = s.initial_in_desired
    cam, ctl = s.camera, s.controller_camera
    return Settings(
        preset=preset,
        law=s.law,
        carrier=s.robot or FREE_CAMERA,
        translation_cm=tuple(round(float(x) * 100.0, 2) for x in cdMc0[:3, 3]),
        thetau_deg=tuple(round(float(x), 2) for x in np.degrees(log_so3(cdMc0[:3, :3]))),
        d_star_cm=round(s.d_star_guess * 100.0, 2),
        gain=s.gain,
        dt=s.dt,
        focal_error_pct=round((ctl.fx / cam.fx - 1.0) * 100.0, 2),
        principal_offset_px=(round(ctl.cx - cam.cx, 2), round(ctl.cy - cam.cy, 2)),
        hand_eye_rotation_deg=round(float(np.linalg.norm(s.hand_eye_rotation_error_deg)), 2),
        hand_eye_translation_mm=round(float(np.linalg.norm(s.hand_eye_translation_error_mm)), 2),
        noise_px=s.noise_px,
        measurement=s.measurement,
        blur_px=s.blur_px,
        intensity_noise=s.intensity_noise,
        outlier_marks=round(s.outlier_fraction * len(s.target_points)),
        estimator=s.estimator,
    )


def initial_pose_from_settings(desired_pose: np.ndarray, st: Settings) -> np.ndarray:
    """oMc0 (4, 4) = oMc* · c*Mc0, c*Mc0 from the translation (cm) and θu (deg) controls."""
    cdMc0 = make_pose(exp_so3(np.radians(st.thetau_deg)), np.asarray(st.translation_cm) / 100.0)
    return desired_pose @ cdMc0


def scenario_from_settings(base: Scenario, st: Settings) -> Scenario:
    """base with every control's value applied, validated (ValueError on a bad value)."""
    if st.focal_error_pct <= -100.0:
        raise ValueError(f"focal error must be > -100 %, got {st.focal_error_pct:g} %.")
    n = len(base.target_points)
    if not 0 <= st.outlier_marks <= n - 1:
        raise ValueError(
            f"outlier marks must be between 0 and {n - 1} (the reference point is spared), "
            f"got {st.outlier_marks}."
        )
    return base.with_changes(
        law=st.law,
        robot=None if st.carrier == FREE_CAMERA else st.carrier,
        initial_pose=initial_pose_from_settings(base.desired_pose, st),
        d_star_guess=st.d_star_cm / 100.0,
        gain=float(st.gain),
        dt=float(st.dt),
        controller_camera=base.camera.miscalibrated(
            1.0 + st.focal_error_pct / 100.0, st.principal_offset_px
        ),
        hand_eye_rotation_error_deg=tuple(
            float(x) for x in st.hand_eye_rotation_deg * HAND_EYE_AXIS
        ),
        hand_eye_translation_error_mm=tuple(
            float(x) for x in st.hand_eye_translation_mm * HAND_EYE_AXIS
        ),
        noise_px=float(st.noise_px),
        measurement=st.measurement,
        blur_px=float(st.blur_px),
        intensity_noise=float(st.intensity_noise),
        outlier_fraction=st.outlier_marks / n,
        estimator=st.estimator,
    )


def calibration_summary(s: Scenario) -> str:
    """What the controller believes versus the truth, as one markdown paragraph."""
    cam, ctl = s.camera, s.controller_camera
    lines = [
        f"f: true **{cam.fx:.0f}** px, believed **{ctl.fx:.0f}** px",
        f"(cx, cy): true **({cam.cx:.0f}, {cam.cy:.0f})**, believed "
        f"**({ctl.cx:.0f}, {ctl.cy:.0f})** px",
        f"d*: true **{_true_d_star(s) * 100:.1f}** cm, believed **{s.d_star_guess * 100:.1f}** cm",
    ]
    if s.robot is not None:
        rot = float(np.linalg.norm(s.hand_eye_rotation_error_deg))
        tr = float(np.linalg.norm(s.hand_eye_translation_error_mm))
        lines.append(f"hand–eye: believed frame off by **{rot:.1f}°** and **{tr:.1f} mm**")
    return "  \n".join(lines)


def _true_d_star(s: Scenario) -> float:
    """The distance (m) from the desired camera centre to the board plane."""
    return abs(float(s.desired_pose[2, 3]))
