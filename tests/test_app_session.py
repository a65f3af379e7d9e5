"""One lab's state machine, server-side (no browser): run, errors as statuses, reset."""

from __future__ import annotations

import pytest

from app.session import LabConfig, Session


def _set_pose(session: Session, t_cm, thetau_deg=(0.0, 0.0, 0.0)) -> None:
    for h, v in zip(session.controls.translation_cm, t_cm, strict=True):
        h.value = float(v)
    for h, v in zip(session.controls.rotation_deg, thetau_deg, strict=True):
        h.value = float(v)


def test_paper_converges_and_fills_the_plots(lab):
    assert lab.wait_for(lambda s: s.frames > 0 and s.status.word == "ready")
    lab.controls.speed.value = 20.0
    lab.command("run")
    assert lab.wait_for(lambda s: s.status.word == "converged", 30), lab.status
    assert lab.status.iteration == 66 and lab.status.max_error_px < 0.5
    assert lab.wait_for(lambda s: s.plots.shown == 66)
    lab.command("reset")
    assert lab.wait_for(lambda s: s.status.word == "ready" and s.plots.shown == 0)


def test_step_pause_and_a_change_restarts(lab):
    lab.command("step")
    assert lab.wait_for(lambda s: s.status.word == "paused" and s.status.iteration == 1)
    lab.controls.gain.value = 2.0
    assert lab.wait_for(lambda s: s.status.word == "ready" and s.scenario.gain == 2.0)
    assert len(lab.sim.steps) == 0


def test_a_bad_initial_pose_is_a_status_and_reset_recovers(lab):
    _set_pose(lab, (40.0, 0.0, -40.0))  # the board leaves the image
    assert lab.wait_for(lambda s: s.status.word == "invalid"), lab.status
    assert "outside the image" in lab.status.message and lab.sim is None
    lab.command("run")  # nothing to run, nothing breaks
    lab.command("reset")
    assert lab.wait_for(lambda s: s.status.word == "ready" and s.sim is not None)
    assert lab.controls.translation_cm[0].value == pytest.approx(-3.8)


def test_an_arm_out_of_reach_says_unreachable(server):
    session = Session(
        server.gui, server.scene, LabConfig(robot="panda", light_meshes=True), server.atomic
    )
    try:
        assert session.wait_for(lambda s: s.status.word == "ready" and s.scene.arm_nodes, 20)
        _set_pose(session, (0.0, 0.0, -50.0))  # 70 cm above the board, straight up
        assert session.wait_for(lambda s: s.status.word == "unreachable", 20), session.status
        assert "out of reach of the panda" in session.status.message
        session.command("reset")
        assert session.wait_for(lambda s: s.status.word == "ready", 20)
        session.controls.show_arm.value = False
        assert session.wait_for(lambda s: not s.scene.arm_visible)
    finally:
        session.close()


def test_switching_carrier_and_law(lab):
    lab.controls.law.value = "ibvs"
    assert lab.wait_for(lambda s: s.scenario.law == "ibvs" and s.status.word == "ready")
    lab.controls.speed.value = 20.0
    lab.command("run")
    assert lab.wait_for(lambda s: s.status.word == "features_left_image", 20), lab.status
    assert lab.status.iteration == 6  # images 0..5, the last one lost point(s)
    lab.controls.carrier.value = "ur5"
    assert lab.wait_for(lambda s: s.scenario.robot == "ur5" and s.scene.arm_nodes, 20)
    assert lab.status.word == "ready", lab.status
