"""The lab's control panel: one function builds every GUI handle, one dataclass holds them.

Reading the handles gives a `Settings`; writing a `Settings` puts its values back (when a
preset is chosen or Reset restores the last working setup).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from app.settings import (
    FREE_CAMERA,
    ROTATION_INPUTS,
    RPY,
    RPY_CONVENTION,
    THETAU,
    Settings,
    rotation_input_from_thetau_deg,
    thetau_deg_from_rotation_input,
)
from vs25.control import LAWS
from vs25.homography import ESTIMATORS
from vs25.scenario import MEASUREMENTS

# Slider ranges (GUI units).
TRANSLATION_CM = (-60.0, 60.0, 0.1)  # covers every start of the Map tab's random sample
ROTATION_DEG = (-180.0, 180.0, 0.1)
D_STAR_CM = (1.0, 100.0, 0.5)
GAIN = (0.05, 5.0, 0.05)  # [1/s]
DT = (0.02, 0.5, 0.01)  # [s]
SPEED = (0.1, 20.0, 0.1)  # × real time
FOCAL_PCT = (-50.0, 50.0, 1.0)
OFFSET_PX = (-100.0, 100.0, 1.0)
HAND_EYE_DEG = (0.0, 20.0, 0.5)
HAND_EYE_MM = (0.0, 50.0, 1.0)
NOISE_PX = (0.0, 5.0, 0.1)
BLUR_PX = (0.0, 5.0, 0.1)
INTENSITY_NOISE = (0.0, 60.0, 1.0)  # [grey levels]
OUTLIER_MARKS = (0, 6, 1)  # the paper's board has 7 marks, the reference point is spared
ESTIMATOR_LABELS = {"linear": "the paper's (§4)", "dlt": "normalised DLT", "ransac": "RANSAC"}
LAW_LABELS = {"2.5d": "2½-D (Malis et al.)", "ibvs": "IBVS (2-D)", "pbvs": "PBVS (3-D)"}
# The rotation sliders' labels and hints, per rotation input.
ROTATION_LABELS = {
    THETAU: tuple((f"θu{n} (deg)", f"θu of c*Rc0, {n} component") for n in ("x", "y", "z")),
    RPY: tuple(
        (f"{a} (deg)", f"about the goal camera's {n}: c*Rc0 = {RPY_CONVENTION}")
        for a, n in (("roll", "x"), ("pitch", "y"), ("yaw", "z"))
    ),
}


@dataclass
class Controls:
    """Every handle of one lab's control panel."""

    image: viser.GuiImageHandle
    status: viser.GuiMarkdownHandle
    buttons: viser.GuiButtonGroupHandle
    preset: viser.GuiDropdownHandle
    description: viser.GuiMarkdownHandle
    law: viser.GuiDropdownHandle
    carrier: viser.GuiDropdownHandle
    speed: viser.GuiSliderHandle
    translation_cm: tuple[viser.GuiSliderHandle, viser.GuiSliderHandle, viser.GuiSliderHandle]
    rotation_as: viser.GuiDropdownHandle  # how the rotation sliders read (ROTATION_INPUTS)
    # c*Rc0 as θu or roll-pitch-yaw (deg): as `rotation_shown` says
    rotation_deg: tuple[viser.GuiSliderHandle, viser.GuiSliderHandle, viser.GuiSliderHandle]
    d_star_cm: viser.GuiSliderHandle
    gain: viser.GuiSliderHandle
    dt: viser.GuiSliderHandle
    focal_error_pct: viser.GuiSliderHandle
    principal_offset_px: tuple[viser.GuiSliderHandle, viser.GuiSliderHandle]
    hand_eye_rotation_deg: viser.GuiSliderHandle
    hand_eye_translation_mm: viser.GuiSliderHandle
    noise_px: viser.GuiSliderHandle
    calibration: viser.GuiMarkdownHandle
    measurement: viser.GuiDropdownHandle
    blur_px: viser.GuiSliderHandle
    intensity_noise: viser.GuiSliderHandle
    outlier_marks: viser.GuiSliderHandle
    estimator: viser.GuiDropdownHandle
    show_decomposition: viser.GuiCheckboxHandle
    force_other: viser.GuiCheckboxHandle
    decomposition: viser.GuiMarkdownHandle
    show_arm: viser.GuiCheckboxHandle
    show_trajectory: viser.GuiCheckboxHandle
    show_drag_handle: viser.GuiCheckboxHandle
    rotation_shown: str = THETAU  # what the rotation sliders hold now (follows rotation_as)

    def setting_handles(self) -> list:
        """The handles whose change means a new scenario (everything but the view)."""
        return [
            self.law,
            self.carrier,
            *self.translation_cm,
            *self.rotation_deg,
            self.d_star_cm,
            self.gain,
            self.dt,
            self.focal_error_pct,
            *self.principal_offset_px,
            self.hand_eye_rotation_deg,
            self.hand_eye_translation_mm,
            self.noise_px,
            self.measurement,
            self.blur_px,
            self.intensity_noise,
            self.outlier_marks,
            self.estimator,
        ]

    def read(self) -> Settings:
        """The current values as Settings."""
        return Settings(
            preset=str(self.preset.value),
            law=str(self.law.value),
            carrier=str(self.carrier.value),
            translation_cm=tuple(float(h.value) for h in self.translation_cm),
            thetau_deg=thetau_deg_from_rotation_input(
                [float(h.value) for h in self.rotation_deg], self.rotation_shown
            ),
            d_star_cm=float(self.d_star_cm.value),
            gain=float(self.gain.value),
            dt=float(self.dt.value),
            focal_error_pct=float(self.focal_error_pct.value),
            principal_offset_px=tuple(float(h.value) for h in self.principal_offset_px),
            hand_eye_rotation_deg=float(self.hand_eye_rotation_deg.value),
            hand_eye_translation_mm=float(self.hand_eye_translation_mm.value),
            noise_px=float(self.noise_px.value),
            measurement=str(self.measurement.value),
            blur_px=float(self.blur_px.value),
            intensity_noise=float(self.intensity_noise.value),
            outlier_marks=round(float(self.outlier_marks.value)),
            estimator=str(self.estimator.value),
        )

    def write(self, st: Settings) -> None:
        """Put st's values in the controls (clipped into each slider's range)."""
        _set(self.preset, st.preset)
        _set(self.law, st.law)
        _set(self.carrier, st.carrier)
        for h, v in zip(self.translation_cm, st.translation_cm, strict=True):
            _set(h, v)
        for h, v in zip(self.rotation_deg, self.rotation_values(st.thetau_deg), strict=True):
            _set(h, v)
        _set(self.d_star_cm, st.d_star_cm)
        _set(self.gain, st.gain)
        _set(self.dt, st.dt)
        _set(self.focal_error_pct, st.focal_error_pct)
        for h, v in zip(self.principal_offset_px, st.principal_offset_px, strict=True):
            _set(h, v)
        _set(self.hand_eye_rotation_deg, st.hand_eye_rotation_deg)
        _set(self.hand_eye_translation_mm, st.hand_eye_translation_mm)
        _set(self.noise_px, st.noise_px)
        _set(self.measurement, st.measurement)
        _set(self.blur_px, st.blur_px)
        _set(self.intensity_noise, st.intensity_noise)
        _set(self.outlier_marks, st.outlier_marks)
        _set(self.estimator, st.estimator)
        self.enable_for(st)

    def rotation_values(self, thetau_deg) -> tuple[float, float, float]:
        """What the rotation sliders show (as `rotation_shown`) for the rotation θu (deg)."""
        return rotation_input_from_thetau_deg(thetau_deg, self.rotation_shown)

    def show_rotation_as(self, rotation_as: str) -> None:
        """Relabel the rotation sliders as rotation_as and convert their values: the rotation
        (and so the initial pose) stays the same."""
        if rotation_as == self.rotation_shown:
            return
        thetau = self.read().thetau_deg
        self.rotation_shown = rotation_as
        for h, (label, hint), v in zip(
            self.rotation_deg,
            ROTATION_LABELS[rotation_as],
            self.rotation_values(thetau),
            strict=True,
        ):
            h.label, h.hint = label, hint
            _set(h, v)

    def enable_for(self, st: Settings) -> None:
        """Grey out the controls that do nothing with st (hand–eye without an arm, the
        rendered image's blur and noise with ideal measurement)."""
        arm = st.carrier != FREE_CAMERA
        _set_disabled(self.hand_eye_rotation_deg, not arm)
        _set_disabled(self.hand_eye_translation_mm, not arm)
        _set_disabled(self.show_arm, not arm)
        rendered = st.measurement == "image"
        _set_disabled(self.blur_px, not rendered)
        _set_disabled(self.intensity_noise, not rendered)


