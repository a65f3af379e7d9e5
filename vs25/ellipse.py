"""The image of a round mark: a circle of the board plane seen through a homography.

A circle is a conic; a homography maps it to a conic, an ellipse when the whole circle is
in front of the camera. The ellipse's centre (its centre of gravity, by symmetry) is the
pole of the image's line at infinity, and is NOT the projection of the circle's centre:
that difference is the perspective bias of a centre-of-gravity feature, shown by the lab
and removed from the servo loop only because the desired image is measured the same way.

Everything is closed form through the dual conic: a circle of centre c and radius ρ has
the dual conic C* = c̃ c̃ᵀ − ρ² diag(1, 1, 0) (its tangent lines l satisfy lᵀ C* l = 0),
and its image under G is D = G C* Gᵀ.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vs25.camera import Intrinsics
from vs25.lie import inverse


def board_to_image(camera: Intrinsics, oMc: np.ndarray) -> np.ndarray:
    """G (3, 3): homogeneous board-plane points (x, y, 1) of O (z = 0, metres) → pixels,
    G = K [r1 r2 t] with [R | t] = cMo. The third coordinate of G b is the depth Z."""
    cMo = inverse(oMc)
    return camera.K @ np.column_stack([cMo[:3, 0], cMo[:3, 1], cMo[:3, 3]])


def _dual_conics(G: np.ndarray, centres_xy: np.ndarray, radius: float) -> np.ndarray:
    """D (n, 3, 3): the image dual conics of the circles centres_xy (n, 2), radius ρ."""
    n = len(centres_xy)
    c = np.ones((n, 3))
    c[:, :2] = centres_xy
    C = c[:, :, None] * c[:, None, :]
    C[:, 0, 0] -= radius**2
    C[:, 1, 1] -= radius**2
    return G @ C @ G.T


class MarkEllipses(NamedTuple):
    """Images of circular marks, pixels.

    centres_px (n, 2): the ellipses' centres (= their centres of gravity);
    projected_px (n, 2): the projections of the circles' centres;
    bbox_px (n, 4): (u_min, v_min, u_max, v_max) of each ellipse (tangent lines);
    in_front (n,): the whole circle lies in front of the camera (else the image is not an
    ellipse and the other fields of that row are meaningless).
    """

    centres_px: np.ndarray
    projected_px: np.ndarray
    bbox_px: np.ndarray
    in_front: np.ndarray


def mark_ellipses(
    camera: Intrinsics, oMc: np.ndarray, centres_xy: np.ndarray, radius: float
) -> MarkEllipses:
    """The exact images of the marks of radius `radius` (m) centred at centres_xy (n, 2)
    in the board plane of O, seen by `camera` at oMc (4, 4)."""
    G = board_to_image(camera, oMc)
    D = _dual_conics(G, np.asarray(centres_xy, dtype=float), radius)
    d33 = D[:, 2, 2]
    # D33 = Z_c² − ρ² (r31² + r32²)·… > 0 iff the camera's focal plane misses the circle.
    in_front = d33 > 0.0
    safe = np.where(in_front, d33, 1.0)
    centres = D[:, :2, 2] / safe[:, None]
    # Tangent lines u = const: D11 − 2u D13 + u² D33 = 0 (and the same for v).
    half_u = np.sqrt(np.maximum(D[:, 0, 2] ** 2 - D[:, 0, 0] * d33, 0.0)) / safe
    half_v = np.sqrt(np.maximum(D[:, 1, 2] ** 2 - D[:, 1, 1] * d33, 0.0)) / safe
    bbox = np.column_stack(
        [
            centres[:, 0] - half_u,
            centres[:, 1] - half_v,
            centres[:, 0] + half_u,
            centres[:, 1] + half_v,
        ]
    )
    c = np.ones((len(centres_xy), 3))
    c[:, :2] = centres_xy
    p = c @ G.T
    with np.errstate(divide="ignore", invalid="ignore"):
        projected = p[:, :2] / p[:, 2:3]
    return MarkEllipses(centres, projected, bbox, in_front & (p[:, 2] > 0.0))
