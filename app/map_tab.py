"""The lab's "Map" tab: the convergence map of the current settings, and picking a start.

The map (app/map_job.py, in a child process) runs every start of a random sample in the
half space in front of the board, or of a rotation × distance grid, for every law or the
current one, with the current board, goal, calibration, gain and dt (free-flying camera,
ideal points: what the batch simulates). The tab shows the laws' panels one above the
other, a cell marker on the picked start, and its outcome; "Load into lab" puts that start
into the initial-pose controls. GUI callbacks only queue requests; `tick(lab)` (the
session's thread) starts and follows the job and updates the handles.
"""

from __future__ import annotations

import queue
from dataclasses import dataclass

import cv2
import numpy as np
import viser

from app.lab_hooks import LabHooks
from app.map_job import (
    MAX_RANDOM_STARTS,
    JobState,
    MapJob,
    MapOptions,
    MapResult,
    batch_scenario,
    make_job,
    status_legend,
)
from app.sweep import PANEL_STRIDE_PX, outcome_line
from vs25.control import LAWS

MODES = ("random", "grid")
LAW_CHOICES = ("all three", "current law")
MARKER_COLOR = (255, 0, 255)  # BGR: the picked start on the map
_PANEL_H = 390  # a law's panel in render_map's image: title row + 360 px
_GAP = 8  # between two stacked panels [px]


def stacked_panels(image: np.ndarray, n_laws: int) -> np.ndarray:
    """render_map's panels (side by side, legend below) one above the other, without
    the legend (the tab says it in text): a narrow image for the side panel."""
    parts = []
    for k in range(n_laws):
        u = k * PANEL_STRIDE_PX
        parts.append(image[:_PANEL_H, u : u + PANEL_STRIDE_PX - 10])
        parts.append(np.full((_GAP, parts[-1].shape[1], 3), 255, np.uint8))
    return np.vstack(parts[:-1])


def marked_map(result: MapResult, cell: int | None) -> np.ndarray:
    """The stacked map (RGB) with the picked start ringed in every law's panel."""
    img = stacked_panels(result.image, len(result.results)).copy()
    if cell is not None and 0 <= cell < result.size:
        u, v = result.cell_px[cell]
        for k in range(len(result.results)):
            c = (round(float(u)), round(float(v) + k * (_PANEL_H + _GAP)))
            cv2.circle(img, c, 7, (255, 255, 255), 3, cv2.LINE_AA)
            cv2.circle(img, c, 7, MARKER_COLOR, 2, cv2.LINE_AA)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def summary_markdown(result: MapResult) -> str:
    """Rates per law, the axes, what the batch replaced, the legend."""
    lines = []
    for law, res in result.results.items():
        labels = np.where(result.start_visible, res.status, "start_not_visible")
        lines.append(outcome_line(law, labels, bold=True))
    if result.axes:
        names = ("down", "across")
        for (name, values), where in zip(result.axes, names, strict=False):
            lines.append(f"{where}: {name} {values[0]:g} … {values[-1]:g} ({len(values)})")
    else:
        lines.append("random starts, seen from behind the board (x right, y down, in O)")
    if result.notes:
        lines.append("the map uses " + ", ".join(result.notes))
    lines.append(status_legend())
    return "  \n".join(lines)


def cell_markdown(result: MapResult, cell: int, desired_pose: np.ndarray) -> str:
    """What one start is and how each law ended from it."""
    if not 0 <= cell < result.size:
        return f"*start {cell} is not in the map (0 … {result.size - 1})*"
    oMc0 = result.initial_poses[cell]
    cdMc0 = np.linalg.inv(desired_pose) @ oMc0
    where = [f"{name} = {result.params[name][cell]:g}" for name, _ in result.axes]
    t_cm = ", ".join(f"{100.0 * x:.1f}" for x in cdMc0[:3, 3])
    lines = [f"**start {cell}** of {result.size}" + (f" ({', '.join(where)})" if where else "")]
    lines.append(f"c*t_c0 = ({t_cm}) cm, {100.0 * abs(oMc0[2, 3]):.1f} cm from the board plane")
    for law, res in result.results.items():
        status = str(res.status[cell])
        colour = "green" if status == "converged" else "red"
        lines.append(
            f"{law}: <span style='color:{colour}'>**{status}**</span> after "
            f"{int(res.iterations[cell])} images, final error "
            f"{float(res.final_max_error_px[cell]):.2f} px, closest to the border "
            f"{float(res.min_margin_px[cell]):.0f} px"
        )
    return "  \n".join(lines)


