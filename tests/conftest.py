"""Shared fixtures: the paper's scenario and helpers to build random geometry."""

from __future__ import annotations

import numpy as np
import pytest

from vs25.camera import project
from vs25.lie import make_pose
from vs25.presets import load_scenario
from vs25.scenario import Scenario


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario("paper")


def random_visible_pose(rng: np.random.Generator, scenario: Scenario) -> np.ndarray:
    """oMc of a camera in front of the board (O's z < 0 side) that sees every mark."""
    while True:
        dist = rng.uniform(0.1, 0.6)
        tilt = np.radians(rng.uniform(0.0, 70.0))
        az = rng.uniform(0.0, 2.0 * np.pi)
        eye = dist * np.array([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)])
        target = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.0])
        z = (target - eye) / np.linalg.norm(target - eye)
        a = rng.normal(size=3)
        x = a - (a @ z) * z
        x /= np.linalg.norm(x)
        oMc = make_pose(np.column_stack([x, np.cross(z, x), z]), eye)
        proj = project(scenario.camera, oMc, scenario.target_points)
        if (proj.depths > 0).all() and scenario.camera.inside(proj.pixels_px).all():
            return oMc


@pytest.fixture()
def server():
    """A viser server on a free port (its GUI and scene stand in for a browser tab's)."""
    import viser

    s = viser.ViserServer(port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture()
def lab(server):
    """One lab session (free-flying camera, light meshes) on `server`, closed afterwards."""
    from app.session import LabConfig, Session

    session = Session(server.gui, server.scene, LabConfig(light_meshes=True), server.atomic)
    yield session
    session.close()
