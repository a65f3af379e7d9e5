"""The true camera's image of the board: black board, white round marks, grey table (§5).

One perspective warp (`cv2.warpPerspective`) of a board texture through the homography
G = K [r1 r2 t] from the board plane to the image, then each mark's neighbourhood warped
again, supersampled up to 4 × 4 and box-averaged (`cv2.INTER_AREA`), so that a pixel's
grey level is close to the mark's area coverage and centres of gravity are accurate to a
few hundredths of a pixel (tests/test_vision_marks.py). Optional Gaussian blur (σ in
pixels) and Gaussian intensity noise (σ in grey levels, drawn from the run's RNG).

Pixel convention: array element [v, u] is the pixel centred at (u, v), the coordinates of
`camera.project` (and of OpenCV's moments and warps).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from vs25.camera import Intrinsics
from vs25.ellipse import board_to_image, mark_ellipses
from vs25.errors import InputError

TABLE_LEVEL = 92  # grey table around the board (and the sky beyond the horizon)
BOARD_LEVEL = 12  # black board
MARK_LEVEL = 240  # white marks, below 255 to leave headroom for the noise
MARK_THRESHOLD = (BOARD_LEVEL + MARK_LEVEL) // 2  # what marks.py calls white

BOARD_MARGIN_M = 0.02  # board edge beyond the outermost mark centres [m], as app/image_pane
_TEXELS_PER_RADIUS = 48  # texture resolution: a mark's radius spans this many texels
_AA_SHIFT = 4  # OpenCV fixed-point bits for the sub-texel circle centres
_ROI_PAD_PX = 2  # pixels around a mark's ellipse re-rendered with supersampling
_ROI_BUDGET_PX = 256  # supersampled side of a mark's region at most (s = 256 // side, ≤ 4)


def check_marks(centres_xy: np.ndarray, radius: float) -> None:
    """InputError unless marks of radius `radius` (m) at centres_xy (n, 2) are disjoint."""
    if not (math.isfinite(radius) and radius > 0.0):
        raise InputError(f"mark_radius must be a finite number > 0 (metres), got {radius!r}.")
    d = centres_xy[:, None, :] - centres_xy[None, :, :]
    dist = np.sqrt((d**2).sum(axis=2)) + np.diag(np.full(len(centres_xy), np.inf))
    i, j = np.unravel_index(int(np.argmin(dist)), dist.shape)
    if dist[i, j] <= 2.0 * radius:
        raise InputError(
            f"mark_radius {radius:g} m: marks {min(i, j)} and {max(i, j)} overlap "
            f"(centres {dist[i, j]:.4f} m apart, need > 2 × radius)."
        )


class BoardRenderer:
    """Renders the board with marks at centres_xy (n, 2) (O's plane z = 0, metres) of
    radius `radius` (m); the texture is built once, rendering costs a few ms a frame."""

    def __init__(self, centres_xy: np.ndarray, radius: float) -> None:
        centres = np.asarray(centres_xy, dtype=float).reshape(-1, 2)
        check_marks(centres, radius)
        self.centres_xy = centres
        self.radius = float(radius)
        self.margin = max(BOARD_MARGIN_M, 2.0 * self.radius)  # [m]
        self.texel = self.radius / _TEXELS_PER_RADIUS  # [m]
        lo = centres.min(axis=0) - self.margin
        hi = centres.max(axis=0) + self.margin
        cols, rows = np.ceil((hi - lo) / self.texel).astype(int)
        texture = np.full((rows, cols), BOARD_LEVEL, dtype=np.uint8)
        origin = lo + 0.5 * self.texel  # board point of texel (0, 0)'s centre
        scale = 1 << _AA_SHIFT
        for c in centres:
            col, row = (c - origin) / self.texel
            cv2.circle(
                texture,
                (round(col * scale), round(row * scale)),
                round(self.radius / self.texel * scale),
                MARK_LEVEL,
                -1,
                cv2.LINE_AA,
                _AA_SHIFT,
            )
        self._texture = texture  # (rows, cols) uint8
        # (3, 3): texel (col, row, 1) → board point (x, y, 1).
        self._A = np.array(
            [[self.texel, 0.0, origin[0]], [0.0, self.texel, origin[1]], [0.0, 0.0, 1.0]]
        )

    @property
    def corners_xy(self) -> np.ndarray:
        """(4, 2) the board's corners in O's plane."""
        lo = self.centres_xy.min(axis=0) - self.margin
        hi = self.centres_xy.max(axis=0) + self.margin
        return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])

    def render(
        self,
        camera: Intrinsics,
        oMc: np.ndarray,
        blur_px: float = 0.0,
        intensity_noise: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """The (height, width) uint8 image of the camera at oMc (4, 4). The marks must be
        in front of the camera (else their regions are left as the plain warp drew them).
        `rng` is needed when intensity_noise > 0."""
        size = (int(camera.width), int(camera.height))
        G = board_to_image(camera, oMc)
        img = self._warp(G, size)
        self._mask_beyond_horizon(img, G)
        ell = mark_ellipses(camera, oMc, self.centres_xy, self.radius)
        for j in np.flatnonzero(ell.in_front):
            self._supersample_mark(img, G, ell.bbox_px[j])
        if blur_px > 0.0:
            cv2.GaussianBlur(img, (0, 0), blur_px, dst=img)
        if intensity_noise > 0.0:
            if rng is None:
                raise InputError("intensity_noise > 0 needs a random generator (rng).")
            # OpenCV's (thread-local) generator, seeded from the run's: ~1 ms a frame,
            # against ~5 ms for numpy's normals and the float round trip.
            cv2.setRNGSeed(int(rng.integers(2**31 - 1)))
            noise = np.empty(img.shape, dtype=np.int16)
            cv2.randn(noise, 0.0, float(intensity_noise))
            img = cv2.add(img, noise, dtype=cv2.CV_8U)  # saturating
        return img

    def _warp(self, G: np.ndarray, size: tuple[int, int], S: np.ndarray | None = None):
        M = G @ self._A if S is None else S @ G @ self._A
        return cv2.warpPerspective(
            self._texture,
            M,
            size,
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=TABLE_LEVEL,
        )

    @staticmethod
    def _mask_beyond_horizon(img: np.ndarray, G: np.ndarray) -> None:
        """Pixels whose ray meets the plane behind the camera (Z = 1 / (G⁻¹q)₃ ≤ 0) would
        show a mirrored board: paint them as the table."""
        h, w = img.shape
        line = np.linalg.inv(G)[2]  # (G⁻¹ q)₃ = line · (u, v, 1)
        corners = np.array([[0, 0, 1], [w - 1, 0, 1], [0, h - 1, 1], [w - 1, h - 1, 1]], float)
        if (corners @ line).min() > 0.0:
            return
        u = np.arange(w, dtype=float)
        v = np.arange(h, dtype=float)[:, None]
        img[(line[0] * u + line[1] * v + line[2]) <= 0.0] = TABLE_LEVEL

    def _supersample_mark(self, img: np.ndarray, G: np.ndarray, bbox: np.ndarray) -> None:
        """Re-render the pixels around one mark's ellipse bbox (4,) at s × s samples each."""
        h, w = img.shape
        if not np.isfinite(bbox).all():
            return
        u0 = max(0, math.floor(bbox[0]) - _ROI_PAD_PX)
        v0 = max(0, math.floor(bbox[1]) - _ROI_PAD_PX)
        u1 = min(w - 1, math.ceil(bbox[2]) + _ROI_PAD_PX)
        v1 = min(h - 1, math.ceil(bbox[3]) + _ROI_PAD_PX)
        if u1 < u0 or v1 < v0:
            return
        rw, rh = u1 - u0 + 1, v1 - v0 + 1
        s = min(4, _ROI_BUDGET_PX // max(rw, rh))
        if s < 2:
            return  # a mark this large is already many pixels across
        # Supersampled index I of image coordinate u: I = s (u − u0 + ½) − ½.
        S = np.array(
            [[s, 0.0, s * (0.5 - u0) - 0.5], [0.0, s, s * (0.5 - v0) - 0.5], [0.0, 0.0, 1.0]]
        )
        fine = self._warp(G, (s * rw, s * rh), S)
        img[v0 : v1 + 1, u0 : u1 + 1] = cv2.resize(fine, (rw, rh), interpolation=cv2.INTER_AREA)
