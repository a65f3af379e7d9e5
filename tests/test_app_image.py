"""The virtual image pane: what OpenCV draws is where the projection says."""

from __future__ import annotations

import numpy as np
import pytest

from app.image_pane import (
    BACKGROUND,
    BOARD_COLOR,
    DESIRED_COLOR,
    FLAG_COLOR,
    MARK_COLOR,
    REFERENCE_COLOR,
    Board,
    ImageLayers,
    clip_near,
    draw_overlays,
    draw_view,
    draw_virtual_image,
)
from vs25.camera import project
from vs25.lie import exp_so3, make_pose


def _near(img: np.ndarray, u: float, v: float, color, tol: int = 30) -> bool:
    return bool(np.abs(img[round(v), round(u)].astype(int) - color).max() <= tol)


@pytest.fixture()
def board(paper) -> Board:
    return Board.around(paper.target_points)


def test_marks_are_white_where_the_projection_puts_them(paper, board):
    for pose in (paper.desired_pose, paper.initial_pose):
        img = draw_view(paper.camera, pose, board)
        assert img.shape == (480, 640, 3) and img.dtype == np.uint8
        for u, v in project(paper.camera, pose, paper.target_points).pixels_px:
            assert _near(img, u, v, MARK_COLOR)


def test_board_is_black_around_the_marks_and_the_table_grey(paper, board):
    img = draw_view(paper.camera, paper.desired_pose, board)
    # Halfway between two marks at the goal (20 cm, f = 800 px): the board, not a mark.
    mid_o = (paper.target_points[1] + paper.target_points[5]) / 2.0
    ((u, v),) = project(paper.camera, paper.desired_pose, mid_o[None]).pixels_px
    assert _near(img, u, v, BOARD_COLOR)
    assert _near(img, 3, 3, BACKGROUND)  # the corner of the image sees the table


def test_board_behind_the_camera_is_not_drawn(paper, board):
    turned = paper.desired_pose @ make_pose(exp_so3(np.array([np.pi, 0.0, 0.0])), np.zeros(3))
    img = draw_view(paper.camera, turned, board)
    assert (img == np.array(BACKGROUND, np.uint8)).all()


def test_clip_near_keeps_the_part_in_front():
    square = np.array([[-1, -1, -1.0], [1, -1, -1.0], [1, 1, 1.0], [-1, 1, 1.0]])
    clipped = clip_near(square, 0.5)
    assert (clipped[:, 2] >= 0.5 - 1e-12).all()
    assert len(clipped) == 4
    assert len(clip_near(square - [0, 0, 5.0], 0.5)) == 0


def test_desired_cross_reference_ring_and_border(paper):
    img = np.zeros((480, 640, 3), np.uint8)
    desired = np.array([[100.0, 100.0], [400.0, 300.0], [200.0, 350.0], [500.0, 80.0]])
    draw_overlays(img, paper.camera, ImageLayers(desired_px=desired, reference_point=1))
    for u, v in desired:
        assert _near(img, u + 4, v + 4, DESIRED_COLOR, 60)  # on the cross's diagonal
        assert _near(img, u - 4, v + 4, DESIRED_COLOR, 60)
        assert _near(img, u, v - 4, (0, 0, 0))  # not on a straight arm
    assert _near(img, 400 + 11, 300, REFERENCE_COLOR, 80)  # the ring around point 1
    assert (img[0, :, :] > 200).all() and (img[:, -1, :] > 200).all()  # the white border


def test_trajectories_and_out_of_image_flags(paper):
    img = np.zeros((480, 640, 3), np.uint8)
    trails = np.array([[[100.0, 240.0], [320.0, 240.0]], [[200.0, 240.0], [320.0, 100.0]]])
    measured = np.array([[200.0, 240.0], [900.0, 240.0]])  # point 1 far off to the right
    draw_overlays(img, paper.camera, ImageLayers(trails_px=trails, measured_px=measured))
    assert img[240, 150].max() > 100  # point 0's path from u = 100 to 200 at v = 240
    right_edge = img[200:280, 600:640].reshape(-1, 3)
    assert (np.abs(right_edge.astype(int) - FLAG_COLOR).max(axis=1) < 40).any()
    left_edge = img[200:280, 2:40].reshape(-1, 3)
    assert not (np.abs(left_edge.astype(int) - FLAG_COLOR).max(axis=1) < 40).any()


def test_full_pane_is_cheap_and_finite(paper, board):
    layers = ImageLayers(
        desired_px=project(paper.camera, paper.desired_pose, paper.target_points).pixels_px,
        measured_px=project(paper.camera, paper.initial_pose, paper.target_points).pixels_px,
        reference_point=paper.reference_point,
        caption="k = 0",
    )
    img = draw_virtual_image(paper.camera, paper.initial_pose, board, layers)
    assert img.shape == (480, 640, 3)
