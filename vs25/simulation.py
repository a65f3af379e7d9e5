"""The servo loop: measure → estimate → control → move, one image per sampling period.

`Simulation` advances one image at a time (the app steps it live); `run` goes to the end.
Deterministic for a given scenario (its seed drives the pixel noise).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vs25.camera import add_pixel_noise, project
from vs25.carrier import CameraCarrier, CarrierStop, FreeFlyingCamera
from vs25.control import (
    Controller,
    ControlOutput,
    HalfwayController,
    ImageBasedController,
    PoseBasedController,
)
from vs25.errors import DegenerateInput, InputError, SingularLaw
from vs25.estimation import Estimate, PartialPoseEstimator
from vs25.lie import inverse, log_so3
from vs25.marks import MarkMeasurement, MarkTracker
from vs25.render import BoardRenderer
from vs25.scenario import Scenario

STATUS_WORDS = {
    "converged": "every point is within stop_px of its desired pixel",
    "features_left_image": "a target point left the image or went behind the camera",
    "max_iterations": "max_iterations images were processed without converging",
    "diverged": "the camera ran away (10× farther from the plane than at the start "
    "or the goal) or the law gave a non-finite twist",
    "singular": "the law's matrix could not be inverted (e.g. nᵀp = 0)",
    "estimation_failed": "the image did not determine the homography or the pose",
    "marks_lost": "image measurement: a mark was lost, merged with another or could not "
    "be associated without ambiguity",
    "joint_limit": "the arm would cross a joint limit",
    "unreachable": "the arm cannot reach the initial camera pose",
}

# A camera farther than this factor × max(initial, desired) distance to the plane has run away.
RUNAWAY_FACTOR = 10.0


def make_controller(scenario: Scenario, desired_px: np.ndarray) -> Controller:
    """The scenario's law, fed with the taught image desired_px (n, 2)."""
    cam = scenario.controller_camera
    if scenario.law == "2.5d":
        return HalfwayController(
            cam,
            desired_px,
            scenario.gain,
            scenario.d_star_guess,
            scenario.reference_point,
            scenario.estimator,
            scenario.depth_feature,
        )
    if scenario.law == "ibvs":
        return ImageBasedController(
            cam, desired_px, scenario.gain, scenario.d_star_guess, scenario.ibvs_matrix
        )
    return PoseBasedController(cam, desired_px, scenario.gain, scenario.target_points)


@dataclass(frozen=True)
class Step:
    """One processed image k.

    pose (4, 4): oMc when taken; points_px (n, 2): measured pixels; visible (n,);
    errors_px (n, 2): points_px − desired_px; twist (6,): computed from it (zero on the
    last image); estimate: the 2½-D partial pose, None when it could not be computed;
    law_error: the law's task error (2½-D: x − x*, y − y*, r − 1, θu); q: an arm's joints;
    outliers (n,) bool: the marks whose measurement was replaced by a wrong position (None
    when outlier_fraction = 0); max_error_px leaves them out. With image measurement,
    points_px rows of marks that were not measured are NaN.
    """

    k: int
    t: float
    pose: np.ndarray
    points_px: np.ndarray
    visible: np.ndarray
    errors_px: np.ndarray
    max_error_px: float
    twist: np.ndarray
    estimate: Estimate | None
    law_error: np.ndarray | None = None
    q: np.ndarray | None = None
    outliers: np.ndarray | None = None


