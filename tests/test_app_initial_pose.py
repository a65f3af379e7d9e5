"""The initial pose's other inputs: roll-pitch-yaw sliders and the 3-D drag handle
(server-side: a drag is simulated by moving the handle and calling the callback's path)."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

import numpy as np
import pytest

from app.scene import pose_args
from app.settings import (
    RPY,
    THETAU,
    rotation_from_rpy,
    rpy_deg_from_thetau_deg,
    rpy_from_rotation,
    thetau_deg_from_rotation_input,
    thetau_deg_from_rpy_deg,
)
from vs25.lie import exp_so3, log_so3, make_pose

PAPER_T_CM = (-3.8, 23.6, -5.9)


def _rot(axis: int, deg: float) -> np.ndarray:
    return exp_so3(np.radians(deg) * np.eye(3)[axis])


def test_rpy_is_rz_ry_rx_and_round_trips_through_thetau():
    rpy = (20.0, -35.0, 110.0)
    R = rotation_from_rpy(np.radians(rpy))
    assert np.allclose(R, _rot(2, 110.0) @ _rot(1, -35.0) @ _rot(0, 20.0), atol=1e-12)
    assert np.allclose(np.degrees(rpy_from_rotation(R)), rpy, atol=1e-9)
    assert rpy_deg_from_thetau_deg((0.0, 0.0, 90.0)) == pytest.approx((0.0, 0.0, 90.0))
    assert thetau_deg_from_rpy_deg((30.0, 0.0, 0.0)) == pytest.approx((30.0, 0.0, 0.0))
    rng = np.random.default_rng(4)
    thetaus = [rng.uniform(-1.0, 1.0, 3) * 100.0 for _ in range(200)]
    thetaus += [(0.0, 90.0, 0.0), (10.0, -90.0, 5.0), (0.0, 0.0, 179.9), (0.0, 0.0, 0.0)]
    for thetau in thetaus:  # including the gimbal lock (pitch ±90°) and θ near 180°
        rpy = rpy_deg_from_thetau_deg(thetau)
        assert -90.0 - 1e-9 <= rpy[1] <= 90.0 + 1e-9
        assert np.abs(rpy).max() <= 180.0 + 1e-9  # always inside the sliders' range
        back = thetau_deg_from_rpy_deg(rpy)
        assert np.allclose(exp_so3(np.radians(back)), exp_so3(np.radians(thetau)), atol=1e-9)
    assert thetau_deg_from_rotation_input((1.0, 2.0, 3.0), THETAU) == (1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match="rotation input"):
        thetau_deg_from_rotation_input((1.0, 2.0, 3.0), "euler")


def test_switching_to_rpy_keeps_the_pose_and_the_run(lab):
    c = lab.controls
    lab.command("step")
    assert lab.wait_for(lambda s: s.status.word == "paused" and s.status.iteration == 1)
    sim, pose = lab.sim, lab.scenario.initial_pose.copy()
    c.rotation_as.value = RPY
    assert lab.wait_for(lambda s: s.controls.rotation_shown == RPY)
    assert [h.label for h in c.rotation_deg] == ["roll (deg)", "pitch (deg)", "yaw (deg)"]
    assert "Rz(yaw)·Ry(pitch)·Rx(roll)" in c.rotation_deg[0].hint
    rpy = [h.value for h in c.rotation_deg]
    assert rpy == pytest.approx(rpy_deg_from_thetau_deg((28.1, -34.0, 96.1)))
    assert lab.sim is sim and lab.status.word == "paused"  # no restart: the same pose
    assert np.allclose(lab.controls.read().thetau_deg, (28.1, -34.0, 96.1), atol=1e-9)
    # moving a slider in RPY restarts from the pose those angles give
    c.rotation_deg[2].value = rpy[2] + 10.0
    assert lab.wait_for(lambda s: s.sim is not sim and s.status.word == "ready")
    cdRc0 = (np.linalg.inv(lab.scenario.desired_pose) @ lab.scenario.initial_pose)[:3, :3]
    want = rotation_from_rpy(np.radians([rpy[0], rpy[1], rpy[2] + 10.0]))
    assert np.allclose(cdRc0, want, atol=1e-9)
    pose, sim = lab.scenario.initial_pose.copy(), lab.sim
    c.rotation_as.value = THETAU  # and back
    assert lab.wait_for(lambda s: s.controls.rotation_shown == THETAU)
    assert c.rotation_deg[0].label == "θux (deg)"
    assert lab.sim is sim
    thetau = np.degrees(log_so3(cdRc0))
    assert [h.value for h in c.rotation_deg] == pytest.approx(thetau)
    lab.controls.gain.value = 1.5  # a restart from the θu sliders: the same start
    assert lab.wait_for(lambda s: s.scenario.gain == 1.5 and s.status.word == "ready")
    assert np.allclose(lab.scenario.initial_pose, pose, atol=1e-9)


def _drag_to(lab, t_cm, thetau_deg, callback: bool = False) -> np.ndarray:
    """Move the handle to the start (t_cm, θu deg) from the goal and report it as a drag."""
    oMc0 = lab.base.desired_pose @ make_pose(
        exp_so3(np.radians(thetau_deg)), np.asarray(t_cm) / 100.0
    )
    handle = lab.scene.handle
    pose = pose_args(lab.scene.wMo @ oMc0)
    handle.wxyz, handle.position = pose["wxyz"], pose["position"]
    if callback:  # through the callback viser calls (async, on its event loop)
        cb = handle._impl_aux.update_cb[0]
        asyncio.run(cb(SimpleNamespace(client_id=7, phase="update", target=handle)))
    else:
        lab.drag_initial_camera(handle.wxyz, handle.position)
    return oMc0


@pytest.fixture()
def ready_lab(lab):
    assert lab.wait_for(lambda s: s.status.word == "ready" and s.scene.handle.visible)
    assert np.allclose(
        lab.scene.handle.position, (lab.scene.wMo @ lab.scenario.initial_pose)[:3, 3]
    )
    return lab


def test_dragging_the_handle_moves_the_sliders_and_the_start(ready_lab):
    lab = ready_lab
    with lab.lock:  # many events between two frames: only the latest one is applied
        for dx in (0.0, 1.0, 2.0):
            _drag_to(lab, (dx, 15.0, -3.0), (20.0, -25.0, 90.0))
        oMc0 = _drag_to(lab, (2.0, 15.0, -3.0), (20.0, -25.0, 80.0), callback=True)
        sent = lab.scene.handle.position.copy()
    assert lab.wait_for(
        lambda s: s.status.word == "ready" and np.allclose(s.scenario.initial_pose, oMc0)
    ), lab.status
    assert np.allclose(lab.scenario.initial_pose, oMc0, atol=1e-9)
    values = [h.value for h in (*lab.controls.translation_cm, *lab.controls.rotation_deg)]
    assert values == pytest.approx((2.0, 15.0, -3.0, 20.0, -25.0, 80.0))
    assert np.array_equal(lab.scene.handle.position, sent)  # not sent back to the dragger
    handle = lab.scene.handle
    handle.position = handle.position + 0.05
    ignored = SimpleNamespace(client_id=None, phase="update", target=handle)
    asyncio.run(handle._impl_aux.update_cb[0](ignored))  # not from a browser: ignored
    frames = lab.frames
    lab.command("pause")  # a frame: the one that would apply it
    assert lab.wait_for(lambda s: s.frames > frames)
    assert np.allclose(lab.scenario.initial_pose, oMc0, atol=1e-9)
    # in RPY the sliders show the dragged rotation as roll-pitch-yaw
    lab.controls.rotation_as.value = RPY
    assert lab.wait_for(lambda s: s.controls.rotation_shown == RPY)
    oMc0 = _drag_to(lab, (1.0, 15.0, -3.0), (20.0, -25.0, 90.0))
    assert lab.wait_for(lambda s: np.allclose(s.scenario.initial_pose, oMc0, atol=1e-9))
    rpy = rpy_deg_from_thetau_deg((20.0, -25.0, 90.0))
    assert [h.value for h in lab.controls.rotation_deg] == pytest.approx(rpy)


def test_an_invalid_drag_is_a_status_and_reset_recovers(ready_lab):
    lab = ready_lab
    start = lab.scenario.initial_pose.copy()
    _drag_to(lab, (40.0, 0.0, -40.0), (0.0, 0.0, 0.0))  # the board leaves the image
    assert lab.wait_for(lambda s: s.status.word == "invalid"), lab.status
    assert "outside the image" in lab.status.message and lab.sim is None
    assert lab.controls.translation_cm[0].value == pytest.approx(40.0)
    assert lab.scene.handle.visible  # where it was dragged: drag it back, or Reset
    lab.command("reset")
    assert lab.wait_for(lambda s: s.status.word == "ready" and s.sim is not None)
    assert lab.controls.translation_cm[0].value == pytest.approx(PAPER_T_CM[0])
    assert lab.wait_for(
        lambda s: np.allclose(s.scene.handle.position, (s.scene.wMo @ start)[:3, 3])
    )

    _drag_to(lab, (0.0, 0.0, -80.0), (0.0, 0.0, 90.0))  # beyond the sliders' range
    assert lab.wait_for(lambda s: s.status.word == "invalid"), lab.status
    assert "beyond the sliders' range (tz (cm))" in lab.status.message and lab.sim is None
    assert lab.controls.translation_cm[2].value == -60.0  # clamped
    lab.command("reset")  # back to the last start that worked, not the clamped one
    assert lab.wait_for(lambda s: s.status.word == "ready" and s.sim is not None)
    assert np.allclose(lab.scenario.initial_pose, start, atol=1e-9)
    assert lab.controls.translation_cm[2].value == pytest.approx(PAPER_T_CM[2])


def test_the_handle_hides_once_a_run_began_and_with_its_toggle(ready_lab):
    lab = ready_lab
    lab.command("step")
    assert lab.wait_for(lambda s: s.status.word == "paused" and not s.scene.handle.visible)
    sim, start = lab.sim, lab.scenario.initial_pose.copy()
    _drag_to(lab, (1.0, 15.0, -3.0), (20.0, -25.0, 90.0))  # a late event: ignored
    lab.command("step")
    assert lab.wait_for(lambda s: s.status.iteration == 2)
    assert lab.sim is sim and np.allclose(lab.scenario.initial_pose, start)
    lab.command("reset")
    assert lab.wait_for(lambda s: s.status.word == "ready" and s.scene.handle.visible)
    lab.controls.show_drag_handle.value = False
    assert lab.wait_for(lambda s: not s.scene.handle.visible)
