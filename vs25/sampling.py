"""Initial camera poses for sweeps: random in the half space in front of the board with
every mark in the image, or a grid of turns about the desired optical axis × distance.

The random sampler is the one of the single-run study (tests/conftest.py
`random_visible_pose`), vectorised: a camera at 0.1–0.6 m from the board, tilted 0–70°
from the board's normal at any azimuth, looking at a point within ±3 cm of the board's
origin, with any roll; draws whose marks are not all in the image are rejected.
"""

from __future__ import annotations

import numpy as np

from vs25.batch_lie import exp_so3
from vs25.camera import Intrinsics
from vs25.errors import InputError
from vs25.scenario import Scenario


def _visible(camera: Intrinsics, oMc: np.ndarray, points_o: np.ndarray) -> np.ndarray:
    """(M,) every point of points_o (n, 3) in front of and inside the image of oMc (M, 4, 4)."""
    X = (points_o[None] - oMc[:, None, :3, 3]) @ oMc[:, :3, :3]
    Z = X[:, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = X[:, :, 0] / Z * camera.fx + camera.cx
        v = X[:, :, 1] / Z * camera.fy + camera.cy
    ok = (Z > 0) & (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    return ok.all(axis=1)


def _draw(rng: np.random.Generator, m: int, distance_m: tuple[float, float], tilt_deg: float):
    dist = rng.uniform(distance_m[0], distance_m[1], m)
    tilt = np.radians(rng.uniform(0.0, tilt_deg, m))
    az = rng.uniform(0.0, 2.0 * np.pi, m)
    eye = dist[:, None] * np.stack(
        [np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), -np.cos(tilt)], axis=1
    )
    target = np.stack([rng.uniform(-0.03, 0.03, m), rng.uniform(-0.03, 0.03, m), np.zeros(m)], 1)
    z = target - eye
    z /= np.linalg.norm(z, axis=1)[:, None]
    a = rng.normal(size=(m, 3))
    x = a - (a * z).sum(axis=1)[:, None] * z
    x /= np.linalg.norm(x, axis=1)[:, None]
    M = np.zeros((m, 4, 4))
    M[:, :3, :3] = np.stack([x, np.cross(z, x), z], axis=2)
    M[:, :3, 3] = eye
    M[:, 3, 3] = 1.0
    return M


def random_visible_poses(
    rng: np.random.Generator,
    scenario: Scenario,
    count: int,
    distance_m: tuple[float, float] = (0.1, 0.6),
    max_tilt_deg: float = 70.0,
) -> np.ndarray:
    """count oMc (count, 4, 4) in front of the board (O's z < 0 side), every mark visible
    through scenario.camera; distance_m [m] and max_tilt_deg as the module docstring."""
    if count < 1:
        raise InputError(f"the number of samples must be ≥ 1, got {count}.")
    lo, hi = distance_m
    if not 0 < lo <= hi:
        raise InputError(f"distance_m must be 0 < min ≤ max, got {distance_m}.")
    if not 0 <= max_tilt_deg < 90:
        raise InputError(f"max_tilt_deg must be in [0, 90), got {max_tilt_deg:g}.")
    out: list[np.ndarray] = []
    have = 0
    for _ in range(1000):
        M = _draw(rng, max(64, 2 * (count - have)), distance_m, max_tilt_deg)
        M = M[_visible(scenario.camera, M, scenario.target_points)]
        out.append(M)
        have += len(M)
        if have >= count:
            return np.concatenate(out)[:count]
    raise InputError("could not draw poses that see every mark: widen the distance range.")


def optical_axis_poses(
    scenario: Scenario, rotations_deg: np.ndarray, distances_m: np.ndarray
) -> np.ndarray:
    """oMc (R, D, 4, 4): the desired camera turned about its optical axis by each of
    rotations_deg (R,) and slid along that axis to each of distances_m (D,) [m] from where
    the axis meets the board plane (the distance of the desired pose is its own)."""
    rot = np.radians(np.asarray(rotations_deg, dtype=float))
    dist = np.asarray(distances_m, dtype=float)
    if (dist <= 0).any():
        raise InputError(f"distances must be > 0, got {float(dist.min()):g}.")
    cdMo = np.linalg.inv(scenario.desired_pose)
    n_star = cdMo[:3, 2]  # the board's normal in C*
    d_star = float(n_star @ cdMo[:3, 3])
    if abs(n_star[2]) < 1e-9:
        raise InputError("the desired optical axis is parallel to the board.")
    axis_hit = d_star / n_star[2]  # depth along the optical axis where it meets the plane
    Rz = exp_so3(np.stack([np.zeros_like(rot), np.zeros_like(rot), rot], axis=1))
    cdMc = np.zeros((len(rot), len(dist), 4, 4))
    cdMc[:, :, :3, :3] = Rz[:, None]
    cdMc[:, :, 2, 3] = axis_hit - dist[None, :]
    cdMc[:, :, 3, 3] = 1.0
    return scenario.desired_pose @ cdMc
