"""The lab in a real browser: Debian's chromium through Playwright, server in-process.

One module-scoped server (the Panda, collision meshes) and browser; the tests run in
order on the same first tab, and wait on the server-side state, never on fixed sleeps.
"""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from app.browser import CANVAS, chromium_available, launch, slider
from app.lab import LabServer
from app.session import LabConfig

pytestmark = pytest.mark.skipif(
    not chromium_available(),
    reason="/usr/bin/chromium is not installed (apt-get install -y chromium; CI installs it)",
)

VIEWPORT = {"width": 1280, "height": 800}


@pytest.fixture(scope="module")
def lab():
    server = LabServer(LabConfig(robot="panda", light_meshes=True), port=0)
    yield server
    server.stop()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


@pytest.fixture(scope="module")
def context(browser):
    ctx = browser.new_context(viewport=VIEWPORT)
    yield ctx
    ctx.close()


@pytest.fixture(scope="module")
def tab(lab, context):
    """The first tab and its server-side session."""
    page = context.new_page()
    page.goto(lab.url)
    page.locator(CANVAS).wait_for(timeout=60_000)
    (session,) = lab.wait_for_sessions(1)
    assert session.wait_for(lambda s: s.frames > 0 and s.sim is not None, 30)
    return page, session


def _canvas_pixels(page) -> np.ndarray:
    from PIL import Image

    png = page.locator(CANVAS).screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def _until(predicate, timeout: float = 20.0, every: float = 0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    return predicate()


def test_scene_renders_and_arm_can_be_hidden(tab):
    page, session = tab
    before = _canvas_pixels(page)
    assert before.std() > 5.0, "the 3-D canvas is blank"
    page.get_by_label("Show arm").uncheck()
    assert session.wait_for(lambda s: not s.controls.show_arm.value and not s.scene.arm_visible)
    diff = _until(lambda: float(np.abs(_canvas_pixels(page) - before).mean()) > 1.0, 20, 0.3)
    assert diff, "hiding the arm did not change the rendered pixels"
    page.get_by_label("Show arm").check()
    assert session.wait_for(lambda s: s.scene.arm_visible)


def _select(page, label: str, option: str) -> None:
    page.get_by_label(label).click()
    page.get_by_role("option", name=option, exact=True).click()


def test_paper_preset_runs_to_convergence_with_plots(tab):
    page, session = tab
    _select(page, "Preset", "near-goal")
    assert session.wait_for(lambda s: s.preset == "near-goal" and s.status.word == "ready")
    _select(page, "Preset", "paper")
    assert session.wait_for(lambda s: s.preset == "paper" and s.status.word == "ready")
    assert session.controls.rotation_deg[2].value == pytest.approx(96.1)
    session.controls.speed.value = 5.0  # the run takes 6.6 s of simulated time
    page.get_by_role("button", name="Run", exact=True).click()
    assert session.wait_for(lambda s: s.status.word == "converged", 60), session.status
    assert session.status.iteration == 66
    assert session.wait_for(lambda s: s.plots.shown == 66)
    for handle in session.plots.handles.values():
        assert len(handle.data[0]) == 66
    page.get_by_text("converged", exact=False).first.wait_for(timeout=10_000)


def test_gain_slider_changes_the_server_value(tab):
    page, session = tab
    assert session.controls.gain.value == pytest.approx(1.0)
    thumb = slider(page, session.controls.gain)
    thumb.focus()
    thumb.press("ArrowRight")
    thumb.press("ArrowRight")
    assert session.wait_for(lambda s: s.controls.gain.value == pytest.approx(1.1))
    assert session.wait_for(lambda s: s.scenario is not None and abs(s.scenario.gain - 1.1) < 1e-9)


def test_a_second_tab_has_its_own_lab(lab, context, tab):
    _page, first = tab
    first_steps = len(first.sim.steps)
    page2 = context.new_page()
    page2.goto(lab.url)
    page2.locator(CANVAS).wait_for(timeout=60_000)
    sessions = lab.wait_for_sessions(2)
    (second,) = [s for s in sessions if s is not first]
    assert second.wait_for(lambda s: s.frames > 0 and s.status.word == "ready")
    assert second.controls.gain.value == pytest.approx(1.0)  # the first tab's 1.1 stays there
    page2.get_by_role("button", name="Step", exact=True).click()
    assert second.wait_for(lambda s: s.status.iteration == 1 and s.status.word == "paused")
    assert len(first.sim.steps) == first_steps
    assert first.controls.gain.value == pytest.approx(1.1)
    assert second.scene is not first.scene and second.sim is not first.sim
    page2.close()
    assert _until(lambda: len(lab.sessions) == 1, 10)


def test_unreachable_initial_pose_then_reset(tab):
    page, session = tab
    tz = slider(page, session.controls.translation_cm[2])
    tz.focus()
    tz.press("Home")  # tz = −50 cm: the board leaves the image (or the Panda's reach)
    assert session.wait_for(lambda s: s.status.word in ("invalid", "unreachable"), 20)
    assert session.sim is None
    page.get_by_text(session.status.word, exact=False).first.wait_for(timeout=10_000)
    page.get_by_role("button", name="Run", exact=True).click()  # nothing to run: no crash
    page.get_by_role("button", name="Reset", exact=True).click()
    assert session.wait_for(lambda s: s.status.word == "ready" and s.sim is not None, 20)
    assert session.controls.translation_cm[2].value == pytest.approx(-5.9)
    session.controls.speed.value = 20.0
    page.get_by_role("button", name="Run", exact=True).click()
    assert session.wait_for(lambda s: s.status.word == "converged", 60), session.status


def _pane_pixels(page) -> np.ndarray:
    """The virtual camera image as the browser shows it (RGB, displayed size)."""
    from PIL import Image

    pane = page.get_by_text("virtual camera image", exact=True).locator("xpath=following::img[1]")
    png = pane.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def _table_corner(img: np.ndarray) -> np.ndarray:
    """The bottom-right corner of the pane: the table at the paper's initial pose."""
    h, w = img.shape[:2]
    return img[int(0.84 * h) : int(0.97 * h), int(0.88 * w) : int(0.98 * w)]


def test_rendered_image_in_the_pane_and_decomposition_ghosts_in_the_scene(tab):
    page, session = tab
    page.get_by_role("button", name="Reset", exact=True).click()
    assert session.wait_for(
        lambda s: s.status.word == "ready" and s.scenario.measurement == "ideal"
    )

    def corner_noise() -> float:  # the largest per-channel std of the table corner
        return float(_table_corner(_pane_pixels(page)).std(axis=(0, 1)).max())

    assert _until(lambda: corner_noise() < 3.0), "the drawn (ideal) pane shows a flat table"
    session.controls.intensity_noise.value = 25.0  # grey levels; greyed out until "image"
    _select(page, "Measurement", "image")
    assert session.wait_for(
        lambda s: s.scenario.measurement == "image" and s.status.word == "ready"
    )
    assert session.scenario.intensity_noise == 25.0
    assert _until(lambda: corner_noise() > 6.0, 20, 0.3), "the pane shows no rendered image"
    grey = _table_corner(_pane_pixels(page)).mean(axis=(0, 1))
    assert np.ptp(grey) < 4.0 and abs(grey.mean() - 92.0) < 10.0  # the rendered grey table

    for k in (1, 2, 3):
        page.get_by_role("button", name="Step", exact=True).click()
        assert session.wait_for(lambda s, k=k: s.status.iteration == k, 20), session.status
    g = session.ghosts
    assert session.wait_for(lambda s: s.ghosts.shown == 2, 10)
    assert all(h.visible for h in (*g.planes[:2], *g.cameras[:2], *g.labels[:2]))
    assert sum(c == (255, 140, 0) for c in g._colors[:2]) == 1  # one highlighted
    page.wait_for_timeout(1500)  # the software renderer draws the ghosts
    before = _canvas_pixels(page)
    page.get_by_label("Show decomposition").uncheck()
    assert session.wait_for(lambda s: s.ghosts.shown == 0 and not any(c.visible for c in g.cameras))

    def changed() -> float:
        return float((np.abs(_canvas_pixels(page) - before).max(axis=2) > 40).mean())

    assert _until(lambda: changed() > 2e-4, 20, 0.3), "hiding the ghosts changed no pixel"
    page.get_by_label("Show decomposition").check()
    assert session.wait_for(lambda s: s.ghosts.shown == 2)


def test_map_tab_and_side_by_side(tab):
    page, session = tab
    page.get_by_role("tab", name="Map").click()
    starts = page.get_by_label("random starts")
    starts.fill("50")
    starts.press("Tab")
    assert session.wait_for(lambda s: s.map_tab.handles.count.value == 50)
    page.get_by_role("button", name="Compute", exact=True).click()
    assert session.wait_for(lambda s: s.map_tab.result is not None, 60), (
        session.map_tab.handles.status.content
    )
    assert session.map_tab.result.size == 50
    shown = page.get_by_text("convergence map", exact=True).locator("xpath=following::img[1]")
    shown.wait_for(timeout=20_000)
    box = shown.bounding_box()
    assert box is not None and box["height"] > 2 * box["width"]  # three panels, stacked
    page.get_by_text("% converged", exact=False).first.wait_for(timeout=10_000)

    page.get_by_role("tab", name="Compare").click()
    before = _canvas_pixels(page)
    page.get_by_role("button", name="Run the three laws").click()
    assert session.wait_for(lambda s: s.compare.runs is not None, 60), (
        session.compare.status.content
    )
    assert len(session.compare.ghosts.nodes) >= 6

    def changed() -> float:  # the ghost paths, frusta and labels in the 3-D view
        return float((np.abs(_canvas_pixels(page) - before).max(axis=2) > 40).mean())

    assert _until(lambda: changed() > 2e-4, 20, 0.3), "the ghosts changed no pixel"
    table = page.locator("table").filter(has_text="closest to border")
    table.wait_for(timeout=10_000)
    text = table.inner_text().replace("\u200b", "")
    for word in ("2½-D", "IBVS", "PBVS", session.compare.runs[0].status):
        assert word in text, text
    page.get_by_role("button", name="Reset", exact=True).click()
    assert session.wait_for(lambda s: s.compare.runs is None and not s.compare.ghosts.nodes)
