"""Robot calibration error: the controller's belief of the hand-eye pose, off by a small motion.

The error ΔM = cMĉ = [exp(θu) | t] is the pose of the believed camera frame ĉ in the true
camera frame c; the controller maps twists through eMĉ = eMc · ΔM, so the true camera realises
Ad(ΔM) · twist instead of the twist (its rotation part turned by exp(θu)).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from vs25.errors import InputError
from vs25.lie import exp_so3, make_pose

# A scalar error is a magnitude along this fixed unit axis (rotation) / direction (translation).
SCALAR_ERROR_AXIS = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)


class HandEyeError(NamedTuple):
    """A hand-eye calibration error, as given (degrees, millimetres) and as a motion."""

    rotation_deg: np.ndarray  # (3,) θu of ΔM's rotation, degrees
    translation_mm: np.ndarray  # (3,) ΔM's translation, millimetres
    cMc_believed: np.ndarray  # (4, 4) ΔM, the believed camera ĉ in c


def _as_vector(value: np.ndarray | float, name: str, unit: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape not in ((), (3,)) or not np.all(np.isfinite(arr)):
        raise InputError(
            f"{name} must be a finite number or 3 finite numbers ({unit}), got {value!r}."
        )
    return float(arr) * SCALAR_ERROR_AXIS if arr.shape == () else arr.copy()


def hand_eye_error(
    rotation_deg: np.ndarray | float = 0.0, translation_mm: np.ndarray | float = 0.0
) -> HandEyeError:
    """ΔM from θu (3,) in degrees and a translation (3,) in mm; a scalar s means s·(1,1,1)/√3."""
    rot = _as_vector(rotation_deg, "hand_eye_rotation_error_deg", "degrees")
    trans = _as_vector(translation_mm, "hand_eye_translation_error_mm", "millimetres")
    if float(np.linalg.norm(rot)) >= 180.0:
        raise InputError(
            f"hand_eye_rotation_error_deg must have a magnitude below 180 degrees, "
            f"got {float(np.linalg.norm(rot)):.1f}."
        )
    delta = make_pose(exp_so3(np.radians(rot)), trans / 1000.0)
    return HandEyeError(rot, trans, delta)
