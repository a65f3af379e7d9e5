"""N servo runs at once: the same board and goal, N initial poses and/or N calibration
errors, vectorised over the runs (a loop over images only; finished runs drop out).

The batched twin of vs25/simulation.py for a free-flying camera (oMc ← oMc · exp(dt T)):
the same measurement, the same order of the end tests, the same status words, so that
`run_batch(batch).twists[k, i]` equals the twist of image k of `simulation.run(
batch.scenario_at(i))` to rounding (noise-free runs; tests/test_batch.py).

    batch = make_batch(scenario, initial_poses=poses, focal_scale=s, d_star_guess=d)
    results = run_laws(batch, ("2.5d", "ibvs", "pbvs"), progress=cb, should_stop=flag)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from vs25.batch_laws import (
    FAIL_ESTIMATION,
    FAIL_NONE,
    FAIL_SINGULAR,
    BatchHalfway,
    BatchImageBased,
    BatchLaw,
    BatchPoseBased,
    ControllerCameras,
    check_law_options,
)
from vs25.batch_lie import check_poses, exp_se3
from vs25.camera import Intrinsics
from vs25.control import LAWS
from vs25.errors import InputError
from vs25.scenario import Scenario
from vs25.simulation import RUNAWAY_FACTOR

# Status codes; STATUSES[code] is the word of vs25/simulation.py (plus running, cancelled).
STATUSES = (
    "running",
    "converged",
    "features_left_image",
    "max_iterations",
    "diverged",
    "singular",
    "estimation_failed",
    "cancelled",
)
_RUNNING, _CONVERGED, _LEFT, _MAX_IT, _DIVERGED, _SINGULAR, _EST_FAILED, _CANCELLED = range(8)
_FAILURE_STATUS = {FAIL_SINGULAR: _SINGULAR, FAIL_ESTIMATION: _EST_FAILED}


@dataclass(frozen=True)
class BatchInput:
    """N variations of one scenario: its board, goal, true camera, law settings, and per run

    initial_poses (N, 4, 4) oMc at k = 0; controller (N, 4) the controller's fx, fy, cx, cy
    [px]; d_star_guess (N,) [m]. Build it with `make_batch`.
    """

    scenario: Scenario
    initial_poses: np.ndarray
    controller: np.ndarray
    d_star_guess: np.ndarray

    @property
    def size(self) -> int:
        return len(self.initial_poses)

    def controller_camera(self, i: int) -> Intrinsics:
        """What run i's controller believes."""
        fx, fy, cx, cy = (float(v) for v in self.controller[i])
        cam = self.scenario.camera
        return Intrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width=cam.width, height=cam.height)

    def scenario_at(self, i: int, law: str | None = None) -> Scenario:
        """Run i as a single-run Scenario (validated: its marks must be seen at the start)."""
        if not 0 <= i < self.size:
            raise InputError(f"run index must be in [0, {self.size - 1}], got {i}.")
        changes = {
            "initial_pose": self.initial_poses[i].copy(),
            "controller_camera": self.controller_camera(i),
            "d_star_guess": float(self.d_star_guess[i]),
        }
        if law is not None:
            changes["law"] = law
        return self.scenario.with_changes(**changes)


def _per_run(value, n: int, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape == shape:
        arr = np.broadcast_to(arr, (n, *shape))
    if arr.shape != (n, *shape):
        raise InputError(f"{name} must have shape {(n, *shape)} or {shape}, got {arr.shape}.")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} contains NaN or infinite values.")
    return np.array(arr)


