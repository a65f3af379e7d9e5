"""The homography's decompositions in the 3-D scene: every valid (R, t/d*, n*) of the latest
image as a ghost plane and a ghost camera, the one the controller uses highlighted.

Every candidate lives in the desired camera's frame C* (where the estimate is expressed).
The image fixes only t/d*, so a scale has to be chosen: each solution's plane is made to
pass through the board's centre at its TRUE depth Z_c in C* (on the controller's ray
(x̂, ŷ, 1) through the centre's desired pixel), i.e. d_k = n*_kᵀ (Z_c x̂, Z_c ŷ, Z_c). For the
right solution d_k is the true d* (so its ghosts sit on the real board and camera when
the calibration is perfect); the other one explains the same image with a plane tilted
about the board's centre and a camera elsewhere. (Scaling both with the true d* would put
the wrong plane d*/cos inside the table, out of sight; the controller's d̂* never enters
the estimate.) The ghost plane is n*_kᵀX = d_k drawn as the board's rectangle with its
normal; the ghost camera is c*Mc = [Rᵀ | −Rᵀ t], t = d_k · (t/d*).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from app.scene import add_frustum, pose_args
from vs25.camera import Intrinsics
from vs25.decomposition import PartialPose
from vs25.estimation import Estimate
from vs25.lie import make_pose

# σ1 − σ3 of H (σ2 = 1) below this: H is close to a rotation, |t|/d* ≲ 1 % and n* is ill
# determined by the image (pixel noise swings it); vs25 itself treats < 1e-4 as a pure
# rotation and keeps the prior normal.
NEAR_ROTATION_SPREAD = 0.01
CHOSEN_COLOR = (255, 140, 0)
OTHER_COLOR = (150, 90, 255)
NORMAL_LENGTH_M = 0.04
MAX_GHOSTS = 4  # OpenCV's decomposition gives at most four candidates
SLOT_NAMES = "ABCD"


@dataclass(frozen=True)
class Ghost:
    """One decomposition as the scene shows it: oMc (4, 4) the camera it implies, plane_oMp
    (4, 4) its plane's frame in O (z along n*, origin at the rectangle's centre; None when
    the board's centre ray misses the plane), n_star (3,), chosen: the controller uses it."""

    oMc: np.ndarray
    plane_oMp: np.ndarray | None
    n_star: np.ndarray
    chosen: bool
    pure_rotation: bool


def plane_frame_in_desired(n_star: np.ndarray, centre_cd: np.ndarray) -> np.ndarray | None:
    """c*Mp (4, 4): the plane of normal n_star (3,) through centre_cd (3,) in C*, its
    origin there, x axis along C*'s x projected on the plane; None when C* is (nearly) in
    the plane or behind it (n*ᵀ centre ≤ 0)."""
    n = np.asarray(n_star, dtype=float) / np.linalg.norm(n_star)
    if float(n @ centre_cd) < 1e-3 * float(np.linalg.norm(centre_cd)):
        return None
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - n[1] * n
    x /= np.linalg.norm(x)
    return make_pose(np.column_stack([x, np.cross(n, x), n]), np.asarray(centre_cd, float))


def camera_in_desired(pose: PartialPose, d: float) -> np.ndarray:
    """c*Mc (4, 4) of a decomposition (R = cRc*, t/d* = c t_c*/d*) at the scale d (m)."""
    R = pose.R
    t = d * np.asarray(pose.t_over_d, dtype=float)
    return make_pose(R.T, -R.T @ t)


def ghosts(estimate: Estimate, desired_pose: np.ndarray, centre_cd: np.ndarray) -> list[Ghost]:
    """The ghosts of every candidate of `estimate`, placed from the desired camera oMc*
    desired_pose (4, 4); centre_cd (3,): the board's centre in C* as the controller sees
    it (its ray through the centre's desired pixel, at the true depth) [m]."""
    out = []
    used = chosen_index(estimate)
    for i, c in enumerate(estimate.candidates):
        cdMp = plane_frame_in_desired(c.n_star, centre_cd)
        d = float(np.asarray(c.n_star, dtype=float) @ centre_cd)  # this solution's d*
        out.append(
            Ghost(
                oMc=desired_pose @ camera_in_desired(c, d if d > 0.0 else 0.0),
                plane_oMp=None if cdMp is None else desired_pose @ cdMp,
                n_star=np.asarray(c.n_star, dtype=float),
                chosen=i == used,
                pure_rotation=bool(c.pure_rotation),
            )
        )
    return out


def chosen_index(estimate: Estimate) -> int:
    """The index in estimate.candidates of the pose the controller uses."""
    for i, c in enumerate(estimate.candidates):
        if c is estimate.pose:
            return i
    n = np.asarray(estimate.pose.n_star, dtype=float)
    return int(np.argmax([float(np.asarray(c.n_star) @ n) for c in estimate.candidates]))


def spread(singular_values: np.ndarray) -> float:
    """σ1 − σ3 of a homography scaled to σ2 = 1 (nought for a pure rotation)."""
    return float(singular_values[0] - singular_values[2])


def rotation_warning(estimate: Estimate | None) -> str:
    """A one-line markdown warning when H is (close to) a pure rotation, else ""."""
    if estimate is None:
        return ""
    if estimate.pose.pure_rotation:
        return (
            "<span style='color:red'>⚠ **H is a pure rotation**</span>: the normal n* is "
            "undetermined (the previous one is kept)."
        )
    s = spread(estimate.singular_values)
    if s < NEAR_ROTATION_SPREAD:
        return (
            f"<span style='color:red'>⚠ **H is close to a pure rotation**</span> "
            f"(σ1 − σ3 = {s:.1e}): the normal n* is poorly determined."
        )
    return ""


