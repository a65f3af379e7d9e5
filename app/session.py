"""One browser tab's lab: its controls, scene, plots and simulation, and the thread that
runs them.

GUI callbacks (viser's thread pool) only queue a command or raise a flag; the session's
own thread applies them, steps the simulation at the chosen rate (dt and speed) and
redraws the image, scene, plots and status at `frame_rate` Hz, and the live numbers at
most `numbers_panel.RATE_HZ` times a second. Every failure becomes the status line; the
loop never dies. The same thread ticks the tools (the Map and Compare tabs, the Export
folder: app/map_tab.py, app/compare.py, app/export.py) outside the simulation lock; their
work runs in the background and they reach the lab through app/lab_hooks.py.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import viser
import viser.transforms as vtf

from app.carriers import make_carrier
from app.compare import CompareTab
from app.controls import Controls, make_controls
from app.decomposition_view import DecompositionGhosts, decomposition_note, ghosts
from app.export import ExportPanel
from app.image_pane import Board, ImageLayers, MarkFlags, draw_virtual_image
from app.map_tab import MapTab
from app.numbers_panel import RATE_HZ, NumbersPanel, numbers_markdown
from app.plots import LabPlots, PlotHistory
from app.scene import FREE_CAMERA_wMo, LabScene
from app.settings import (
    FREE_CAMERA,
    Settings,
    calibration_summary,
    preset_scenario,
    scenario_from_settings,
    settings_from_scenario,
)
from vs25.camera import project
from vs25.diagnostics import Panel
from vs25.diagnostics import panel as diagnostics_panel
from vs25.lie import exp_so3, inverse, log_so3, make_pose
from vs25.marks import OK
from vs25.presets import PRESETS
from vs25.render import BoardRenderer
from vs25.scenario import Scenario
from vs25.simulation import STATUS_WORDS, RunResult, Simulation, Step

log = logging.getLogger(__name__)

# Statuses of the lab itself, beside the simulation's STATUS_WORDS.
LAB_STATUS_WORDS = {
    "ready": "at the initial pose; press Run or Step",
    "running": "the loop is running",
    "paused": "paused; Run goes on, Step processes one image",
    "invalid": "a control's value is out of range or puts the board outside the image",
    "unreachable": STATUS_WORDS["unreachable"],
    "error": "an unexpected error stopped the run (the lab carries on)",
}
ERROR_WORDS = frozenset(
    {"invalid", "unreachable", "error", "features_left_image", "diverged", "singular"}
    | {"estimation_failed", "marks_lost", "joint_limit", "max_iterations"}
)
MAX_STEPS_PER_FRAME = 200  # a frame never processes more images than this
STEP_TIME_BUDGET_S = 0.02  # ... nor spends longer than this stepping
FRUSTUM_IMAGE_SIZE = (320, 240)  # the image on the 3-D frustum (the GUI pane gets 640×480)


@dataclass(frozen=True)
class LabConfig:
    """What the command line fixes for every tab."""

    scenario: str = "paper"  # the preset (or scenario file) a new tab starts with
    robot: str | None = None  # the arm a new tab starts with (None: free-flying camera)
    light_meshes: bool = False  # collision meshes instead of the visual ones
    frame_rate: float = 30.0  # display updates per second [Hz]
    export_dir: str = "vs25-export"  # where Export writes (one directory per export)


@dataclass(frozen=True)
class StatusLine:
    """What the status line says."""

    word: str
    iteration: int
    t: float
    max_error_px: float
    message: str

    def markdown(self) -> str:
        err = "–" if not np.isfinite(self.max_error_px) else f"{self.max_error_px:.2f} px"
        colour = "red" if self.word in ERROR_WORDS else "green" if self.word == "converged" else ""
        word = f"<span style='color:{colour}'>{self.word}</span>" if colour else self.word
        head = f"**{word}** · image {self.iteration} · t = {self.t:.2f} s · max error {err}"
        return head + (f"  \n{self.message}" if self.message else "")


class Session:
    """The lab of one client: build it with the client's gui/scene; `close()` stops it."""

    def __init__(
        self,
        gui: viser.GuiApi,
        scene: viser.SceneApi,
        config: LabConfig,
        atomic: Callable[[], AbstractContextManager] | None = None,
        name: str = "lab",
        download: Callable[[str, bytes], None] | None = None,
    ) -> None:
        """download(filename, content): offers a file to the tab's browser (Export)."""
        self.config = config
        self._download = download
        self.name = name
        self._atomic = atomic or nullcontext
        self._commands: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self._settings_changed = threading.Event()
        self._stop = threading.Event()
        self.lock = threading.Lock()  # guards the simulation state below
        self.frames = 0  # display updates pushed
        self.frame_times_s: list[float] = []  # duration of the last frames' work (≤ 200 kept)

        carrier = FREE_CAMERA if config.robot is None else config.robot
        self.preset = config.scenario
        self.base: Scenario = preset_scenario(config.scenario, carrier)
        self.settings: Settings = settings_from_scenario(self.base, self.preset)
        self.last_valid: Settings = self.settings
        self.scenario: Scenario | None = None
        self.sim: Simulation | None = None
        self.history = PlotHistory(len(self.base.target_points), self.base.reference_point)
        self.running = False
        self.status = StatusLine("ready", 0, 0.0, float("nan"), "")
        self._budget_s = 0.0
        self._last_tick = time.perf_counter()
        self._view_dirty = True
        self._mesh_kind = "collision" if config.light_meshes else "visual"
        self._mesh_note = ""
        self._force_changed = threading.Event()
        self._quiet = threading.local()  # .on: this thread's slider writes restart nothing
        self._drag_lock = threading.Lock()
        self._drag_pose: tuple[np.ndarray, np.ndarray] | None = None  # the latest, not applied
        self._beyond_range = False  # invalid: a drag beyond the sliders' range
        self._numbers_text = numbers_markdown(Panel(None, None), None, None)
        self._numbers_k: int | None = None  # the image the numbers describe
        self._numbers_at = 0.0  # when they were last computed (perf_counter)
        self._image_k = -1  # the image whose rendering sim.last_image is
        self._last_image: np.ndarray | None = None
        self._display_renderer: BoardRenderer | None = None  # the pane before the first image
        self._display_rng = np.random.default_rng(0)  # its intensity noise (not the run's)
        self._ghost_key: tuple | None = None
        # The board's centre in C* as the controller sees it (its ray, the true depth) [m].
        self._centre_cd = np.array([0.0, 0.0, 0.2])

        presets = list(PRESETS)
        if self.preset not in presets:
            presets.insert(0, self.preset)
        from robots import ARM_NAMES  # Pinocchio is imported once per process anyway

        carriers = [FREE_CAMERA, *ARM_NAMES]
        blank = np.zeros((self.base.camera.height, self.base.camera.width, 3), np.uint8)
        self.gui = gui
        self.scene = LabScene(scene)
        self.controls: Controls = make_controls(gui, presets, carriers, self.settings, blank)
        self.export = ExportPanel(gui, config.export_dir)
        self.panel = gui.add_panel()
        self._plots_tab = self.panel.add_tab("Plots", viser.Icon.CHART_LINE)
        with self._plots_tab:
            self.plots = LabPlots(gui, len(self.base.target_points))
        with self.panel.add_tab("Numbers", viser.Icon.CALCULATOR):
            self.numbers = NumbersPanel(gui)
        with self.panel.add_tab("Map", viser.Icon.MAP):
            self.map_tab = MapTab(gui)
        with self.panel.add_tab("Compare", viser.Icon.COLUMNS_3):
            self.compare = CompareTab(gui, scene)
        self.panel.dock_right()
        self.ghosts = DecompositionGhosts(scene)
        self._wire()
        self._rebuild()
        self._thread = threading.Thread(target=self._loop, name=f"vs25-{name}", daemon=True)
        self._thread.start()

    # -- GUI callbacks: they only queue work ------------------------------------------
    def _wire(self) -> None:
        c = self.controls

        @c.buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            self._commands.put((str(event.target.value).lower(), None))

        @c.preset.on_update
        def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                self._commands.put(("preset", str(c.preset.value)))

        def changed(event: viser.GuiEvent) -> None:
            if event.client is None and getattr(self._quiet, "on", False):
                return  # the session's own rewrite of the same pose
            self._settings_changed.set()

        for handle in c.setting_handles():
            handle.on_update(changed)

        @c.rotation_as.on_update
        def _(_event: viser.GuiEvent) -> None:
            self._commands.put(("rotation_as", None))

        @c.show_arm.on_update
        @c.show_trajectory.on_update
        @c.show_decomposition.on_update
        @c.show_drag_handle.on_update
        def _(_event: viser.GuiEvent) -> None:
            self._view_dirty = True

        # async: run on viser's event loop in the order the drag's messages came (a
        # threadpool callback may run out of order); it only keeps the latest pose.
        @self.scene.handle.on_update
        async def _(event: viser.TransformControlsEvent) -> None:
            if event.client_id is None or event.phase == "start":
                return  # not a browser's drag, or no move yet
            self.drag_initial_camera(event.target.wxyz, event.target.position)

        @c.force_other.on_update
        def _(_event: viser.GuiEvent) -> None:
            self._force_changed.set()

    def drag_initial_camera(self, wxyz: Any, position: Any) -> None:
        """The drag handle is at (wxyz, position) in the world: keep only the latest pose;
        the session's thread applies it at the next frame (as the sliders would)."""
        with self._drag_lock:
            self._drag_pose = (np.array(wxyz, dtype=float), np.array(position, dtype=float))

    def command(self, name: str, arg: Any = None) -> None:
        """Queue a command: run, pause, step, reset, preset (arg: its name), initial_pose
        (arg: oMc0, put into the initial-pose controls)."""
        self._commands.put((name, arg))

    # -- the loop -----------------------------------------------------------------------
    def _loop(self) -> None:
        period = 1.0 / self.config.frame_rate
        while not self._stop.is_set():
            start = time.perf_counter()
            try:
                self.tick()
            except Exception as exc:  # the loop carries on whatever happens
                log.exception("lab %s: frame failed", self.name)
                with self.lock:
                    self._fail("error", f"{type(exc).__name__}: {exc}")
            spent = time.perf_counter() - start
            self._stop.wait(max(0.0, period - spent))

    def tick(self) -> None:
        """One frame: apply the queued commands and changes, step, redraw."""
        start = time.perf_counter()
        with self.lock:
            self._apply_commands()
            with self._drag_lock:
                drag, self._drag_pose = self._drag_pose, None
            if drag is not None:
                self._apply_drag(*drag)
            if self._settings_changed.is_set():
                self._settings_changed.clear()
                self.compare.clear()
                self._rebuild()
            if self._force_changed.is_set():
                self._force_changed.clear()
                self._apply_forced()
            stepped = self._advance(start)
            self._refresh_numbers(start)
            # A new image (or a view change) redraws everything; between images only the
            # camera and the arm move along the held twist, and the pane keeps image k,
            # which is all the controller has seen.
            redraw = stepped or self._view_dirty
            changed = redraw or self.running
            self._view_dirty = False
            if changed:
                frame = self._frame_data()
                frame["redraw"] = redraw
        if changed:
            self._push(frame)
        for tool in (self.map_tab, self.compare, self.export):
            tool.tick(self)  # outside the lock: the tools ask for it through the hooks
        if changed:
            self.frames += 1
            self.frame_times_s = [*self.frame_times_s[-199:], time.perf_counter() - start]

    def _apply_commands(self) -> None:
        while True:
            try:
                name, arg = self._commands.get_nowait()
            except queue.Empty:
                return
            if name == "preset":
                self._load_preset(arg)
            elif name == "reset":
                self._reset()
            elif name == "run":
                if self.sim is not None and self.sim.finished:
                    self._rebuild()
                if self.sim is not None:
                    self.running = True
                    self._last_tick = time.perf_counter()
                    self._budget_s = 0.0
            elif name == "pause":
                self.running = False
            elif name == "initial_pose":
                self._put_initial_pose(arg)
            elif name == "rotation_as":  # the same pose, other slider values: no restart
                self._quiet.on = True
                try:
                    self.controls.show_rotation_as(str(self.controls.rotation_as.value))
                finally:
                    self._quiet.on = False
            elif name == "step":
                self.running = False
                if self.sim is not None and self.sim.finished:
                    self._rebuild()
                self._step_once()
            self._view_dirty = True
            self._update_status()

    def _load_preset(self, name: str) -> None:
        carrier = str(self.controls.carrier.value)
        try:
            base = preset_scenario(name, carrier)
        except ValueError as exc:
            self._fail("invalid", str(exc))
            return
        self.preset = name
        self.base = base
        self.compare.clear()
        self.controls.write(settings_from_scenario(base, name))
        self.controls.description.content = f"*{base.description}*" if base.description else ""
        self._settings_changed.clear()
        self._rebuild()

    def _apply_drag(self, wxyz: np.ndarray, position: np.ndarray) -> None:
        """The drag handle's latest pose (world) becomes the initial pose, as the sliders."""
        if self.sim is not None and self.sim.steps:
            return  # a late event: mid-run the handle is hidden
        wMc = make_pose(vtf.SO3(wxyz / np.linalg.norm(wxyz)).as_matrix(), position)
        self.scene.note_handle_pose(wMc)
        self._put_initial_pose(inverse(self.scene.wMo) @ wMc, clamp=True)

    def _put_initial_pose(self, oMc0: np.ndarray, clamp: bool = False) -> None:
        """Write oMc0 into the initial-pose sliders: the lab restarts from there at once, as
        after moving the sliders. A pose beyond their range is refused (status invalid); with
        clamp (the drag handle) the sliders still move, to the nearest values they have, and
        Reset goes back to the last pose that worked."""
        cdMc0 = inverse(self.base.desired_pose) @ np.asarray(oMc0, dtype=float)
        t_cm = 100.0 * cdMc0[:3, 3]
        rotation = self.controls.rotation_values(np.degrees(log_so3(cdMc0[:3, :3])))
        handles = (*self.controls.translation_cm, *self.controls.rotation_deg)
        values = (*t_cm, *rotation)
        outside = [h.label for h, v in zip(handles, values, strict=True) if not h.min <= v <= h.max]
        if outside and not clamp:
            self._fail(
                "invalid", f"that start is beyond the sliders' range ({', '.join(outside)})."
            )
            return
        self._quiet.on = bool(outside)  # a clamped pose is not the one asked for: no restart
        try:
            for h, v in zip(handles, values, strict=True):
                h.value = float(np.clip(v, h.min, h.max))
        finally:
            self._quiet.on = False
        if outside:
            self.sim = None
            self._beyond_range = True
            self._fail(
                "invalid",
                f"that start is beyond the sliders' range ({', '.join(outside)}); they stop "
                "at their ends. Drag back, or Reset.",
            )
            return
        self._settings_changed.set()

    def _reset(self) -> None:
        """Back to the initial pose; with invalid settings, to the last ones that worked."""
        self.compare.clear()
        if not self._beyond_range:  # the clamped sliders never were a working setup
            self._rebuild()
        if self.sim is None and self.last_valid is not None:
            self.controls.write(self.last_valid)
            self._settings_changed.clear()
            self._rebuild()

    def _rebuild(self) -> None:
        """A fresh simulation from the controls' values (stops a run)."""
        self.running = False
        self._beyond_range = False
        st = self.controls.read()
        self.settings = st
        self.sim = None
        try:
            if (self.base.robot or FREE_CAMERA) != st.carrier:
                self.base = preset_scenario(self.preset, st.carrier)
            scenario = scenario_from_settings(self.base, st)
            sim = Simulation(scenario, make_carrier(scenario))
        except ValueError as exc:
            word = getattr(exc, "status", "invalid")
            self._fail(word if word in LAB_STATUS_WORDS else "invalid", str(exc))
            return
        self.scenario = scenario
        self.sim = sim
        self.last_valid = st
        self.controls.enable_for(st)
        self._apply_forced()
        self._image_k, self._last_image = -1, sim.last_image  # the taught image's
        self._display_renderer = (
            BoardRenderer(scenario.target_points[:, :2], scenario.mark_radius)
            if scenario.measurement == "image"
            else None
        )
        self._numbers_k = None
        self._numbers_text = numbers_markdown(Panel(None, None), None, None)
        n = len(scenario.target_points)
        self.history = PlotHistory(n, scenario.reference_point)
        if n != self.plots.n_points:
            for h in self.plots.handles.values():
                h.remove()
            with self._plots_tab:
                self.plots = LabPlots(self.gui, n)
        self._set_task(scenario, sim)
        self.controls.calibration.content = calibration_summary(scenario)
        self.status = StatusLine("ready", 0, 0.0, float("nan"), self._mesh_note)
        self._view_dirty = True

    def _set_task(self, scenario: Scenario, sim: Simulation) -> None:
        carrier = sim.carrier
        wMo = getattr(carrier, "wMo", None)
        wMo = FREE_CAMERA_wMo if wMo is None else np.asarray(wMo)
        self.board = Board.around(scenario.target_points, scenario.mark_radius)
        self.scene.set_task(
            wMo, self.board, scenario.camera, scenario.desired_pose, scenario.robot is not None
        )
        lo = self.board.corners[:, :2].min(axis=0)
        hi = self.board.corners[:, :2].max(axis=0)
        self.ghosts.set_task((hi - lo) / 2.0, scenario.camera)
        self._ghost_key = None
        centre = project(scenario.camera, scenario.desired_pose, np.array([[*(lo + hi) / 2, 0.0]]))
        xy = scenario.controller_camera.to_normalised(centre.pixels_px)[0]
        self._centre_cd = float(centre.depths[0]) * np.array([xy[0], xy[1], 1.0])
        if scenario.robot is None:
            self.scene.set_arm(None, None)
            return
        key = f"{scenario.robot}:{self._mesh_kind}"
        if key == self.scene.arm_key:
            return
        self._mesh_note = ""
        problem = self.scene.set_arm(key, self._arm_geometry(carrier))
        if problem and self._mesh_kind == "visual":
            self._mesh_kind = "collision"
            key = f"{scenario.robot}:collision"
            retry = self.scene.set_arm(key, self._arm_geometry(carrier))
            self._mesh_note = f"visual meshes unavailable ({problem}); collision meshes shown"
            problem = retry
        if problem:
            self._mesh_note = f"some arm meshes could not be loaded ({problem})"
        if self._mesh_note:
            log.warning("lab %s: %s", self.name, self._mesh_note)

    def _arm_geometry(self, carrier: Any, q: np.ndarray | None = None) -> list:
        from robots.geometry import geometry_placements

        return geometry_placements(carrier.arm, carrier.q if q is None else q, self._mesh_kind)

    def _fail(self, word: str, message: str) -> None:
        self.running = False
        k = len(self.sim.steps) if self.sim is not None else 0
        self.status = StatusLine(word, k, k * self.settings.dt, float("nan"), message)
        self._view_dirty = True

    # -- stepping -----------------------------------------------------------------------
    def _step_once(self) -> bool:
        if self.sim is None or self.sim.finished:
            return False
        try:
            step = self.sim.step()
        except Exception as exc:  # a carrier or estimator failing in an unforeseen way
            log.exception("lab %s: step failed", self.name)
            self.sim.status = "error"
            self.sim.message = f"{type(exc).__name__}: {exc}"
            return False
        if step is not None:
            self.history.append(step)
            if self.sim.last_image is not self._last_image:  # this image was rendered
                self._image_k, self._last_image = step.k, self.sim.last_image
        return step is not None

    def _apply_forced(self) -> None:
        """Give the estimator the "force the other solution" choice (from the next image)."""
        estimator = None if self.sim is None else self.sim.estimator
        if estimator is not None:
            estimator.forced_index = 1 if self.controls.force_other.value else None
        self._view_dirty = True

    def _refresh_numbers(self, now: float) -> None:
        """Recompute the live numbers when a new image came and 1/RATE_HZ has passed."""
        sim = self.sim
        k = len(sim.steps) - 1 if sim is not None and sim.steps else None
        if k is None or k == self._numbers_k or now - self._numbers_at < 1.0 / RATE_HZ:
            return
        self._numbers_at = now
        self._numbers_k = k
        self._numbers_text = numbers_markdown(diagnostics_panel(sim), sim.steps[-1].estimate, k)
        self._view_dirty = True

    def _advance(self, now: float) -> bool:
        """Step as many images as real time × speed allows since the last frame."""
        elapsed = now - self._last_tick
        self._last_tick = now
        if not self.running or self.sim is None:
            self._budget_s = 0.0
            return False
        dt = self.sim.scenario.dt
        speed = float(self.controls.speed.value)
        self._budget_s = min(self._budget_s + elapsed * speed, MAX_STEPS_PER_FRAME * dt)
        stepped = False
        n = 0
        # The first image of a run is processed at once (k = 0 needs no waiting).
        while (self._budget_s >= dt or not self.sim.steps) and n < MAX_STEPS_PER_FRAME:
            if not self._step_once():
                break
            stepped = True
            n += 1
            self._budget_s = max(0.0, self._budget_s - dt)
            if time.perf_counter() - now > STEP_TIME_BUDGET_S:
                break
        if self.sim.finished:
            self.running = False
        self._update_status()
        return stepped or self.sim.finished

    def _update_status(self) -> None:
        sim = self.sim
        if sim is None:
            return
        last: Step | None = sim.steps[-1] if sim.steps else None
        k = len(sim.steps)
        err = last.max_error_px if last is not None else float("nan")
        t = last.t if last is not None else 0.0
        if sim.finished:
            word, msg = sim.status or "error", sim.message
        elif self.running:
            word, msg = "running", ""
        else:
            word, msg = ("paused" if k else "ready"), ""
        if self._mesh_note and not msg:
            msg = self._mesh_note
        self.status = StatusLine(word, k, t, err, msg)

    # -- drawing ------------------------------------------------------------------------
    def _frame_data(self) -> dict[str, Any] | None:
        """Everything the frame shows, read under the lock (arrays are copies)."""
        sim = self.sim
        out: dict[str, Any] = {
            "status": self.status,
            "show_arm": bool(self.controls.show_arm.value),
            "show_trajectory": bool(self.controls.show_trajectory.value),
            "show_decomposition": bool(self.controls.show_decomposition.value),
            "forced": bool(self.controls.force_other.value),
            "numbers": self._numbers_text,
            # The drag handle: at the initial camera while the lab is at its start (or
            # invalid: it stays where it was dragged), hidden once a run has begun.
            "handle": (
                bool(self.controls.show_drag_handle.value) and (sim is None or not sim.steps),
                None if sim is None else self.scene.wMo @ sim.scenario.initial_pose,
            ),
        }
        if sim is None:
            return out
        s = sim.scenario
        last = sim.steps[-1] if sim.steps else None
        if last is not None:
            pose, measured, q = last.pose, last.points_px, last.q
            if self.running and not sim.finished:
                # Between images the camera follows the held twist: show it on its way.
                tau = min(1.0, self._budget_s / s.dt)
                pose, q = _between(pose, sim.carrier.camera_pose(), q, sim.carrier, tau)
        else:
            pose = sim.carrier.camera_pose()
            measured = project(s.camera, pose, s.target_points).pixels_px
            q = getattr(sim.carrier, "q", None)
        rendered, flags = None, None
        if s.measurement == "image":
            if last is not None and self._image_k == last.k and sim.last_marks is not None:
                rendered = sim.last_image  # a fresh array every image: safe to share
                flags = _mark_flags(sim.last_marks, s, last.pose)
            else:  # before the first image (or a pose the run did not render): draw it here
                rendered = self._display_renderer.render(
                    s.camera, pose, s.blur_px, s.intensity_noise, self._display_rng
                )
                measured = None if last is None else measured
        out.update(
            rendered=rendered,
            flags=flags,
            outliers=None if last is None else last.outliers,
            estimate=None if last is None else last.estimate,
            estimate_k=None if last is None else last.k,
            q=q,
            scenario=s,
            pose=pose,
            image_pose=pose if last is None else last.pose,  # the pane shows image k itself
            measured=measured,
            desired=sim.desired_px,
            trails=_trails(sim.steps),
            centres=np.array([st.pose[:3, 3] for st in sim.steps] + [pose[:3, 3]]),
            history=self.history,
            arm=None if s.robot is None or q is None else self._arm_geometry(sim.carrier, q),
        )
        return out

    def _push(self, frame: dict[str, Any]) -> None:
        """Send one frame to the client (outside the simulation lock)."""
        status: StatusLine = frame["status"]
        c = self.controls
        with self._atomic():
            c.status.content = status.markdown()
            self.numbers.show(frame["numbers"])
            self.scene.set_arm_visible(frame["show_arm"])
            self.scene.set_trajectory_visible(frame["show_trajectory"])
            self.scene.update_handle(*frame["handle"])
            if "scenario" not in frame:
                self.ghosts.update(self.scene.wMo, [], False)
                self._ghost_key = None
                _set_content(c.decomposition, decomposition_note(None, frame["forced"]))
                return
            if not frame["redraw"]:
                self.scene.update_camera(frame["pose"], frame["scenario"].camera, None)
                if frame["arm"] is not None:
                    self.scene.update_arm(frame["arm"])
                return
            s: Scenario = frame["scenario"]
            caption = f"k = {status.iteration}  {status.word}"
            if frame["rendered"] is not None:
                caption += "  (rendered image)"
            img = draw_virtual_image(
                s.camera,
                frame["image_pose"],
                self.board,
                ImageLayers(
                    desired_px=frame["desired"],
                    trails_px=frame["trails"],
                    measured_px=frame["measured"],
                    reference_point=s.reference_point,
                    caption=caption,
                    outliers=frame["outliers"],
                    marks=frame["flags"],
                ),
                rendered=frame["rendered"],
            )
            c.image.image = img
            small = cv2.resize(img, FRUSTUM_IMAGE_SIZE, interpolation=cv2.INTER_AREA)
            self.scene.update_camera(frame["pose"], s.camera, small)
            self.scene.update_trajectory(frame["centres"])
            if frame["arm"] is not None:
                self.scene.update_arm(frame["arm"])
            self.plots.update(frame["history"])
            self._push_decomposition(frame)

    def _push_decomposition(self, frame: dict[str, Any]) -> None:
        """The ghosts and the Decomposition note, sent only when the estimate changed."""
        estimate = frame["estimate"]
        key = (id(estimate), frame["estimate_k"], frame["show_decomposition"], frame["forced"])
        if key == self._ghost_key:
            return
        self._ghost_key = key
        s: Scenario = frame["scenario"]
        items = [] if estimate is None else ghosts(estimate, s.desired_pose, self._centre_cd)
        self.ghosts.update(self.scene.wMo, items, frame["show_decomposition"])
        _set_content(self.controls.decomposition, decomposition_note(estimate, frame["forced"]))

    # -- what the tools may ask (app.lab_hooks.LabHooks) --------------------------------
    def current_scenario(self) -> Scenario | None:
        with self.lock:
            return self.scenario if self.sim is not None else None

    def load_initial_pose(self, oMc0: np.ndarray) -> None:
        self._commands.put(("initial_pose", np.array(oMc0, dtype=float)))

    def run_snapshot(self) -> RunResult | None:
        with self.lock:
            if self.sim is None:
                return None
            snapshot = RunResult(self.sim)
            snapshot.steps = list(self.sim.steps)
            return snapshot

    def world_from_target(self) -> np.ndarray:
        return self.scene.wMo.copy()

    def task_board(self) -> Board:
        return self.board

    def download(self, filename: str, content: bytes) -> bool:
        if self._download is None:
            return False
        self._download(filename, content)
        return True

    # -- lifetime -----------------------------------------------------------------------
    def close(self) -> None:
        """Stop the thread (the client's GUI and scene go with the client) and a map job."""
        self._stop.set()
        self.map_tab.close()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)

    # -- for tests and benchmarks -------------------------------------------------------
    def wait_for(self, predicate: Callable[[Session], bool], timeout: float = 10.0) -> bool:
        """Poll predicate(self) (under the lock) every 20 ms until true or timeout; returns
        the last value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate(self):
                    return True
            time.sleep(0.02)
        with self.lock:
            return predicate(self)


def _trails(steps: list[Step]) -> np.ndarray | None:
    """(k, n, 2) the measured pixels of every image, outlier measurements as NaN (gaps)."""
    if not steps:
        return None
    trails = np.array([st.points_px for st in steps])
    if steps[0].outliers is not None:
        trails[np.array([st.outliers for st in steps])] = np.nan
    return trails


def _set_content(handle: viser.GuiMarkdownHandle, text: str) -> None:
    if handle.content != text:
        handle.content = text


def _mark_flags(marks: Any, s: Scenario, oMc: np.ndarray) -> MarkFlags:
    """The overlay's view of a MarkMeasurement: a mark that was not measured is flagged
    where tracking predicted it (at the first image, where the true camera projects it)."""
    where = marks.predicted_px
    if where is None:
        where = project(s.camera, oMc, s.target_points).pixels_px
    where = np.where(np.array([st == OK for st in marks.states])[:, None], np.nan, where)
    return MarkFlags(marks.states, where, marks.blobs.centroids_px)


def _between(
    pose_a: np.ndarray, pose_b: np.ndarray, q_a: np.ndarray | None, carrier: Any, tau: float
) -> tuple[np.ndarray, np.ndarray | None]:
    """The camera pose (and joints) a fraction tau of the way from image k to image k + 1
    (display only: rotation along the geodesic, translation and joints linearly)."""
    R = pose_a[:3, :3] @ exp_so3(tau * log_so3(pose_a[:3, :3].T @ pose_b[:3, :3]))
    pose = make_pose(R, (1.0 - tau) * pose_a[:3, 3] + tau * pose_b[:3, 3])
    q_b = getattr(carrier, "q", None)
    if q_a is None or q_b is None:
        return pose, q_a
    import pinocchio as pin  # only with an arm (continuous joints are cos/sin pairs)

    return pose, pin.interpolate(carrier.arm.model, q_a, np.asarray(q_b), tau)