@dataclass
class MapHandles:
    """Every handle of the Map tab."""

    intro: viser.GuiMarkdownHandle
    mode: viser.GuiDropdownHandle
    count: viser.GuiNumberHandle
    seed: viser.GuiNumberHandle
    rotation: viser.GuiTextHandle
    distance: viser.GuiTextHandle
    laws: viser.GuiDropdownHandle
    buttons: viser.GuiButtonGroupHandle
    progress: viser.GuiProgressBarHandle
    status: viser.GuiMarkdownHandle
    image: viser.GuiImageHandle
    summary: viser.GuiMarkdownHandle
    cell: viser.GuiNumberHandle
    cell_info: viser.GuiMarkdownHandle
    cell_buttons: viser.GuiButtonGroupHandle


def make_map_handles(gui: viser.GuiApi, options: MapOptions) -> MapHandles:
    """Build the tab's handles in the current GUI container."""
    intro = gui.add_markdown(
        "Every start run with the current settings (free-flying camera, ideal points), "
        "batched in a background process; the live lab carries on meanwhile."
    )
    mode = gui.add_dropdown(
        "Starts", MODES, initial_value=options.mode, hint="random: the half space in front "
        "of the board, every mark seen · grid: turn about the optical axis × distance",
    )  # fmt: skip
    count = gui.add_number("random starts", options.count, min=1, max=MAX_RANDOM_STARTS, step=1)
    seed = gui.add_number("seed", options.seed, min=0, step=1)
    rotation = gui.add_text("rotation (deg)", options.rotation, hint="grid: START:STOP:COUNT")
    distance = gui.add_text("distance (m)", options.distance, hint="grid: START:STOP:COUNT")
    laws = gui.add_dropdown("Laws", LAW_CHOICES, initial_value=LAW_CHOICES[0])
    buttons = gui.add_button_group("Map", ("Compute", "Cancel"))
    progress = gui.add_progress_bar(0.0, visible=False)
    status = gui.add_markdown("*no map yet: Compute*")
    blank = np.full((40, 360, 3), 255, np.uint8)
    image = gui.add_image(blank, label="convergence map", format="png", visible=False)
    summary = gui.add_markdown("")
    cell = gui.add_number("start", 0, min=0, max=0, step=1, disabled=True, hint="ringed on the map")
    cell_info = gui.add_markdown("")
    cell_buttons = gui.add_button_group("Pick", ("◀ failure", "failure ▶", "Load into lab"))
    handles = MapHandles(
        intro, mode, count, seed, rotation, distance, laws, buttons, progress, status,
        image, summary, cell, cell_info, cell_buttons,
    )  # fmt: skip
    _enable_mode(handles, options.mode)
    return handles


def _enable_mode(h: MapHandles, mode: str) -> None:
    random = mode == "random"
    for handle, disabled in ((h.count, not random), (h.seed, not random)):
        handle.disabled = disabled
    for handle in (h.rotation, h.distance):
        handle.disabled = random