def _set(handle, value) -> None:
    """Set a handle's value if it differs (a slider's value clipped into its range)."""
    if isinstance(value, float) and hasattr(handle, "min"):
        value = float(np.clip(value, handle.min, handle.max))
    if handle.value != value:
        handle.value = value


def _set_disabled(handle, disabled: bool) -> None:
    if handle.disabled != disabled:
        handle.disabled = disabled


def _slider(gui: viser.GuiApi, label: str, rng: tuple, value: float, hint: str):
    lo, hi, step = rng
    return gui.add_slider(
        label, min=lo, max=hi, step=step, initial_value=float(np.clip(value, lo, hi)), hint=hint
    )


def make_controls(
    gui: viser.GuiApi, presets: list[str], carriers: list[str], st: Settings, image: np.ndarray
) -> Controls:
    """Build the control panel in `gui` (a client's), showing st's values."""
    image_handle = gui.add_image(
        image, label="virtual camera image", format="jpeg", jpeg_quality=85
    )
    status = gui.add_markdown("**ready**")
    buttons = gui.add_button_group("Run", ("Run", "Pause", "Step", "Reset"))
    with gui.add_folder("Scenario"):
        preset = gui.add_dropdown("Preset", presets, initial_value=st.preset)
        description = gui.add_markdown("")
        law = gui.add_dropdown(
            "Law", LAWS, initial_value=st.law, hint=" · ".join(LAW_LABELS.values())
        )
        carrier = gui.add_dropdown("Carrier", carriers, initial_value=st.carrier)
        speed = _slider(gui, "Speed (× real)", SPEED, 1.0, "simulated time per real second")
    with gui.add_folder("Initial pose from goal"):
        names = ("x", "y", "z")
        translation = tuple(
            _slider(gui, f"t{n} (cm)", TRANSLATION_CM, v, f"c*t_c0 along the goal camera's {n}")
            for n, v in zip(names, st.translation_cm, strict=True)
        )
        rotation_as = gui.add_dropdown(
            "rotation as",
            ROTATION_INPUTS,
            initial_value=THETAU,
            hint=f"the rotation sliders: θu (the paper's) or roll-pitch-yaw, c*Rc0 = "
            f"{RPY_CONVENTION} (fixed axes of the goal camera)",
        )
        rotation = tuple(
            _slider(gui, label, ROTATION_DEG, v, hint)
            for (label, hint), v in zip(ROTATION_LABELS[THETAU], st.thetau_deg, strict=True)
        )
    with gui.add_folder("Controller"):
        d_star = _slider(gui, "d* guess (cm)", D_STAR_CM, st.d_star_cm, "the controller's d̂*")
        gain = _slider(gui, "λ (1/s)", GAIN, st.gain, "the gain: errors decay as exp(−λt)")
        dt = _slider(gui, "dt (s)", DT, st.dt, "sampling period: one image every dt")
    with gui.add_folder("Calibration errors"):
        focal = _slider(gui, "focal error (%)", FOCAL_PCT, st.focal_error_pct, "believed f")
        offset = tuple(
            _slider(gui, f"{n} offset (px)", OFFSET_PX, v, f"believed {n} − true {n}")
            for n, v in zip(("cx", "cy"), st.principal_offset_px, strict=True)
        )
        he_rot = _slider(
            gui, "hand–eye rot (deg)", HAND_EYE_DEG, st.hand_eye_rotation_deg, "about (1,1,1)/√3"
        )
        he_tr = _slider(
            gui, "hand–eye trans (mm)", HAND_EYE_MM, st.hand_eye_translation_mm, "along (1,1,1)/√3"
        )
        calibration = gui.add_markdown("")
    with gui.add_folder("Measurement"):
        measurement = gui.add_dropdown(
            "Measurement",
            MEASUREMENTS,
            initial_value=st.measurement,
            hint="ideal: projected points · image: rendered with OpenCV, marks extracted",
        )
        blur = _slider(gui, "blur σ (px)", BLUR_PX, st.blur_px, "Gaussian blur of the image")
        intensity = _slider(
            gui, "intensity noise (grey)", INTENSITY_NOISE, st.intensity_noise, "σ, 0–255 scale"
        )
        noise = _slider(gui, "noise σ (px)", NOISE_PX, st.noise_px, "Gaussian pixel noise")
        lo, hi, step = OUTLIER_MARKS
        outliers = gui.add_slider(
            "outlier marks",
            min=lo,
            max=hi,
            step=step,
            initial_value=int(np.clip(st.outlier_marks, lo, hi)),
            hint="marks moved to random pixels in every image (never the reference point)",
        )
        estimator = gui.add_dropdown(
            "Estimator",
            ESTIMATORS,
            initial_value=st.estimator,
            hint=" · ".join(ESTIMATOR_LABELS.values()),
        )
    with gui.add_folder("Decomposition"):
        show_decomposition = gui.add_checkbox(
            "Show decomposition",
            initial_value=True,
            hint="every valid (R, t/d*, n*) of H as a ghost plane and camera",
        )
        force_other = gui.add_checkbox(
            "Force the other solution",
            initial_value=False,
            hint="use the decomposition the paper's rule rejects (from the next image on)",
        )
        decomposition = gui.add_markdown("")
    with gui.add_folder("View"):
        show_arm = gui.add_checkbox("Show arm", initial_value=True)
        show_trajectory = gui.add_checkbox("Show trajectory", initial_value=True)
        show_drag_handle = gui.add_checkbox(
            "drag handle",
            initial_value=True,
            hint="a 3-D gizmo on the initial camera (while ready): drag it to set the start",
        )
    controls = Controls(
        image=image_handle,
        status=status,
        buttons=buttons,
        preset=preset,
        description=description,
        law=law,
        carrier=carrier,
        speed=speed,
        translation_cm=translation,
        rotation_as=rotation_as,
        rotation_deg=rotation,
        d_star_cm=d_star,
        gain=gain,
        dt=dt,
        focal_error_pct=focal,
        principal_offset_px=offset,
        hand_eye_rotation_deg=he_rot,
        hand_eye_translation_mm=he_tr,
        noise_px=noise,
        calibration=calibration,
        measurement=measurement,
        blur_px=blur,
        intensity_noise=intensity,
        outlier_marks=outliers,
        estimator=estimator,
        show_decomposition=show_decomposition,
        force_other=force_other,
        decomposition=decomposition,
        show_arm=show_arm,
        show_trajectory=show_trajectory,
        show_drag_handle=show_drag_handle,
    )
    controls.write(st)
    return controls
