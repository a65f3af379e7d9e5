"""The virtual camera image, drawn with OpenCV the way the true camera sees the board.

Pure functions of arrays: the black board and its white marks in perspective (or, with
image measurement, the rendered camera image itself), the desired pixels as crosses, every
point's image trajectory, the reference point ringed, the image border, points outside the
image flagged at the border, and with image measurement the extracted blob centroids, the
marks the tracker lost or merged and the outlier marks. Images are RGB uint8.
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
BLOB_COLOR = (0, 230, 255)  # extracted centres of gravity
OUTLIER_COLOR = (255, 0, 255)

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
    def around(marks: np.ndarray, mark_radius_m: float = MARK_RADIUS_M) -> Board:
        """A rectangular board holding marks (n, 3) of radius mark_radius_m, its edge
        max(BOARD_MARGIN_M, 2 × radius) beyond the outermost centres (as vs25.render's)."""
        marks = np.asarray(marks, dtype=float)
        margin_m = max(BOARD_MARGIN_M, 2.0 * mark_radius_m)
        lo = marks[:, :2].min(axis=0) - margin_m
        hi = marks[:, :2].max(axis=0) + margin_m
        corners = np.array(
            [[lo[0], lo[1], 0.0], [hi[0], lo[1], 0.0], [hi[0], hi[1], 0.0], [lo[0], hi[1], 0.0]]
        )
        return Board(marks=marks, corners=corners, mark_radius_m=float(mark_radius_m))

    def mark_outline(self, j: int, segments: int = 24) -> np.ndarray:
        """The circle of mark j as a polygon (segments, 3) in O."""
        a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
        ring = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)]) * self.mark_radius_m
        return self.marks[j] + ring


@dataclass(frozen=True)
class MarkFlags:
    """What the image measurement said about each mark (vs25.marks.MarkMeasurement).

    states (n,): ok, lost, merged, truncated or inconsistent; where_px (n, 2): where to
    flag a mark that was not measured (its tracked prediction, NaN when unknown);
    blobs_px (m, 2): the centre of gravity of every bright blob found."""

    states: tuple[str, ...]
    where_px: np.ndarray
    blobs_px: np.ndarray


@dataclass(frozen=True)
class ImageLayers:
    """What to draw over the camera's view (each layer can be left out)."""

    desired_px: np.ndarray | None = None  # (n, 2) desired pixels, drawn as crosses
    trails_px: np.ndarray | None = None  # (k, n, 2) measured pixels so far (NaN: a gap)
    measured_px: np.ndarray | None = None  # (n, 2) the latest measurement (NaN: not measured)
    reference_point: int | None = None  # ringed in yellow
    caption: str = ""  # one line at the top left
    outliers: np.ndarray | None = None  # (n,) bool: measurements replaced by wrong positions
    marks: MarkFlags | None = None  # image measurement: blobs and the marks' states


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


def rendered_view(gray: np.ndarray) -> np.ndarray:
    """The true camera's rendered image (h, w) uint8 as the pane's RGB base (h, w, 3)."""
    return cv2.cvtColor(gray, cv2.COLOR_GRAY2RGB)


def _cross(img: np.ndarray, p: np.ndarray, color, size: float = 7.0, upright: bool = False) -> None:
    u, v = p
    arms = ((size, 0.0), (0.0, size)) if upright else ((size, size), (size, -size))
    for du, dv in arms:
        a = _fixed(np.array([[u - du, v - dv]]))[0]
        b = _fixed(np.array([[u + du, v + dv]]))[0]
        cv2.line(img, tuple(a), tuple(b), color, 1 if upright else 2, cv2.LINE_AA, _SHIFT)


def _text(img: np.ndarray, text: str, p: np.ndarray, color) -> None:
    org = tuple(int(x) for x in np.clip(p, (2, 14), (img.shape[1] - 60, img.shape[0] - 4)))
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.45, color, 1, cv2.LINE_AA)


def _draw_mark_flags(img: np.ndarray, flags: MarkFlags) -> None:
    """Blob centroids as small cyan pluses; marks the tracker did not measure ringed in
    red with their state ("3 lost", "4 merged") where tracking expected them."""
    for p in np.asarray(flags.blobs_px, dtype=float).reshape(-1, 2):
        _cross(img, p, BLOB_COLOR, 5.0, upright=True)
    for j, state in enumerate(flags.states):
        p = np.asarray(flags.where_px, dtype=float)[j]
        if state == "ok" or not np.all(np.isfinite(p)):
            continue
        c = tuple(_fixed(p[None])[0])
        cv2.circle(img, c, 16 << _SHIFT, FLAG_COLOR, 2, cv2.LINE_AA, _SHIFT)
        _text(img, f"{j} {state}", p + np.array([18.0, -10.0]), FLAG_COLOR)


def _draw_outliers(img: np.ndarray, measured: np.ndarray, outliers: np.ndarray) -> None:
    """Each outlier measurement ringed in magenta with a cross and "j outlier"."""
    for j in np.flatnonzero(np.asarray(outliers, dtype=bool)):
        p = measured[j]
        if not np.all(np.isfinite(p)):
            continue
        c = tuple(_fixed(p[None])[0])
        cv2.circle(img, c, 10 << _SHIFT, OUTLIER_COLOR, 2, cv2.LINE_AA, _SHIFT)
        _cross(img, p, OUTLIER_COLOR, 7.0)
        _text(img, f"{j} outlier", p + np.array([12.0, -8.0]), OUTLIER_COLOR)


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
            # Unmeasured images (NaN rows: lost marks, outliers) break the path.
            finite = np.all(np.isfinite(path), axis=1)
            pieces = np.split(path, np.flatnonzero(~finite))
            runs = [_fixed(p[np.all(np.isfinite(p), axis=1)]) for p in pieces]
            runs = [r for r in runs if len(r) >= 2]
            if runs:
                cv2.polylines(img, runs, False, point_color(j), 2, cv2.LINE_AA, _SHIFT)
    if layers.desired_px is not None:
        for p in np.asarray(layers.desired_px, dtype=float):
            _cross(img, p, DESIRED_COLOR)
    ref = layers.reference_point
    if layers.measured_px is not None:
        measured = np.asarray(layers.measured_px, dtype=float)
        behind = np.zeros(len(measured), bool) if depths is None else np.asarray(depths) <= 0.0
        inside = camera.inside(measured) & ~behind
        for j, p in enumerate(measured):
            if not np.all(np.isfinite(p)):
                continue  # not measured (image measurement): the mark flags say why
            if inside[j]:
                c = tuple(_fixed(p[None])[0])
                cv2.circle(img, c, 4 << _SHIFT, point_color(j), -1, cv2.LINE_AA, _SHIFT)
                if j == ref:
                    cv2.circle(img, c, 11 << _SHIFT, REFERENCE_COLOR, 2, cv2.LINE_AA, _SHIFT)
            else:
                _flag_outside(img, j, p, bool(behind[j]))
    if layers.marks is not None:
        _draw_mark_flags(img, layers.marks)
    if layers.outliers is not None and layers.measured_px is not None:
        _draw_outliers(img, np.asarray(layers.measured_px, dtype=float), layers.outliers)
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
    rendered: np.ndarray | None = None,
) -> np.ndarray:
    """The full pane: the camera's view of the board at oMc with the overlays on top; the
    view is the rendered camera image `rendered` (h, w) uint8 when given (image
    measurement), else drawn here."""
    img = draw_view(camera, oMc, board) if rendered is None else rendered_view(rendered)
    depths = points_in_camera(oMc, board.marks)[:, 2]
    return draw_overlays(img, camera, layers, depths)
