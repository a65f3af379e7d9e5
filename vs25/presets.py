"""Built-in scenarios, and resolving a name or file (plus overrides) into a Scenario.

Every preset is a set of changes to `paper`, the experiment of §5 as this project reads it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vs25.errors import InputError
from vs25.lie import exp_so3, inverse, make_pose
from vs25.scenario import ALTERNATIVES, Scenario, from_dict, merge, read_file, set_key

PAPER_BOARD = [
    [0.0, 0.0, 0.0],
    [-0.040, -0.030, 0.0],
    [0.035, -0.035, 0.0],
    [0.050, 0.020, 0.0],
    [-0.015, 0.040, 0.0],
    [-0.050, 0.015, 0.0],
    [0.020, 0.045, 0.0],
]

# c*Mo = [I | (0.004, −0.003, 0.200)]: fronto-parallel at 20 cm, so oMc* is its inverse.
PAPER_DESIRED_POSE = inverse(make_pose(np.eye(3), [0.004, -0.003, 0.200]))


def _look_at(eye: np.ndarray, target: np.ndarray, roll_deg: float = 0.0) -> np.ndarray:
    """oMc of a camera at eye (3,) in O whose optical axis passes through target (3,)."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)  # the image's x axis stays level with O's x
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z]) @ exp_so3(np.array([0.0, 0.0, np.radians(roll_deg)]))
    return make_pose(R, eye)


_TURN_AND_BACK = {"translation": [0.0, 0.0, -0.10], "thetau_deg": [0.0, 0.0, 120.0]}

DEFAULTS: dict[str, Any] = {
    "name": "paper",
    "description": "The experiment of §5: a 96° turn and 24 cm shift from the goal.",
    "law": "2.5d",
    "dt": 0.1,
    "gain": 1.0,
    "max_iterations": 1000,
    "stop_px": 0.5,
    "d_star_guess": 0.20,
    "reference_point": "auto",
    "camera": {"fx": 800.0, "fy": 800.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480},
    "calibration_error": {"focal_percent": 0.0, "principal_offset_px": [0.0, 0.0]},
    "target_points": PAPER_BOARD,
    "desired_pose": PAPER_DESIRED_POSE.tolist(),
    "initial_pose_in_desired": {
        "translation": [-0.038, 0.236, -0.059],
        "thetau_deg": [28.1, -34.0, 96.1],
    },
    "noise_px": 0.0,
    "seed": 0,
    "estimator": "linear",
    "depth_feature": "r",
    "ibvs_matrix": "desired",
    "robot": None,
    "hand_eye_rotation_error_deg": [0.0, 0.0, 0.0],
    "hand_eye_translation_error_mm": [0.0, 0.0, 0.0],
    "measurement": "ideal",
    "mark_radius": 0.006,
    "blur_px": 0.0,
    "intensity_noise": 0.0,
    "outlier_fraction": 0.0,
}

PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "paper-coarse-calibration": {
        "description": "The paper's task, the controller believing f 20 % too long and "
        "the principal point 20 px off: 2½-D does not care much.",
        "calibration_error": {"focal_percent": 20.0, "principal_offset_px": [20.0, 20.0]},
    },
    "rotation-180": {
        "description": "A half turn about the optical axis: IBVS lunges forward with "
        "L(s*)⁺, retreats to infinity with L(s)⁺, is singular with their mean; 2½-D turns.",
        "initial_pose_in_desired": {"translation": [0, 0, 0], "thetau_deg": [0, 0, 180.0]},
    },
    "large-translation": {
        "description": "Far back and off to the side, looking at the board at 45°: the "
        "straight-line PBVS and the 2½-D paths differ from IBVS's.",
        "initial_pose": _look_at(
            np.array([0.25, -0.05, -0.35]), np.array([0.0, 0.0, 0.0]), 20.0
        ).tolist(),
    },
    "dstar-guess-far": {
        "description": "A 120° turn while backing off 10 cm, d* guessed at 60 cm (3× the "
        "truth): 2½-D still converges, the translation faster and the image path bent.",
        "initial_pose_in_desired": _TURN_AND_BACK,
        "d_star_guess": 0.60,
    },
    "dstar-guess-near": {
        "description": "The same turn with d* guessed at 6 cm (0.3× the truth): 2½-D "
        "converges three times slower, IBVS with the same guess too.",
        "initial_pose_in_desired": _TURN_AND_BACK,
        "d_star_guess": 0.06,
    },
    "near-goal": {
        "description": "A small displacement, where IBVS works too: compare the three laws.",
        "initial_pose_in_desired": {
            "translation": [0.01, 0.01, -0.05],
            "thetau_deg": [3.0, 3.0, 10.0],
        },
    },
}


def scenario_names() -> list[str]:
    return list(PRESETS)


def load_scenario(name_or_file: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """A preset by name or a JSON/TOML file, with `overrides` (dotted keys allowed) on top."""
    key = str(name_or_file)
    if key in PRESETS:
        given = dict(PRESETS[key], name=key)
    elif key.endswith((".json", ".toml")) or Path(key).exists():
        given = read_file(key)
    else:
        raise InputError(
            f"unknown scenario {key!r}: use a file (.json, .toml) or one of {', '.join(PRESETS)}."
        )
    unknown = set(given) - set(DEFAULTS) - {"initial_pose", "controller_camera"}
    if unknown:
        raise InputError(
            f"unknown scenario key {sorted(unknown)[0]!r}; valid keys are "
            f"{', '.join(sorted(set(DEFAULTS) | {'initial_pose', 'controller_camera'}))}."
        )
    for dotted, value in (overrides or {}).items():
        top = dotted.split(".")[0]
        if top not in DEFAULTS and top not in ("initial_pose", "controller_camera"):
            raise InputError(f"--set: unknown scenario key {top!r}.")
        if "." in dotted and top not in given:
            given[top] = merge(DEFAULTS, given).get(top)
        for group in ALTERNATIVES:
            if top in group:
                given = {k: v for k, v in given.items() if k == top or k not in group}
        given = set_key(given, dotted, value) if "." in dotted else dict(given, **{dotted: value})
    return from_dict(merge(DEFAULTS, given))
