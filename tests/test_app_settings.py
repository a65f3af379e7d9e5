"""Controls ↔ scenario: the GUI's values reproduce a preset, and bad values are refused."""

from __future__ import annotations

import numpy as np
import pytest

from app.settings import (
    FREE_CAMERA,
    calibration_summary,
    preset_scenario,
    scenario_from_settings,
    settings_from_scenario,
)
from vs25.presets import PRESETS


@pytest.mark.parametrize("name", list(PRESETS))
def test_settings_reproduce_every_preset(name):
    base = preset_scenario(name, FREE_CAMERA)
    st = settings_from_scenario(base, name)
    again = scenario_from_settings(base, st)
    # the controls round to 0.01 cm and 0.01 deg
    assert np.allclose(again.initial_pose, base.initial_pose, atol=5e-4)
    assert again.controller_camera == base.controller_camera
    assert again.gain == base.gain and again.dt == base.dt and again.law == base.law
    assert again.d_star_guess == pytest.approx(base.d_star_guess)


def test_paper_controls_read_like_the_paper(paper):
    st = settings_from_scenario(paper, "paper")
    assert st.translation_cm == pytest.approx((-3.8, 23.6, -5.9))
    assert st.thetau_deg == pytest.approx((28.1, -34.0, 96.1))
    assert st.d_star_cm == pytest.approx(20.0) and st.carrier == FREE_CAMERA


def test_calibration_errors_reach_the_controller(paper):
    st = settings_from_scenario(paper, "paper").with_changes(
        focal_error_pct=20.0, principal_offset_px=(20.0, -10.0), noise_px=0.5
    )
    s = scenario_from_settings(paper, st)
    assert s.controller_camera.fx == pytest.approx(960.0)
    assert (s.controller_camera.cx, s.controller_camera.cy) == pytest.approx((340.0, 230.0))
    assert s.camera == paper.camera and s.noise_px == 0.5
    assert "believed **960** px" in calibration_summary(s)


def test_hand_eye_magnitudes_lie_along_the_diagonal(paper):
    st = settings_from_scenario(paper, "paper").with_changes(
        carrier="panda", hand_eye_rotation_deg=3.0, hand_eye_translation_mm=6.0
    )
    s = scenario_from_settings(paper, st)
    assert s.robot == "panda"
    assert np.linalg.norm(s.hand_eye_rotation_error_deg) == pytest.approx(3.0)
    assert np.allclose(s.hand_eye_translation_error_mm, 6.0 / np.sqrt(3.0))


@pytest.mark.parametrize(
    "change",
    [
        {"translation_cm": (0.0, 0.0, -50.0)},  # the board leaves the image
        {"thetau_deg": (0.0, 90.0, 0.0)},  # looking away
        {"focal_error_pct": -100.0},
    ],
)
def test_bad_values_raise_one_sentence(paper, change):
    st = settings_from_scenario(paper, "paper").with_changes(**change)
    with pytest.raises(ValueError) as info:
        scenario_from_settings(paper, st)
    assert "\n" not in str(info.value) and str(info.value)


def test_vision_controls_reach_the_scenario(paper):
    st = settings_from_scenario(paper, "paper")
    assert (st.measurement, st.outlier_marks, st.estimator) == ("ideal", 0, "linear")
    st = st.with_changes(
        measurement="image", blur_px=1.5, intensity_noise=8.0, outlier_marks=2, estimator="dlt"
    )
    s = scenario_from_settings(paper, st)
    assert (s.measurement, s.blur_px, s.intensity_noise, s.estimator) == ("image", 1.5, 8.0, "dlt")
    assert s.outlier_fraction == pytest.approx(2 / 7)
    assert settings_from_scenario(s, "paper") == st
    with pytest.raises(ValueError, match="outlier marks must be between 0 and 6"):
        scenario_from_settings(paper, st.with_changes(outlier_marks=7))
