"""The virtual camera image, drawn with OpenCV the way the true camera sees the board.

Pure functions of arrays: the black board and its white marks in perspective, the desired
pixels as crosses, every point's image trajectory, the reference point ringed, the image
border, and points outside the image flagged at the border. Images are RGB uint8.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vs25.camera import Intrinsics, points_in_camera

# One colour per target point (RGB), shared with the plots (tab10).
POINT_COLORS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
BACKGROUND = (92, 92, 96)  # the table, seen around the board
BOARD_COLOR = (12, 12, 12)
MARK_COLOR = (255, 255, 255)
DESIRED_COLOR = (0, 200, 0)
REFERENCE_COLOR = (255, 220, 0)
FLAG_COLOR = (255, 40, 40)
BORDER_COLOR = (255, 255, 255)

MARK_RADIUS_M = 0.004  # radius of a white mark on the board [m]
BOARD_MARGIN_M = 0.02  # board edge beyond the outermost marks [m]
_NEAR_M = 1e-3  # near clipping plane [m]
_SHIFT = 4  # OpenCV fixed-point bits for sub-pixel drawing
_FAR_PX = 1e5  # pixel coordinates are clamped to ±this before drawing


def point_color(j: int) -> tuple[int, int, int]:
    """The RGB colour of target point j."""
    return POINT_COLORS[j % len(POINT_COLORS)]


@dataclass(frozen=True)
class Board:
    """The planar target in O: marks (n, 3) at z = 0, the board's corners (4, 3)."""

    marks: np.ndarray
    corners: np.ndarray
    mark_radius_m: float = MARK_RADIUS_M

    @staticmethod
    def around(marks: np.ndarray, margin_m: float = BOARD_MARGIN_M) -> Board:
        """A rectangular board holding marks (n, 3), margin_m beyond the outermost ones."""
        marks = np.asarray(marks, dtype=float)
        lo = marks[:, :2].min(axis=0) - margin_m
        hi = marks[:, :2].max(axis=0) + margin_m
        corners = np.array(
            [[lo[0], lo[1], 0.0], [hi[0], lo[1], 0.0], [hi[0], hi[1], 0.0], [lo[0], hi[1], 0.0]]
        )
        return Board(marks=marks, corners=corners)

    def mark_outline(self, j: int, segments: int = 24) -> np.ndarray:
        """The circle of mark j as a polygon (segments, 3) in O."""
        a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
        ring = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)]) * self.mark_radius_m
        return self.marks[j] + ring


@dataclass(frozen=True)
class ImageLayers:
    """What to draw over the camera's view (each layer can be left out)."""

    desired_px: np.ndarray | None = None  # (n, 2) desired pixels, drawn as crosses
    trails_px: np.ndarray | None = None  # (k, n, 2) measured pixels of the images so far
    measured_px: np.ndarray | None = None  # (n, 2) the latest measurement
    reference_point: int | None = None  # ringed in yellow
    caption: str = ""  # one line at the top left


