"""Marks measured in an image: blobs, their centres of gravity, and which mark is which.

The paper's features are "the image coordinates of the center of gravity of each mark"
(§5). Blobs are the outer contours of the pixels brighter than a threshold; a blob's centre
of gravity is, by default, intensity-weighted: Σ w·(u, v) / Σ w with w = I − background
(clipped at 0) over the blob grown by a margin, so the antialiased or blurred fringe below
the threshold counts too and the centroid is unbiased by a symmetric blur. `binary` takes
the plain centroid of the thresholded pixels instead (quantised, a few hundredths of a
pixel worse).

Association: the first image is matched to a reference (the board's layout when teaching
the desired image, then the desired image) by the one homography that maps every
reference mark onto a distinct blob; later images by tracking (constant-velocity
prediction, nearest neighbour within a gate, one-to-one; when that loses a mark, a
homography match to the previous image; then a homography consistency check). A mark
that cannot be associated is reported in `MarkMeasurement.states` (`lost`, `merged`,
`truncated`, `inconsistent`), never silently swapped.
"""

from __future__ import annotations

from itertools import combinations, permutations
from typing import NamedTuple

import cv2
import numpy as np

from vs25.errors import DegenerateInput, InputError
from vs25.homography import estimate_dlt
from vs25.render import MARK_THRESHOLD

WEIGHTINGS = ("intensity", "binary")
OK, LOST, MERGED, TRUNCATED, INCONSISTENT = "ok", "lost", "merged", "truncated", "inconsistent"
# States that end a run as `marks_lost` (a truncated mark is one leaving the image).
LOST_STATES = (LOST, MERGED, INCONSISTENT)

_MAX_BLOBS_TO_MATCH = 12  # ordered 4-tuples tried: 12·11·10·9 = 11 880


class Blobs(NamedTuple):
    """Bright blobs of an image: centroids_px (m, 2), areas_px (m,) thresholded pixels,
    touches_border (m,) bool (the blob may be cut by the image border)."""

    centroids_px: np.ndarray
    areas_px: np.ndarray
    touches_border: np.ndarray


def detect_blobs(
    image: np.ndarray,
    threshold: int = MARK_THRESHOLD,
    weighting: str = "intensity",
    margin_px: int = 2,
    min_area_px: int = 8,
) -> Blobs:
    """Blobs of `image` (h, w) uint8 whose 3 × 3 mean is brighter than `threshold`,
    smaller than min_area_px dropped; margin_px: how far beyond the thresholded pixels
    the intensity weights reach (≈ 2 + 3σ of the blur)."""
    if weighting not in WEIGHTINGS:
        raise InputError(f"weighting must be one of {', '.join(WEIGHTINGS)}; got {weighting!r}.")
    h, w = image.shape
    # Thresholding a 3 × 3 mean divides the noise by 3: no speckle blobs on the grey table.
    binary = cv2.threshold(cv2.blur(image, (3, 3)), threshold, 255, cv2.THRESH_BINARY)[1]
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin_px + 1, 2 * margin_px + 1))
    cents, areas, border = [], [], []
    for c in contours:
        x, y, bw, bh = cv2.boundingRect(c)
        u0, v0 = max(0, x - margin_px), max(0, y - margin_px)
        u1, v1 = min(w, x + bw + margin_px), min(h, y + bh + margin_px)
        filled = np.zeros((v1 - v0, u1 - u0), dtype=np.uint8)
        cv2.drawContours(filled, [c], -1, 255, -1, offset=(-u0, -v0))
        inside = cv2.bitwise_and(filled, binary[v0:v1, u0:u1])
        area = cv2.countNonZero(inside)
        if area < min_area_px:
            continue
        if weighting == "binary":
            m = cv2.moments(inside, binaryImage=True)
        else:
            grown = cv2.dilate(filled, kernel) if margin_px > 0 else filled
            roi = image[v0:v1, u0:u1]
            ring = roi[grown == 0]
            background = float(np.median(ring)) if ring.size else float(roi.min())
            weights = np.clip(roi.astype(np.float32) - background, 0.0, None)
            weights[grown == 0] = 0.0
            m = cv2.moments(weights)
        if m["m00"] <= 0.0:
            continue
        cents.append((u0 + m["m10"] / m["m00"], v0 + m["m01"] / m["m00"]))
        areas.append(area)
        border.append(x == 0 or y == 0 or x + bw == w or y + bh == h)
    return Blobs(
        np.array(cents, dtype=float).reshape(-1, 2),
        np.array(areas, dtype=float),
        np.array(border, dtype=bool),
    )


def _homogeneous(xy: np.ndarray) -> np.ndarray:
    out = np.ones((*xy.shape[:-1], 3))
    out[..., :2] = xy
    return out


def _basis_maps(quads: np.ndarray) -> np.ndarray:
    """(k, 3, 3) projective maps sending the canonical basis e1, e2, e3, (1, 1, 1) to the
    four homogeneous points quads (k, 4, 3); adjugates, not inverses, so degenerate
    quadruples give a (near-)singular map instead of an error."""
    a, b, c, d = (quads[:, i] for i in range(4))
    adj = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=1)  # (k, 3, 3)
    lam = np.einsum("kij,kj->ki", adj, d)
    return np.stack([a, b, c], axis=2) * lam[:, None, :]


