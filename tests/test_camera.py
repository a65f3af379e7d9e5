"""The pinhole model against OpenCV's projectPoints; calibration error; seeded noise."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vs25.camera import Intrinsics, add_pixel_noise, project
from vs25.errors import InputError
from vs25.lie import inverse


def test_projection_matches_opencv(paper) -> None:
    cam = paper.camera
    cMo = inverse(paper.initial_pose)
    rvec = cv2.Rodrigues(cMo[:3, :3])[0]
    expected, _ = cv2.projectPoints(paper.target_points, rvec, cMo[:3, 3], cam.K, None)
    proj = project(cam, paper.initial_pose, paper.target_points)
    assert np.allclose(proj.pixels_px, expected.reshape(-1, 2), atol=1e-9)
    X = (cMo[:3, :3] @ paper.target_points.T).T + cMo[:3, 3]
    assert np.allclose(proj.depths, X[:, 2])


def test_normalised_round_trip_and_visibility() -> None:
    cam = Intrinsics(800, 700, 320, 240, 640, 480)
    px = np.array([[0.0, 0.0], [639.9, 479.9], [640.0, 10.0], [-0.1, 10.0]])
    assert np.allclose(cam.to_pixels(cam.to_normalised(px)), px)
    assert cam.inside(px).tolist() == [True, True, False, False]


def test_miscalibration_changes_only_the_belief() -> None:
    cam = Intrinsics(800, 800, 320, 240, 640, 480)
    wrong = cam.miscalibrated(1.2, (20, -10))
    assert (wrong.fx, wrong.fy, wrong.cx, wrong.cy) == (960, 960, 340, 230)
    assert (cam.fx, cam.cx) == (800, 320)


@pytest.mark.parametrize("key", ["fx", "fy", "width", "height"])
def test_intrinsics_must_be_positive(key: str) -> None:
    values = {"fx": 800, "fy": 800, "cx": 320, "cy": 240, "width": 640, "height": 480}
    values[key] = 0
    with pytest.raises(InputError, match=f"camera.{key} must be > 0"):
        Intrinsics(**values)


def test_noise_is_seeded() -> None:
    px = np.zeros((7, 2))
    a = add_pixel_noise(px, 0.5, np.random.default_rng(3))
    b = add_pixel_noise(px, 0.5, np.random.default_rng(3))
    assert np.array_equal(a, b)
    assert 0.2 < a.std() < 0.8