def clip_near(points_c: np.ndarray, z_near: float = _NEAR_M) -> np.ndarray:
    """The polygon points_c (m, 3) in the camera frame clipped to z ≥ z_near (Sutherland–
    Hodgman); (k, 3), k = 0 when it lies wholly behind the camera."""
    out = []
    m = len(points_c)
    for i in range(m):
        a, b = points_c[i], points_c[(i + 1) % m]
        a_in, b_in = a[2] >= z_near, b[2] >= z_near
        if a_in:
            out.append(a)
        if a_in != b_in:
            s = (z_near - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.array(out).reshape(-1, 3)


def project_camera_points(camera: Intrinsics, points_c: np.ndarray) -> np.ndarray:
    """Pixels (k, 2) of points (k, 3) in the camera frame (all in front of it)."""
    xy = points_c[:, :2] / points_c[:, 2:3]
    return camera.to_pixels(xy)


def _fixed(px: np.ndarray) -> np.ndarray:
    """Pixels (k, 2) as OpenCV fixed-point int32 coordinates."""
    return np.round(np.clip(px, -_FAR_PX, _FAR_PX) * (1 << _SHIFT)).astype(np.int32)


def _fill_polygon_o(
    img: np.ndarray, camera: Intrinsics, oMc: np.ndarray, poly_o: np.ndarray, color
) -> None:
    clipped = clip_near(points_in_camera(oMc, poly_o))
    if len(clipped) >= 3:
        px = project_camera_points(camera, clipped)
        cv2.fillPoly(img, [_fixed(px)], color, cv2.LINE_AA, _SHIFT)


def draw_view(camera: Intrinsics, oMc: np.ndarray, board: Board) -> np.ndarray:
    """What the camera at oMc sees: the black board with its white marks on the grey table."""
    img = np.empty((camera.height, camera.width, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    _fill_polygon_o(img, camera, oMc, board.corners, BOARD_COLOR)
    for j in range(len(board.marks)):
        _fill_polygon_o(img, camera, oMc, board.mark_outline(j), MARK_COLOR)
    return img


def _cross(img: np.ndarray, p: np.ndarray, color, size: float = 7.0) -> None:
    u, v = p
    for du, dv in ((size, size), (size, -size)):
        a = _fixed(np.array([[u - du, v - dv]]))[0]
        b = _fixed(np.array([[u + du, v + dv]]))[0]
        cv2.line(img, tuple(a), tuple(b), color, 2, cv2.LINE_AA, _SHIFT)


def _flag_outside(img: np.ndarray, j: int, p: np.ndarray, behind: bool) -> None:
    """A red triangle at the border, pointing towards point j's off-image pixel p."""
    h, w = img.shape[:2]
    m = 12.0
    centre = np.array([w / 2.0, h / 2.0])
    d = p - centre if np.all(np.isfinite(p)) else np.array([0.0, -1.0])
    if behind:
        d = -d  # a point behind the camera projects through the centre
    n = float(np.linalg.norm(d)) or 1.0
    d = d / n
    scale = min((w / 2.0 - m) / max(abs(d[0]), 1e-9), (h / 2.0 - m) / max(abs(d[1]), 1e-9))
    tip = centre + d * scale
    side = np.array([-d[1], d[0]])
    tri = np.array([tip, tip - 14 * d + 7 * side, tip - 14 * d - 7 * side])
    cv2.fillPoly(img, [_fixed(tri)], FLAG_COLOR, cv2.LINE_AA, _SHIFT)
    label = f"{j}" + (" behind" if behind else "")
    org = (tip - 28 * d - np.array([6.0, -5.0])).astype(int)
    cv2.putText(img, label, tuple(org), cv2.FONT_HERSHEY_SIMPLEX, 0.5, FLAG_COLOR, 1, cv2.LINE_AA)


def draw_overlays(
    img: np.ndarray, camera: Intrinsics, layers: ImageLayers, depths: np.ndarray | None = None
) -> np.ndarray:
    """Draw the trajectories, desired crosses, current points, reference ring, border and
    out-of-image flags on img (H, W, 3) in place; returns img. depths (n,) of the current
    points along the optical axis (negative: behind the camera)."""
    if layers.trails_px is not None and len(layers.trails_px) >= 2:
        trails = np.asarray(layers.trails_px, dtype=float)
        for j in range(trails.shape[1]):
            path = trails[:, j]
            path = path[np.all(np.isfinite(path), axis=1)]
            if len(path) >= 2:
                cv2.polylines(img, [_fixed(path)], False, point_color(j), 2, cv2.LINE_AA, _SHIFT)
    if layers.desired_px is not None:
        for p in np.asarray(layers.desired_px, dtype=float):
            _cross(img, p, DESIRED_COLOR)
    ref = layers.reference_point
    if layers.measured_px is not None:
        measured = np.asarray(layers.measured_px, dtype=float)
        behind = np.zeros(len(measured), bool) if depths is None else np.asarray(depths) <= 0.0
        inside = camera.inside(measured) & ~behind
        for j, p in enumerate(measured):
            if inside[j]:
                c = tuple(_fixed(p[None])[0])
                cv2.circle(img, c, 4 << _SHIFT, point_color(j), -1, cv2.LINE_AA, _SHIFT)
                if j == ref:
                    cv2.circle(img, c, 11 << _SHIFT, REFERENCE_COLOR, 2, cv2.LINE_AA, _SHIFT)
            else:
                _flag_outside(img, j, p, bool(behind[j]))
    if ref is not None and layers.desired_px is not None and 0 <= ref < len(layers.desired_px):
        c = tuple(_fixed(np.asarray(layers.desired_px, float)[ref][None])[0])
        cv2.circle(img, c, 11 << _SHIFT, REFERENCE_COLOR, 1, cv2.LINE_AA, _SHIFT)
    h, w = img.shape[:2]
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), BORDER_COLOR, 2)
    if layers.caption:
        cv2.putText(
            img,
            layers.caption,
            (10, 22),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.55,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    return img


def draw_virtual_image(
    camera: Intrinsics,
    oMc: np.ndarray,
    board: Board,
    layers: ImageLayers,
) -> np.ndarray:
    """The full pane: the camera's view of the board at oMc with the overlays on top."""
    img = draw_view(camera, oMc, board)
    depths = points_in_camera(oMc, board.marks)[:, 2]
    return draw_overlays(img, camera, layers, depths)