def decomposition_note(estimate: Estimate | None, forced: bool) -> str:
    """The Decomposition folder's markdown: the valid solutions with their n*, which one is
    used and why, and the pure-rotation warning."""
    if estimate is None:
        return "*no image processed yet: the decomposition appears with the first image*"
    gs = estimate.candidates
    chosen = chosen_index(estimate)
    rule = (
        "forced: the one the paper's rule rejects"
        if forced and len(gs) > 1
        else "n* closest to the previous one (at first: to the optical axis)"
    )
    lines = [
        f"**{len(gs)}** valid solution{'s' if len(gs) != 1 else ''}; using "
        f"**{SLOT_NAMES[chosen]}** ({rule})"
    ]
    for i, c in enumerate(gs[:MAX_GHOSTS]):
        name = f"**{SLOT_NAMES[i]}** (used)" if i == chosen else SLOT_NAMES[i]
        lines.append(f"{name}: n* = {_vec(c.n_star)}")
    warning = rotation_warning(estimate)
    if warning:
        lines.append(warning)
    return "  \n".join(lines)


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(x):+.3f}" for x in v) + ")"


def _plane_segments(half: np.ndarray) -> np.ndarray:
    """(7, 2, 3) segments in the plane's frame: the outline, two centre lines, the normal
    (from the centre towards the camera side, −z)."""
    hx, hy = float(half[0]), float(half[1])
    c = [(-hx, -hy, 0.0), (hx, -hy, 0.0), (hx, hy, 0.0), (-hx, hy, 0.0)]
    segs = [(c[i], c[(i + 1) % 4]) for i in range(4)]
    segs += [((-hx, 0.0, 0.0), (hx, 0.0, 0.0)), ((0.0, -hy, 0.0), (0.0, hy, 0.0))]
    segs.append(((0.0, 0.0, 0.0), (0.0, 0.0, -NORMAL_LENGTH_M)))
    return np.array(segs, dtype=float)


class DecompositionGhosts:
    """The ghost planes, cameras and labels of one lab's scene (handles reused)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.planes: list[viser.LineSegmentsHandle] = []
        self.cameras: list[viser.CameraFrustumHandle] = []
        self.labels: list[viser.LabelHandle] = []
        self._colors: list[tuple[int, int, int]] = []
        self._segments = _plane_segments(np.array([0.05, 0.05]))
        self._camera: Intrinsics | None = None
        self.shown = 0  # ghosts currently visible
        self.visible = True

    def set_task(self, board_half_size: np.ndarray, camera: Intrinsics) -> None:
        """The board's half extents (2,) [m] and the camera drawn by every ghost."""
        self._segments = _plane_segments(np.asarray(board_half_size, dtype=float))
        if camera != self._camera:
            for h in (*self.planes, *self.cameras, *self.labels):
                h.remove()
            self.planes, self.cameras, self.labels, self._colors = [], [], [], []
            self._camera = camera
        self.shown = 0

    def _slot(self, i: int) -> None:
        """Create ghost slot i (hidden)."""
        cam = self._camera
        root = f"/decomposition/{SLOT_NAMES[i]}"
        color = OTHER_COLOR
        pts = np.zeros((len(self._segments), 2, 3), dtype=np.float32)
        self.planes.append(
            self.scene.add_line_segments(
                f"{root}/plane", pts, colors=color, thickness=0.0015, visible=False
            )
        )
        self.cameras.append(
            add_frustum(self.scene, f"{root}/camera", cam, color, 0.8, visible=False)
        )
        self.labels.append(
            self.scene.add_label(
                f"{root}/label", SLOT_NAMES[i], visible=False, font_screen_scale=0.8
            )
        )
        self._colors.append(color)

    def update(self, wMo: np.ndarray, items: list[Ghost], visible: bool) -> None:
        """Show items (at most MAX_GHOSTS) in the world through wMo, or hide every ghost."""
        self.visible = visible
        items = items[:MAX_GHOSTS] if visible else []
        while len(self.planes) < len(items):
            self._slot(len(self.planes))
        for i, g in enumerate(items):
            color = CHOSEN_COLOR if g.chosen else OTHER_COLOR
            if self._colors[i] != color:
                self.planes[i].colors = np.broadcast_to(
                    np.array(color, np.uint8), (len(self._segments), 2, 3)
                ).copy()
                self.cameras[i].color = color
                self._colors[i] = color
            wMc = wMo @ g.oMc
            p = pose_args(wMc)
            self.cameras[i].wxyz = p["wxyz"]
            self.cameras[i].position = p["position"]
            if g.plane_oMp is not None:
                wMp = wMo @ g.plane_oMp
                seg = self._segments @ wMp[:3, :3].T + wMp[:3, 3]
                self.planes[i].points = seg.astype(np.float32)
            self.labels[i].text = f"{SLOT_NAMES[i]} (used)" if g.chosen else SLOT_NAMES[i]
            # Above the camera, left and right of it: clear of the "goal" label below.
            self.labels[i].anchor = "bottom-right" if g.chosen else "bottom-left"
            self.labels[i].position = wMc[:3, 3]
            _show(self.planes[i], g.plane_oMp is not None)
            _show(self.cameras[i], True)
            _show(self.labels[i], True)
        for i in range(len(items), len(self.planes)):
            _show(self.planes[i], False)
            _show(self.cameras[i], False)
            _show(self.labels[i], False)
        self.shown = len(items)


def _show(handle, visible: bool) -> None:
    if handle.visible != visible:
        handle.visible = visible
