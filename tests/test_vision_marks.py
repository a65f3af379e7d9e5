"""Rendered marks and their centres of gravity: extracted vs the exact ellipse centre and
vs the projected mark centre (the perspective bias), association, lost and merged marks."""

from __future__ import annotations

import numpy as np
import pytest

from vs25.ellipse import mark_ellipses
from vs25.errors import DegenerateInput
from vs25.marks import LOST_STATES, MERGED, MarkTracker, detect_blobs, match_by_homography
from vs25.render import BOARD_LEVEL, MARK_LEVEL, BoardRenderer

from .conftest import random_visible_pose

RADIUS = 0.006


@pytest.fixture(scope="module")
def renderer(paper) -> BoardRenderer:
    return BoardRenderer(paper.target_points[:, :2], RADIUS)


def _poses(paper, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(5)
    return [paper.desired_pose, paper.initial_pose] + [
        random_visible_pose(rng, paper) for _ in range(count)
    ]


def _centroid_differences(paper, renderer, weighting, blur=0.0, noise=0.0):
    """(extracted − ellipse centre, ellipse centre − projected centre) norms over the
    marks wholly inside the image, px."""
    rng = np.random.default_rng(1)
    to_ellipse, bias = [], []
    for oMc in _poses(paper, 25):
        ell = mark_ellipses(paper.camera, oMc, paper.target_points[:, :2], RADIUS)
        img = renderer.render(paper.camera, oMc, blur, noise, rng)
        blobs = detect_blobs(img, weighting=weighting, margin_px=2 + int(np.ceil(3 * blur)))
        inside = (
            (ell.bbox_px[:, :2] > 3).all(axis=1)
            & (ell.bbox_px[:, 2] < 636)
            & (ell.bbox_px[:, 3] < 476)
        )
        for j in np.flatnonzero(inside & ell.in_front):
            d = np.linalg.norm(blobs.centroids_px - ell.centres_px[j], axis=1)
            to_ellipse.append(d.min())
            bias.append(np.linalg.norm(ell.centres_px[j] - ell.projected_px[j]))
    return np.array(to_ellipse), np.array(bias)


@pytest.mark.parametrize(
    ("weighting", "blur", "noise", "tolerance"),
    [("intensity", 0.0, 0.0, 0.02), ("binary", 0.0, 0.0, 0.3), ("intensity", 1.0, 10.0, 0.1)],
)
def test_extracted_centroids_match_the_exact_ellipse_centre(
    paper, renderer, weighting, blur, noise, tolerance
) -> None:
    to_ellipse, bias = _centroid_differences(paper, renderer, weighting, blur, noise)
    print(
        f"\n[{weighting}, blur {blur} px, noise {noise}] over {len(bias)} marks: "
        f"|extracted − ellipse centre| median {np.median(to_ellipse):.4f} max "
        f"{to_ellipse.max():.4f} px; |ellipse centre − projected centre| (the perspective "
        f"bias) median {np.median(bias):.3f} max {bias.max():.3f} px"
    )
    assert to_ellipse.max() < tolerance
    # The bias is real: the centre of gravity is not the projection of the mark's centre.
    assert bias.max() > 5 * np.median(to_ellipse)


def test_fronto_parallel_marks_have_no_perspective_bias(paper) -> None:
    ell = mark_ellipses(paper.camera, paper.desired_pose, paper.target_points[:, :2], RADIUS)
    assert np.allclose(ell.centres_px, ell.projected_px, atol=1e-9)
    # A mark 6 mm across at 20 cm with f = 800: radius 24 px.
    assert np.allclose(ell.bbox_px[:, 2] - ell.bbox_px[:, 0], 48.0, atol=1e-6)


def test_first_image_is_matched_and_tracking_follows(paper, renderer) -> None:
    teach = MarkTracker(paper.target_points[:, :2])
    desired = teach.update(renderer.render(paper.camera, paper.desired_pose))
    assert desired.ok.all()
    tracker = MarkTracker(desired.points_px)
    ell = mark_ellipses(paper.camera, paper.initial_pose, paper.target_points[:, :2], RADIUS)
    first = tracker.update(renderer.render(paper.camera, paper.initial_pose))
    assert first.ok.all()
    assert np.abs(first.points_px - ell.centres_px).max() < 0.02  # mark j is blob j


def test_a_lost_mark_is_reported(paper, renderer) -> None:
    tracker = MarkTracker(paper.target_points[:, :2])
    img = renderer.render(paper.camera, paper.desired_pose)
    good = tracker.update(img)
    u, v = np.round(good.points_px[3]).astype(int)
    img[v - 30 : v + 31, u - 30 : u + 31] = BOARD_LEVEL  # mark 3 hidden
    m = tracker.update(img)
    assert m.states[3] == "lost" and m.lost and np.isnan(m.points_px[3]).all()
    assert sum(s == "ok" for s in m.states) == 6
    assert "mark(s) 3 lost" in m.describe()


def test_merged_marks_are_reported(paper, renderer) -> None:
    tracker = MarkTracker(paper.target_points[:, :2])
    img = renderer.render(paper.camera, paper.desired_pose)
    good = tracker.update(img)
    a, b = np.round(good.points_px[[3, 6]]).astype(int)  # the two closest marks
    img[min(a[1], b[1]) - 25 : max(a[1], b[1]) + 26, min(a[0], b[0]) : max(a[0], b[0]) + 1] = (
        MARK_LEVEL
    )
    m = tracker.update(img)
    assert m.lost
    assert m.states[3] in LOST_STATES and m.states[6] in LOST_STATES
    assert MERGED in m.states
    assert all(s == "ok" for j, s in enumerate(m.states) if j not in (3, 6))


def test_a_symmetric_board_cannot_be_matched_unambiguously() -> None:
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(DegenerateInput, match="symmetric"):
        match_by_homography(square, 100.0 * square + 50.0, gate_px=5.0)


def test_too_few_blobs_to_match() -> None:
    ref = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.3, 0.6]])
    with pytest.raises(DegenerateInput, match="lost or merged"):
        match_by_homography(ref, ref[:4] * 100.0, gate_px=5.0)


def test_rendering_is_deterministic_for_a_seed(paper, renderer) -> None:
    a = renderer.render(paper.camera, paper.initial_pose, 1.0, 8.0, np.random.default_rng(3))
    b = renderer.render(paper.camera, paper.initial_pose, 1.0, 8.0, np.random.default_rng(3))
    c = renderer.render(paper.camera, paper.initial_pose, 1.0, 8.0, np.random.default_rng(4))
    assert a.shape == (480, 640) and a.dtype == np.uint8
    assert np.array_equal(a, b) and not np.array_equal(a, c)