def make_batch(
    scenario: Scenario,
    initial_poses: np.ndarray | None = None,
    focal_scale: np.ndarray | float | None = None,
    principal_offset_px: np.ndarray | None = None,
    d_star_guess: np.ndarray | float | None = None,
) -> BatchInput:
    """A batch from a scenario and per-run overrides, each broadcast to N runs.

    initial_poses (N, 4, 4) (default: the scenario's); focal_scale (N,) and
    principal_offset_px (N, 2): the controller believes f × scale and the principal point
    shifted, relative to the TRUE camera (as the scenario key calibration_error); leaving
    both out keeps the scenario's controller_camera. d_star_guess (N,) [m].
    """
    sizes = [
        len(np.atleast_1d(np.asarray(v, dtype=float)))
        for v in (focal_scale, d_star_guess)
        if v is not None and np.ndim(v) > 0
    ]
    if initial_poses is not None:
        initial_poses = check_poses(initial_poses, "initial_poses")
        sizes.append(len(initial_poses))
    if principal_offset_px is not None and np.ndim(principal_offset_px) == 2:
        sizes.append(len(principal_offset_px))
    if len(set(sizes)) > 1:
        raise InputError(f"per-run inputs disagree on the number of runs: {sorted(set(sizes))}.")
    n = sizes[0] if sizes else 1
    if n < 1:
        raise InputError("a batch needs at least one run.")
    poses = (
        np.broadcast_to(scenario.initial_pose, (n, 4, 4)).copy()
        if initial_poses is None
        else initial_poses
    )
    cam = scenario.camera
    if focal_scale is None and principal_offset_px is None:
        c = scenario.controller_camera
        controller = np.tile([c.fx, c.fy, c.cx, c.cy], (n, 1))
    else:
        scale = _per_run(1.0 if focal_scale is None else focal_scale, n, (), "focal_scale")
        if (scale <= 0).any():
            raise InputError(f"focal_scale must be > 0, got {float(scale.min()):g}.")
        off = _per_run(
            (0.0, 0.0) if principal_offset_px is None else principal_offset_px,
            n,
            (2,),
            "principal_offset_px",
        )
        controller = np.stack(
            [cam.fx * scale, cam.fy * scale, cam.cx + off[:, 0], cam.cy + off[:, 1]], axis=1
        )
    d_star = _per_run(
        scenario.d_star_guess if d_star_guess is None else d_star_guess, n, (), "d_star_guess"
    )
    if (d_star <= 0).any():
        raise InputError(f"d_star_guess must be > 0, got {float(d_star.min()):g}.")
    return BatchInput(scenario, poses, controller, d_star)


class BatchProgress(NamedTuple):
    """Where a batch is: law, images processed so far, runs finished, runs in all."""

    law: str
    iteration: int
    finished: int
    total: int


ProgressFn = Callable[[BatchProgress], None]
StopFn = Callable[[], bool]


@dataclass
class BatchResult:
    """N finished runs of one law.

    status (N,) status words (STATUSES); iterations (N,) images processed; final_max_error_px
    (N,); min_margin_px (N,): over the run, the smallest distance of a mark in front of the
    camera to the image border (negative: outside); path_length_m (N,) of the camera centre;
    final_pose (N, 4, 4). With log=True, per image k: twists (K, N, 6) (zero on a run's last
    image, NaN after it), poses (K, N, 4, 4), max_error_px (K, N), points_px (K, N, n, 2).
    """

    law: str
    status: np.ndarray
    iterations: np.ndarray
    final_max_error_px: np.ndarray
    min_margin_px: np.ndarray
    path_length_m: np.ndarray
    final_pose: np.ndarray
    cancelled: bool = False
    twists: np.ndarray | None = None
    poses: np.ndarray | None = None
    max_error_px: np.ndarray | None = None
    points_px: np.ndarray | None = None
    desired_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def counts(self) -> dict[str, int]:
        """How many runs ended with each status word (only the words that occur)."""
        words, n = np.unique(self.status, return_counts=True)
        return {str(w): int(c) for w, c in zip(words, n, strict=True)}

    @property
    def convergence_rate(self) -> float:
        """Fraction of the runs that converged."""
        return float(np.mean(self.status == "converged")) if len(self.status) else float("nan")