class Simulation:
    """One run of a scenario, advanced image by image with `step()`.

    With `measurement = image`, every image (the taught one too) is rendered and its marks
    extracted: `last_image` (h, w) uint8 is the latest rendered image and `last_marks`
    its MarkMeasurement (blobs, states); only the latest is kept.
    """

    def __init__(
        self,
        scenario: Scenario,
        carrier: CameraCarrier | None = None,
        field_of_view: bool = True,
    ) -> None:
        """field_of_view=False lets points outside the image rectangle count as seen (only
        points behind the camera are lost): for studying the law apart from the border."""
        self.scenario = scenario
        self.carrier = carrier if carrier is not None else FreeFlyingCamera(scenario.initial_pose)
        self.rng = np.random.default_rng(scenario.seed)
        self.last_image: np.ndarray | None = None
        self.last_marks: MarkMeasurement | None = None
        self._renderer: BoardRenderer | None = None
        self._tracker: MarkTracker | None = None
        if scenario.measurement == "image":
            self._renderer = BoardRenderer(scenario.target_points[:, :2], scenario.mark_radius)
            # Teaching: the desired image's blobs are labelled by the board's layout.
            self._tracker = MarkTracker(scenario.target_points[:, :2], **self._tracker_options())
        self.field_of_view = True  # the taught image is always seen whole
        self.desired_px, seen, _ = self._measure(scenario.desired_pose)
        if not seen.all():
            raise InputError(
                f"desired_pose: the taught image cannot be measured ({self.last_marks.describe()})."
                if self.last_marks is not None
                else "desired_pose: some target point is not seen."
            )
        if self._tracker is not None:  # current images: matched to the taught one, tracked
            self._tracker = MarkTracker(self.desired_px, **self._tracker_options())
        self.field_of_view = field_of_view
        self.controller = make_controller(scenario, self.desired_px)
        # Other laws do not estimate H; a monitor does, so θu and r can be shown for all.
        self._monitor = (
            None
            if isinstance(self.controller, HalfwayController)
            else PartialPoseEstimator(
                scenario.controller_camera.to_normalised(self.desired_px), scenario.estimator
            )
        )
        self.steps: list[Step] = []
        self.status: str | None = None
        self.message = ""
        d0 = abs(float(self.carrier.camera_pose()[2, 3]))
        self._runaway_distance = RUNAWAY_FACTOR * max(d0, abs(float(scenario.desired_pose[2, 3])))

    @property
    def finished(self) -> bool:
        return self.status is not None

    @property
    def estimator(self) -> PartialPoseEstimator | None:
        """The estimator whose estimates fill `Step.estimate`: the 2½-D controller's own,
        else the monitor of the other laws (setting its `forced_index` changes only what
        is shown for those)."""
        own = getattr(self.controller, "estimator", None)
        return own if isinstance(own, PartialPoseEstimator) else self._monitor

    def _tracker_options(self) -> dict:
        return {"margin_px": 2 + int(np.ceil(3.0 * self.scenario.blur_px))}

    def _measure(self, oMc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, 2) measured pixels, (n,) seen, (n,) true depths. `noise_px` is added to the
        measured pixels whatever the measurement (ideal points or extracted centroids)."""
        s = self.scenario
        proj = project(s.camera, oMc, s.target_points)
        visible = proj.depths > 0.0
        if self._renderer is None or not visible.all():
            px = add_pixel_noise(proj.pixels_px, s.noise_px, self.rng)
            if self.field_of_view:
                visible &= s.camera.inside(px)
            return px, visible, proj.depths
        self.last_image = self._renderer.render(
            s.camera, oMc, s.blur_px, s.intensity_noise, self.rng
        )
        self.last_marks = self._tracker.update(self.last_image)
        # Marks outside the image cannot be measured: field_of_view=False does not apply.
        return (
            add_pixel_noise(self.last_marks.points_px, s.noise_px, self.rng),
            self.last_marks.ok,
            proj.depths,
        )

    def _replace_outliers(self, px: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """round(outlier_fraction · n) marks, drawn afresh each image, moved to uniformly
        random pixels. The reference point is spared: its (x, y) feed the 2½-D law
        directly, so no estimator could protect the loop from it."""
        s = self.scenario
        if s.outlier_fraction <= 0.0:
            return px, None
        n = len(px)
        candidates = np.array([j for j in range(n) if j != s.reference_point])
        k = min(round(s.outlier_fraction * n), len(candidates))
        mask = np.zeros(n, dtype=bool)
        if k == 0:
            return px, mask
        chosen = self.rng.choice(candidates, size=k, replace=False)
        px = px.copy()
        size = (s.camera.width, s.camera.height)
        px[chosen] = self.rng.uniform((0.0, 0.0), size, size=(k, 2))
        mask[chosen] = True
        return px, mask

    def _finish(self, status: str, message: str) -> None:
        self.status = status
        self.message = message

    def step(self) -> Step | None:
        """Process the next image; None once the run has ended (see `status`)."""
        if self.finished:
            return None
        s = self.scenario
        k = len(self.steps)
        oMc = self.carrier.camera_pose()
        px, visible, depths = self._measure(oMc)
        px, outliers = self._replace_outliers(px)
        errors = px - self.desired_px
        dist = np.sqrt((errors**2).sum(axis=1))
        counted = np.isfinite(dist) if outliers is None else np.isfinite(dist) & ~outliers
        max_err = float(dist[counted].max()) if counted.any() else float("nan")
        twist = np.zeros(6)
        estimate = None
        out: ControlOutput | None = None
        if not visible.all() and self.last_marks is not None and self.last_marks.lost:
            self._finish("marks_lost", f"{self.last_marks.describe()} at image {k}.")
        elif not visible.all():
            lost = ", ".join(str(j) for j in np.flatnonzero(~visible))
            seen = "" if self.last_marks is None else f" ({self.last_marks.describe()})"
            self._finish(
                "features_left_image", f"point(s) {lost} left the image at image {k}{seen}."
            )
        elif abs(float(oMc[2, 3])) > self._runaway_distance:
            self._finish("diverged", f"the camera ran away from the target (image {k}).")
        else:
            try:
                out = self.controller.compute(px, depths)
                estimate = out.estimate if out.estimate is not None else self._monitor_estimate(px)
            except SingularLaw as exc:
                self._finish("singular", str(exc))
            except DegenerateInput as exc:
                self._finish("estimation_failed", str(exc))
            if out is not None and not np.all(np.isfinite(out.twist)):
                self._finish("diverged", f"the law gave a non-finite twist at image {k}.")
            elif max_err < s.stop_px:
                self._finish("converged", f"max error {max_err:.3f} px < {s.stop_px:g} px.")
            elif out is not None and not self.finished:
                twist = out.twist
        if not self.finished and k + 1 >= s.max_iterations:
            self._finish("max_iterations", f"{s.max_iterations} images without converging.")
        q = getattr(self.carrier, "joint_angles", None)  # an arm's joint angles, if any
        law_error = None if out is None else out.error
        record = Step(
            k, k * s.dt, oMc, px, visible, errors, max_err, twist, estimate, law_error, q, outliers
        )
        self.steps.append(record)
        if not self.finished:
            try:
                self.carrier.move(twist, s.dt)
            except CarrierStop as exc:
                self._finish(exc.status, exc.message)
        return record

    def _monitor_estimate(self, px: np.ndarray) -> Estimate | None:
        if self._monitor is None:
            return None
        try:
            return self._monitor.estimate(self.scenario.controller_camera.to_normalised(px))
        except (DegenerateInput, SingularLaw):
            return None

    def run(self, progress: Callable[[int], None] | None = None) -> RunResult:
        """Step to the end; `progress(k)` is called after each image."""
        while self.step() is not None:
            if progress is not None:
                progress(len(self.steps))
        return RunResult(self)


class RunResult:
    """A finished run, in the shape of the run contract (`to_json_dict`)."""

    def __init__(self, sim: Simulation) -> None:
        self.scenario = sim.scenario
        self.status = sim.status or "running"
        self.message = sim.message
        self.steps = sim.steps
        self.desired_px = sim.desired_px
        self.carrier = sim.carrier

    @property
    def iterations(self) -> int:
        return len(self.steps)

    @property
    def final_max_error_px(self) -> float:
        return self.steps[-1].max_error_px if self.steps else float("nan")

    def first_estimate(self) -> dict | None:
        """What the first image told the controller, beside the truth (c*Mc0)."""
        if not self.steps or self.steps[0].estimate is None:
            return None
        est = self.steps[0].estimate
        cdMc = inverse(self.scenario.desired_pose) @ self.steps[0].pose
        t_true = cdMc[:3, 3]
        norm = float(np.linalg.norm(t_true))
        return {
            "rotation_thetau_deg": np.degrees(est.thetau).tolist(),
            "true_rotation_thetau_deg": np.degrees(log_so3(cdMc[:3, :3])).tolist(),
            "translation_direction": est.translation_direction.tolist(),
            "true_translation_direction": (t_true / norm if norm > 0 else t_true).tolist(),
            "normal": est.pose.n_star.tolist(),
            "r": est.r,
        }

    def summary(self) -> str:
        return (
            f"{self.scenario.name} [{self.scenario.law}]: {self.status} after "
            f"{self.iterations} images, final max error {self.final_max_error_px:.3f} px"
        )

    def to_json_dict(self) -> dict:
        """The run contract's run.json (CONVENTIONS.md); non-finite numbers become null."""
        scenario = self.scenario.to_dict()
        describe = getattr(self.carrier, "describe", None)
        if callable(describe):
            scenario["robot_setup"] = describe()
        log = {
            "t": [st.t for st in self.steps],
            "pose": [st.pose.tolist() for st in self.steps],
            "v": [st.twist[:3].tolist() for st in self.steps],
            "omega": [st.twist[3:].tolist() for st in self.steps],
            "thetau_deg": [
                None if st.estimate is None else np.degrees(st.estimate.thetau).tolist()
                for st in self.steps
            ],
            "r": [None if st.estimate is None else st.estimate.r for st in self.steps],
            "ref_error_px": [
                st.errors_px[self.scenario.reference_point].tolist() for st in self.steps
            ],
            "max_error_px": [st.max_error_px for st in self.steps],
            "points_px": [st.points_px.tolist() for st in self.steps],
            "visible": [st.visible.tolist() for st in self.steps],
        }
        if self.steps and self.steps[0].q is not None:
            log["q"] = [st.q.tolist() for st in self.steps]
        if self.steps and self.steps[0].outliers is not None:
            log["outliers"] = [st.outliers.tolist() for st in self.steps]
        return _finite_or_null(
            {
                "scenario": scenario,
                "result": {
                    "status": self.status,
                    "iterations": self.iterations,
                    "final_max_error_px": self.final_max_error_px,
                    "message": self.message,
                },
                "first_estimate": self.first_estimate(),
                "desired_px": self.desired_px.tolist(),
                "log": log,
            }
        )


def _finite_or_null(obj):
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite_or_null(v) for v in obj]
    return obj


def run(scenario: Scenario, carrier: CameraCarrier | None = None) -> RunResult:
    """Run a scenario to its end (free-flying camera unless a carrier is given)."""
    return Simulation(scenario, carrier).run()