class MapTab:
    """The Map tab of one lab: its handles, its job, the computed map."""

    def __init__(self, gui: viser.GuiApi, options: MapOptions | None = None) -> None:
        self.handles = make_map_handles(gui, options or MapOptions())
        self._requests: queue.SimpleQueue[str] = queue.SimpleQueue()
        self.job: MapJob | None = None
        self.result: MapResult | None = None
        self._desired_pose = np.eye(4)  # the goal the shown map was computed for
        self._shown: JobState | None = None
        self._cell_dirty = False
        self._wire()

    def _wire(self) -> None:
        h = self.handles

        @h.buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            self._requests.put(str(event.target.value).lower())

        @h.cell_buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            value = str(event.target.value)
            self._requests.put({"◀ failure": "previous", "failure ▶": "next"}.get(value, "load"))

        @h.cell.on_update
        def _(_event: viser.GuiEvent) -> None:
            self._cell_dirty = True

        @h.mode.on_update
        def _(_event: viser.GuiEvent) -> None:
            self._requests.put("mode")

    def request(self, name: str) -> None:
        """Queue a request as a button would: compute, cancel, previous, next, load."""
        self._requests.put(name)

    def read_options(self, current_law: str) -> MapOptions:
        h = self.handles
        laws = LAWS if h.laws.value == LAW_CHOICES[0] else (current_law,)
        return MapOptions(
            mode=str(h.mode.value),
            count=int(h.count.value),
            seed=int(h.seed.value),
            rotation=str(h.rotation.value),
            distance=str(h.distance.value),
            laws=tuple(laws),
        )

    # -- the session's thread -----------------------------------------------------------
    def tick(self, lab: LabHooks) -> None:
        """Apply the queued requests, follow the job, refresh the handles that changed."""
        while True:
            try:
                name = self._requests.get_nowait()
            except queue.Empty:
                break
            self._apply(name, lab)
        if self.job is not None:
            state = self.job.state()
            if state != self._shown:
                self._show_state(state)
        if self._cell_dirty:
            self._cell_dirty = False
            self._show_cell()

    def _apply(self, name: str, lab: LabHooks) -> None:
        h = self.handles
        if name == "mode":
            _enable_mode(h, str(h.mode.value))
        elif name == "compute":
            self._start(lab)
        elif name == "cancel" and self.job is not None:
            self.job.cancel()
        elif name in ("previous", "next") and self.result is not None:
            scenario = lab.current_scenario()
            law = scenario.law if scenario is not None else next(iter(self.result.results))
            if law not in self.result.results:
                law = next(iter(self.result.results))
            step = 1 if name == "next" else -1
            found = self.result.next_failure(int(h.cell.value), law, step)
            if found is None:
                self._say(f"{law} converged from every start of the map.")
            else:
                h.cell.value = found
                self._cell_dirty = True
        elif name in ("previous", "next", "load") and self.result is None:
            self._say("*no map yet: Compute one first*")
        elif name == "load" and self.result is not None:
            cell = int(h.cell.value)
            if 0 <= cell < self.result.size:
                lab.load_initial_pose(self.result.initial_poses[cell])
                self._say(f"start {cell} loaded into the lab's initial pose: press Run.")

    def _say(self, text: str) -> None:
        self.handles.status.content = text

    def _start(self, lab: LabHooks) -> None:
        if self.job is not None and not self.job.state().finished:
            self._say("a map is already computing: Cancel it first.")
            return
        scenario = lab.current_scenario()
        if scenario is None:
            self._say("<span style='color:red'>**invalid**</span>: fix the settings first.")
            return
        try:
            mapped, notes = batch_scenario(scenario)
            job = make_job(mapped, self.read_options(scenario.law))
        except ValueError as exc:
            self._say(f"<span style='color:red'>**invalid**</span>: {exc}")
            return
        self._desired_pose = scenario.desired_pose
        self.job = MapJob(job, notes)
        self._shown = None

    def _show_state(self, state: JobState) -> None:
        h = self.handles
        self._shown = state
        h.progress.visible = not state.finished
        h.progress.value = float(np.clip(100.0 * state.fraction, 0.0, 100.0))
        word = {"error": "red", "cancelled": "orange"}.get(state.phase)
        head = f"<span style='color:{word}'>**{state.phase}**</span>" if word else state.phase
        if state.phase == "done":
            head = "**done**"
        self._say(f"{head}: {state.text}")
        if state.result is not None and state.finished:
            self._show_result(state.result)

    def _show_result(self, result: MapResult) -> None:
        h = self.handles
        h.summary.content = summary_markdown(result)
        h.cell.max = result.size - 1
        if int(h.cell.value) > result.size - 1:
            h.cell.value = 0
        h.cell.disabled = False
        self._show_cell(result)
        h.image.visible = True
        self.result = result  # last: whoever sees it sees the handles updated

    def _show_cell(self, result: MapResult | None = None) -> None:
        result = result or self.result
        if result is None:
            return
        h = self.handles
        cell = int(h.cell.value)
        h.image.image = marked_map(result, cell)
        h.cell_info.content = cell_markdown(result, cell, self._desired_pose)

    def close(self) -> None:
        """Cancel a map still computing (its process ends within CANCEL_GRACE_S)."""
        if self.job is not None:
            self.job.cancel()