def make_law(batch: BatchInput, law: str, desired_px: np.ndarray) -> BatchLaw:
    """The batched law fed with each run's taught image desired_px (N, n, 2)."""
    s = batch.scenario
    c = batch.controller
    cameras = ControllerCameras(c[:, 0].copy(), c[:, 1].copy(), c[:, 2].copy(), c[:, 3].copy())
    check_law_options(s, law)
    if law == "2.5d":
        return BatchHalfway(
            cameras, desired_px, s.gain, batch.d_star_guess, s.reference_point, s.depth_feature
        )
    if law == "ibvs":
        return BatchImageBased(cameras, desired_px, s.gain, batch.d_star_guess, s.ibvs_matrix)
    if law == "pbvs":
        return BatchPoseBased(cameras, desired_px, s.gain, s.target_points)
    raise InputError(f"law must be one of {', '.join(LAWS)}; got {law!r}.")


def _project(camera: Intrinsics, oMc: np.ndarray, points_o: np.ndarray):
    """Pixels (M, n, 2) and depths (M, n) of points_o (n, 3) seen from oMc (M, 4, 4)."""
    R, t = oMc[:, :3, :3], oMc[:, :3, 3]
    X = (points_o[None, :, :] - t[:, None, :]) @ R  # Rᵀ (X − t) for each point
    Z = X[:, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = X[:, :, :2] / Z[:, :, None]
    px = np.empty_like(xy)
    px[:, :, 0] = xy[:, :, 0] * camera.fx + camera.cx
    px[:, :, 1] = xy[:, :, 1] * camera.fy + camera.cy
    return px, Z


def run_batch(
    batch: BatchInput,
    law: str | None = None,
    *,
    field_of_view: bool = True,
    log: bool = False,
    progress: ProgressFn | None = None,
    should_stop: StopFn | None = None,
) -> BatchResult:
    """Run every run of the batch with `law` (default: the scenario's) to its end.

    field_of_view=False counts marks outside the image as seen (only marks behind the
    camera are lost), as Simulation(field_of_view=False). `progress(BatchProgress)` is
    called after each image; `should_stop()` before each: True ends the batch, the runs
    still going get the status "cancelled".
    """
    s = batch.scenario
    law = s.law if law is None else law
    N = batch.size
    cam = s.camera
    rng = np.random.default_rng(s.seed)
    noisy = s.noise_px > 0.0
    desired_px, _ = _project(cam, s.desired_pose[None], s.target_points)
    desired_px = np.broadcast_to(desired_px, (N, *desired_px.shape[1:])).copy()
    if noisy:
        desired_px += rng.normal(0.0, s.noise_px, size=desired_px.shape)
    controller = make_law(batch, law, desired_px)

    poses = batch.initial_poses.copy()
    runaway = RUNAWAY_FACTOR * np.maximum(np.abs(poses[:, 2, 3]), abs(float(s.desired_pose[2, 3])))
    status = np.zeros(N, dtype=int)
    iterations = np.zeros(N, dtype=int)
    final_err = np.full(N, np.nan)
    margin = np.full(N, np.inf)
    path = np.zeros(N)
    logs: list[tuple[np.ndarray, ...]] = []
    active = np.arange(N)
    cancelled = False
    for k in range(s.max_iterations):
        if should_stop is not None and should_stop():
            status[active] = _CANCELLED
            cancelled = True
            break
        idx = active
        oMc = poses[idx]
        px, depths = _project(cam, oMc, s.target_points)
        if noisy:
            px = px + rng.normal(0.0, s.noise_px, size=(N, *px.shape[1:]))[idx]
        visible = depths > 0.0
        inside = (px[..., 0] >= 0.0) & (px[..., 0] < cam.width)
        inside &= (px[..., 1] >= 0.0) & (px[..., 1] < cam.height)
        if field_of_view:
            visible &= inside
        border = np.minimum(
            np.minimum(px[..., 0], cam.width - px[..., 0]),
            np.minimum(px[..., 1], cam.height - px[..., 1]),
        )
        margin[idx] = np.minimum(margin[idx], np.where(depths > 0.0, border, np.inf).min(axis=1))
        errors = px - desired_px[idx]
        max_err = np.sqrt((errors**2).sum(axis=2)).max(axis=1)
        st = np.zeros(len(idx), dtype=int)
        twist = np.zeros((len(idx), 6))
        st[~visible.all(axis=1)] = _LEFT
        st[(st == _RUNNING) & (np.abs(oMc[:, 2, 3]) > runaway[idx])] = _DIVERGED
        go = np.flatnonzero(st == _RUNNING)
        if len(go):
            out = controller.compute(idx[go], px[go], depths[go])
            fail = out.failure
            nonfinite = (fail == FAIL_NONE) & ~np.isfinite(out.twist).all(axis=1)
            converged = ~nonfinite & (max_err[go] < s.stop_px)
            code = np.full(len(go), _RUNNING)
            code[fail == FAIL_SINGULAR] = _SINGULAR
            code[fail == FAIL_ESTIMATION] = _EST_FAILED
            code[nonfinite] = _DIVERGED
            code[converged] = _CONVERGED
            st[go] = code
            moving = code == _RUNNING
            twist[go[moving]] = out.twist[moving]
        if k + 1 >= s.max_iterations:
            st[st == _RUNNING] = _MAX_IT
        status[idx] = st
        iterations[idx] = k + 1
        final_err[idx] = max_err
        if log:
            logs.append((idx, twist, oMc, max_err, px))
        go_on = st == _RUNNING
        moved = oMc[go_on] @ exp_se3(twist[go_on] * s.dt)
        path[idx[go_on]] += np.linalg.norm(moved[:, :3, 3] - oMc[go_on, :3, 3], axis=1)
        poses[idx[go_on]] = moved
        active = idx[go_on]
        if progress is not None:
            progress(BatchProgress(law, k + 1, N - len(active), N))
        if len(active) == 0:
            break
    result = BatchResult(
        law=law,
        status=np.array(STATUSES, dtype=object)[status].astype(str),
        iterations=iterations,
        final_max_error_px=final_err,
        min_margin_px=margin,
        path_length_m=path,
        final_pose=poses,
        cancelled=cancelled,
        desired_px=desired_px[0],
    )
    if log:
        _fill_log(result, logs, N, desired_px.shape[1])
    return result


def _fill_log(result: BatchResult, logs: list, N: int, n: int) -> None:
    K = len(logs)
    result.twists = np.full((K, N, 6), np.nan)
    result.poses = np.full((K, N, 4, 4), np.nan)
    result.max_error_px = np.full((K, N), np.nan)
    result.points_px = np.full((K, N, n, 2), np.nan)
    for k, (idx, twist, oMc, max_err, px) in enumerate(logs):
        result.twists[k, idx] = twist
        result.poses[k, idx] = oMc
        result.max_error_px[k, idx] = max_err
        result.points_px[k, idx] = px


def run_laws(
    batch: BatchInput,
    laws: Sequence[str] = LAWS,
    *,
    field_of_view: bool = True,
    log: bool = False,
    progress: ProgressFn | None = None,
    should_stop: StopFn | None = None,
) -> dict[str, BatchResult]:
    """run_batch for each law in turn on the same runs: {law: BatchResult}. A stop request
    cancels the law in progress and skips the others (they are left out of the dict)."""
    unknown = [law for law in laws if law not in LAWS]
    if unknown:
        raise InputError(f"law must be one of {', '.join(LAWS)}; got {unknown[0]!r}.")
    results: dict[str, BatchResult] = {}
    for law in laws:
        results[law] = run_batch(
            batch,
            law,
            field_of_view=field_of_view,
            log=log,
            progress=progress,
            should_stop=should_stop,
        )
        if results[law].cancelled:
            break
    return results