def _basis_quadruple(points: np.ndarray) -> tuple[int, int, int, int]:
    """The 4 points whose smallest triangle is largest (best-conditioned for a 4-point H)."""
    best, best_area = (0, 1, 2, 3), -1.0
    n = len(points)
    candidates = combinations(range(n), 4) if n <= 12 else [tuple(range(4))]
    for q in candidates:
        p = points[list(q)]
        areas = []
        for i, j, k in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)):
            a, b = p[j] - p[i], p[k] - p[i]
            areas.append(abs(a[0] * b[1] - a[1] * b[0]))
        if min(areas) > best_area:
            best, best_area = q, min(areas)
    return best


def match_by_homography(
    reference_xy: np.ndarray, blobs_px: np.ndarray, gate_px: float
) -> np.ndarray:
    """(n,) index of the blob of each reference point: the assignment by the homography
    reference → image that puts every reference point (n, 2) within gate_px of a distinct
    blob (m, 2). DegenerateInput when no such homography, or two different ones, exist."""
    n, m = len(reference_xy), len(blobs_px)
    if m < n:
        raise DegenerateInput(f"{m} blobs for {n} marks: some marks are lost or merged.")
    if m > _MAX_BLOBS_TO_MATCH:
        raise DegenerateInput(f"{m} bright blobs: too many to match the {n} marks.")
    basis = list(_basis_quadruple(reference_xy))
    ref_h = _homogeneous(reference_xy)
    inv_ref = np.linalg.inv(_basis_maps(ref_h[basis][None])[0])
    tuples = np.array(list(permutations(range(m), 4)), dtype=np.intp)  # (k, 4)
    H = _basis_maps(_homogeneous(blobs_px)[tuples]) @ inv_ref  # (k, 3, 3)
    q = np.einsum("kij,nj->kni", H, ref_h)  # (k, n, 3)
    w = q[..., 2]
    same_side = (np.sign(w) == np.sign(w[:, :1])).all(axis=1) & (np.abs(w) > 1e-12).all(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = q[..., :2] / w[..., None]
    d = np.sqrt(((proj[:, :, None, :] - blobs_px[None, None]) ** 2).sum(axis=3))  # (k, n, m)
    d = np.where(np.isfinite(d), d, np.inf)
    nearest = d.argmin(axis=2)  # (k, n)
    dist = np.take_along_axis(d, nearest[..., None], axis=2)[..., 0]
    distinct = np.array([len(set(row)) == n for row in nearest.tolist()])
    valid = same_side & (dist.max(axis=1) < gate_px) & distinct
    if not valid.any():
        raise DegenerateInput(
            "no homography maps the reference marks onto the blobs: marks lost, merged or "
            "too distorted to be recognised."
        )
    assignments = {tuple(row) for row in nearest[valid].tolist()}
    if len(assignments) > 1:
        raise DegenerateInput(
            f"{len(assignments)} different assignments of the marks fit the image: the board "
            "is too symmetric to tell its marks apart."
        )
    return np.array(assignments.pop(), dtype=np.intp)


class MarkMeasurement(NamedTuple):
    """One image's marks: points_px (n, 2), NaN where a mark was not measured;
    states (n,) str (OK, LOST, MERGED, TRUNCATED, INCONSISTENT); blobs: all blobs found;
    predicted_px (n, 2): where tracking expected each mark (None at the first image)."""

    points_px: np.ndarray
    states: tuple[str, ...]
    blobs: Blobs
    predicted_px: np.ndarray | None

    @property
    def ok(self) -> np.ndarray:
        """(n,) bool: mark measured and associated."""
        return np.array([s == OK for s in self.states], dtype=bool)

    @property
    def lost(self) -> bool:
        """Some mark was lost, merged or inconsistent, none cut by the border (a mark
        leaving the image is the likelier cause of the others' loss)."""
        return TRUNCATED not in self.states and any(s in LOST_STATES for s in self.states)

    def describe(self) -> str:
        """One line naming the marks that were not measured, by state."""
        parts = []
        for state in (LOST, MERGED, TRUNCATED, INCONSISTENT):
            idx = [str(j) for j, s in enumerate(self.states) if s == state]
            if idx:
                parts.append(f"mark(s) {', '.join(idx)} {state}")
        return "; ".join(parts) if parts else "every mark measured"


class MarkTracker:
    """Measures and associates the marks of successive images of one board.

    reference_xy (n, 2): the first image is matched to it by a homography (board-plane
    coordinates or desired pixels; any scale). gate_fraction: the tracking gate as a
    fraction of the smallest distance between predicted marks (< ½ keeps it one-to-one);
    verify_px: the largest residual of the homography reference → image allowed among the
    associated marks (the perspective bias of centroids is not projective, ~0.5 px at most
    on the paper board), None to skip the check.
    """

    def __init__(
        self,
        reference_xy: np.ndarray,
        *,
        weighting: str = "intensity",
        margin_px: int = 2,
        threshold: int = MARK_THRESHOLD,
        gate_fraction: float = 0.4,
        match_gate_fraction: float = 0.25,
        verify_px: float | None = 3.0,
    ) -> None:
        self.reference_xy = np.array(reference_xy, dtype=float)
        self.weighting = weighting
        self.margin_px = int(margin_px)
        self.threshold = int(threshold)
        self.gate_fraction = gate_fraction
        self.match_gate_fraction = match_gate_fraction
        self.verify_px = verify_px
        self.previous: np.ndarray | None = None  # (n, 2) last measured positions
        self._velocity = np.zeros_like(self.reference_xy)  # (n, 2) px per image

    def update(self, image: np.ndarray) -> MarkMeasurement:
        """Measure image (h, w) uint8 and associate its blobs with the n marks."""
        blobs = detect_blobs(image, self.threshold, self.weighting, self.margin_px)
        n = len(self.reference_xy)
        if self.previous is None:
            predicted = None
            states, index = self._match(blobs, self.reference_xy)
        else:
            predicted = self.previous + self._velocity
            states, index = self._track(blobs, predicted, image.shape)
            if any(st in LOST_STATES for st in states):
                # A jump beyond the gate (a fast first move, a jolt): the previous image and
                # this one are still related by a homography; a unique match is trusted.
                again, again_index = self._match(blobs, self.previous)
                if all(st == OK for st in again):
                    states, index = again, again_index
        points = np.full((n, 2), np.nan)
        ok = np.array([s == OK for s in states])
        points[ok] = blobs.centroids_px[index[ok]]
        states = self._verify(points, states)
        ok = np.array([s == OK for s in states])
        points[~ok] = np.nan
        if ok.all():
            if self.previous is not None:
                self._velocity = points - self.previous
            self.previous = points.copy()
        return MarkMeasurement(points, tuple(states), blobs, predicted)

    def _match(self, blobs: Blobs, reference_xy: np.ndarray) -> tuple[list[str], np.ndarray]:
        """Association by match_by_homography, all LOST if it fails."""
        n = len(reference_xy)
        c = blobs.centroids_px
        if len(c) >= 2:
            d = np.sqrt(((c[:, None] - c[None]) ** 2).sum(axis=2)) + np.diag(np.full(len(c), 1e9))
            gate = max(1.5, self.match_gate_fraction * float(d.min()))
        else:
            gate = 1.5
        try:
            index = match_by_homography(reference_xy, c, gate)
        except DegenerateInput:
            return [LOST] * n, np.zeros(n, dtype=np.intp)
        states = [TRUNCATED if blobs.touches_border[i] else OK for i in index]
        return states, index

    def _track(
        self, blobs: Blobs, predicted: np.ndarray, shape: tuple[int, int]
    ) -> tuple[list[str], np.ndarray]:
        n, m = len(predicted), len(blobs.centroids_px)
        if m == 0:
            return [self._why_missing(p, shape) for p in predicted], np.zeros(n, dtype=np.intp)
        dp = np.sqrt(((predicted[:, None] - predicted[None]) ** 2).sum(axis=2))
        gate = self.gate_fraction * float((dp + np.diag(np.full(n, np.inf))).min())
        d = np.sqrt(((predicted[:, None] - blobs.centroids_px[None]) ** 2).sum(axis=2))  # (n, m)
        index = d.argmin(axis=1)
        dist = d[np.arange(n), index]
        claims = np.bincount(index[dist < gate], minlength=m)
        states = []
        shared = np.bincount(index, minlength=m)  # marks whose nearest blob it is
        for j in range(n):
            if dist[j] >= gate and dist[j] < 2.5 * gate and shared[index[j]] > 1:
                states.append(MERGED)  # two marks near one blob between them
            elif dist[j] >= gate:
                states.append(self._why_missing(predicted[j], shape))
            elif claims[index[j]] > 1:
                states.append(MERGED)
            elif blobs.touches_border[index[j]]:
                states.append(TRUNCATED)
            else:
                states.append(OK)
        return states, index

    @staticmethod
    def _why_missing(p: np.ndarray, shape: tuple[int, int]) -> str:
        h, w = shape
        return LOST if 0.0 <= p[0] < w and 0.0 <= p[1] < h else TRUNCATED

    def _verify(self, points: np.ndarray, states: list[str]) -> list[str]:
        """Every associated mark must sit where one homography reference → image puts it."""
        ok = np.array([s == OK for s in states])
        if self.verify_px is None or ok.sum() < 5:
            return states
        H = estimate_dlt(points[ok], self.reference_xy[ok])
        q = _homogeneous(self.reference_xy[ok]) @ H.T
        residual = np.sqrt(((q[:, :2] / q[:, 2:3] - points[ok]) ** 2).sum(axis=1))
        if not np.isfinite(residual).all() or residual.max() > self.verify_px:
            return [INCONSISTENT if s == OK else s for s in states]
        return states
