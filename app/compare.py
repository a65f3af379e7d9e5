"""Side by side: 2½-D, IBVS and PBVS from the lab's current initial pose.

Three single runs (`vs25.simulation`, the lab's carrier, every setting the same but the
law) in a background thread; then three ghost camera trajectories in the 3-D scene (one
colour per law, a label at each end, a ghost frustum at each final pose), each law's image
trajectories (a strip of three small virtual images), and a comparison table: status,
images, final error, camera path length, closest approach to the image border. Cleared
when the lab resets or its settings change (a result computed for older settings is
dropped). Callbacks only raise flags; `tick(lab)` runs in the session's thread.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

import cv2
import numpy as np
import viser

from app.carriers import make_carrier
from app.image_pane import Board, ImageLayers, draw_virtual_image
from app.lab_hooks import LabHooks
from app.scene import add_frustum, pose_args
from vs25.camera import project
from vs25.control import LAWS
from vs25.scenario import Scenario
from vs25.simulation import RunResult, Simulation

log = logging.getLogger(__name__)

# One colour per law (RGB), distinct from the live camera (red), the goal (green) and the
# decomposition ghosts (orange, violet).
LAW_COLORS = {"2.5d": (0, 160, 255), "ibvs": (230, 0, 180), "pbvs": (200, 170, 0)}
LAW_NAMES = {"2.5d": "2½-D", "ibvs": "IBVS", "pbvs": "PBVS"}
STRIP_SIZE = (320, 240)  # each law's image in the strip [px]


@dataclass(frozen=True)
class LawRun:
    """One law's run from the shared start, and its measures."""

    law: str
    result: RunResult | None  # None when the run could not start (error holds why)
    error: str = ""

    @property
    def status(self) -> str:
        return self.result.status if self.result is not None else "error"

    @property
    def centres_o(self) -> np.ndarray:
        """(k, 3) the camera centres image by image, in O."""
        if self.result is None or not self.result.steps:
            return np.zeros((0, 3))
        return np.array([st.pose[:3, 3] for st in self.result.steps])

    @property
    def path_length_m(self) -> float:
        c = self.centres_o
        return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum()) if len(c) > 1 else 0.0

    @property
    def min_margin_px(self) -> float:
        """Over the run, the smallest distance of a measured point in front of the camera to
        the image border (negative: outside), as the batch's min_margin_px."""
        if self.result is None or not self.result.steps:
            return float("nan")
        s = self.result.scenario
        w, h = s.camera.width, s.camera.height
        best = np.inf
        for st in self.result.steps:
            px = np.asarray(st.points_px, dtype=float)
            depths = project(s.camera, st.pose, s.target_points).depths
            border = np.minimum(
                np.minimum(px[:, 0], w - px[:, 0]), np.minimum(px[:, 1], h - px[:, 1])
            )
            border = border[(depths > 0.0) & np.isfinite(border)]
            if border.size:
                best = min(best, float(border.min()))
        return best if np.isfinite(best) else float("nan")


def run_laws_from(scenario: Scenario, laws: tuple[str, ...] = LAWS) -> list[LawRun]:
    """Each law run to its end from scenario's start, on scenario's carrier. A run that
    cannot start (e.g. the arm cannot reach the pose) gives its error, not an exception."""
    out = []
    for law in laws:
        try:
            s = scenario.with_changes(law=law)
            out.append(LawRun(law, Simulation(s, make_carrier(s)).run()))
        except ValueError as exc:
            out.append(LawRun(law, None, f"{getattr(exc, 'status', 'invalid')}: {exc}"))
    return out


def comparison_markdown(runs: list[LawRun]) -> str:
    """The comparison table (markdown), one row per law, its colour as the legend."""
    head = (
        "| law | status | images | final error (px) | path (cm) | closest to border (px) |\n"
        "| --- | --- | --- | --- | --- | --- |"
    )
    rows = []
    for r in runs:
        red, green, blue = LAW_COLORS.get(r.law, (0, 0, 0))
        swatch = f"<span style='color:#{red:02x}{green:02x}{blue:02x}'>■</span>"
        name = f"{swatch} {LAW_NAMES.get(r.law, r.law)}"
        if r.result is None:
            rows.append(f"| {name} | {r.error} | – | – | – | – |")
            continue
        err = r.result.final_max_error_px
        margin = r.min_margin_px
        colour = "green" if r.status == "converged" else "red"
        word = r.status.replace("_", "_\u200b")  # a narrow panel may break it there
        rows.append(
            f"| {name} | <span style='color:{colour}'>**{word}**</span> | "
            f"{r.result.iterations} | {'–' if not np.isfinite(err) else f'{err:.2f}'} | "
            f"{100.0 * r.path_length_m:.1f} | "
            f"{'–' if not np.isfinite(margin) else f'{margin:.0f}'} |"
        )
    return "\n".join([head, *rows])


def trajectory_strip(runs: list[LawRun], board: Board) -> np.ndarray:
    """Each law's virtual image at its final pose with its points' image trajectories
    (RGB, STRIP_SIZE each, one above the other, captioned with the law and its status)."""
    tiles = []
    for r in runs:
        w, h = STRIP_SIZE
        if r.result is None or not r.result.steps:
            tile = np.full((h, w, 3), 60, np.uint8)
        else:
            s, steps = r.result.scenario, r.result.steps
            trails = np.array([st.points_px for st in steps])
            layers = ImageLayers(
                desired_px=r.result.desired_px,
                trails_px=trails,
                measured_px=steps[-1].points_px,
                reference_point=s.reference_point,
            )
            img = draw_virtual_image(s.camera, steps[-1].pose, board, layers)
            tile = cv2.resize(img, STRIP_SIZE, interpolation=cv2.INTER_AREA)
        colour = LAW_COLORS.get(r.law, (255, 255, 255))
        cv2.rectangle(tile, (0, 0), (w - 1, 28), (30, 30, 30), -1)  # the caption's ground
        cv2.rectangle(tile, (0, 0), (w - 1, h - 1), colour, 4)
        text = f"{LAW_NAMES.get(r.law, r.law).replace('½', ' 1/2')}: {r.status}"
        cv2.putText(tile, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
        tiles.append(tile)
    return np.vstack(tiles) if tiles else np.zeros((1, 1, 3), np.uint8)


class CompareGhosts:
    """The three laws' ghost trajectories, final frusta and labels in the 3-D scene."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.nodes: list = []

    def show(self, runs: list[LawRun], wMo: np.ndarray, camera) -> None:
        """Replace the ghosts by those of runs (wMo: the board's frame in the world)."""
        self.clear()
        for r in runs:
            c = r.centres_o
            if len(c) == 0:
                continue
            colour = LAW_COLORS.get(r.law, (255, 255, 255))
            w = c @ wMo[:3, :3].T + wMo[:3, 3]
            if len(w) > 1:
                pts = np.stack([w[:-1], w[1:]], axis=1).astype(np.float32)
                self.nodes.append(
                    self.scene.add_line_segments(
                        f"/compare/{r.law}/path", pts, colors=colour, thickness=0.0015
                    )
                )
            final = wMo @ r.result.steps[-1].pose
            self.nodes.append(
                add_frustum(
                    self.scene, f"/compare/{r.law}/camera", camera, colour, 0.6, **pose_args(final)
                )
            )
            label = f"{LAW_NAMES.get(r.law, r.law)}: {r.status}"
            self.nodes.append(
                self.scene.add_label(f"/compare/{r.law}/label", label, position=w[-1])
            )

    def clear(self) -> None:
        for node in self.nodes:
            node.remove()
        self.nodes = []


class CompareTab:
    """The Compare tab of one lab: a button, the table, the image strip; and the ghosts."""

    def __init__(self, gui: viser.GuiApi, scene: viser.SceneApi) -> None:
        gui.add_markdown(
            "2½-D, IBVS and PBVS from the current initial pose, every other setting the same."
        )
        self.button = gui.add_button("Run the three laws", icon=viser.Icon.COLUMNS_3)
        self.status = gui.add_markdown("")
        self.table = gui.add_markdown("")
        blank = np.zeros((3 * STRIP_SIZE[1], STRIP_SIZE[0], 3), np.uint8)
        self.image = gui.add_image(
            blank, label="image trajectories", format="jpeg", jpeg_quality=85, visible=False
        )
        self.ghosts = CompareGhosts(scene)
        self.runs: list[LawRun] | None = None  # what is shown
        self._requested = threading.Event()
        self._clear = threading.Event()
        self._lock = threading.Lock()
        self._generation = 0  # bumped by clear(): a result for older settings is dropped
        self._pending: tuple[int, list[LawRun] | None, str] | None = None
        self._busy = False
        self.button.on_click(lambda _event: self._requested.set())

    def request(self) -> None:
        """As the button: run the three laws."""
        self._requested.set()

    def clear(self) -> None:
        """Forget the comparison (the lab reset or its settings changed)."""
        with self._lock:
            self._generation += 1
        self._clear.set()

    @property
    def busy(self) -> bool:
        return self._busy

    # -- the session's thread -----------------------------------------------------------
    def tick(self, lab: LabHooks) -> None:
        if self._clear.is_set():
            self._clear.clear()
            self._show_cleared()
        if self._requested.is_set():
            self._requested.clear()
            self._start(lab)
        with self._lock:
            pending, self._pending = self._pending, None
            current = self._generation
        if pending is not None:
            self._busy = False
            generation, runs, error = pending
            if generation != current:
                self.status.content = "*the settings changed: run the three laws again*"
            elif runs is None:
                self.status.content = f"<span style='color:red'>**error**</span>: {error}"
            else:
                self._show(runs, lab)

    def _start(self, lab: LabHooks) -> None:
        if self._busy:
            self.status.content = "*already running the three laws…*"
            return
        scenario = lab.current_scenario()
        if scenario is None:
            self.status.content = (
                "<span style='color:red'>**invalid**</span>: fix the settings first."
            )
            return
        with self._lock:
            generation = self._generation
        self._busy = True
        self.status.content = "*running 2½-D, IBVS and PBVS…*"
        threading.Thread(
            target=self._work, args=(scenario, generation), name="vs25-compare", daemon=True
        ).start()

    def _work(self, scenario: Scenario, generation: int) -> None:
        try:
            runs, error = run_laws_from(scenario), ""
        except Exception as exc:  # anything unforeseen becomes the tab's status
            log.exception("side by side failed")
            runs, error = None, f"{type(exc).__name__}: {exc}"
        with self._lock:
            self._pending = (generation, runs, error)

    def _show(self, runs: list[LawRun], lab: LabHooks) -> None:
        scenario = next((r.result.scenario for r in runs if r.result is not None), None)
        self.table.content = comparison_markdown(runs)
        self.image.image = trajectory_strip(runs, lab.task_board())
        self.image.visible = True
        if scenario is not None:
            self.ghosts.show(runs, lab.world_from_target(), scenario.camera)
        self.status.content = "ghost trajectories in the scene; cleared by Reset or a change"
        self.runs = runs  # last: whoever sees it sees the handles updated

    def _show_cleared(self) -> None:
        if self.runs is None:
            return
        self.ghosts.clear()
        self.table.content = ""
        self.image.visible = False
        self.status.content = ""
        self.runs = None
