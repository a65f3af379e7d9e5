"""The 3-D scene of one lab: grid, table, board, the live and the desired camera frusta,
the camera's trajectory, and the arm's meshes.

World frame W: z up. The target frame O is placed by wMo (the arm's, or a fixed one for the
free-flying camera); every pose the simulation gives (oMc) is shown as wMo · oMc.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
import trimesh
import viser
import viser.transforms as vtf

from app.image_pane import Board
from vs25.camera import Intrinsics

# The free-flying camera's world: the board on a 30 cm table, O's z pointing down.
FREE_CAMERA_wMo = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.30], [0.0, 0.0, 0.0, 1.0]]
)
FRUSTUM_SCALE = 0.06  # [m]
HANDLE_SCALE = 0.12  # the initial camera's drag handle [m]
BOARD_THICKNESS = 0.004  # [m]

_MESH_CACHE: dict[tuple[str, tuple[float, ...]], trimesh.Trimesh] = {}
_MESH_LOCK = threading.Lock()


def pose_args(M: np.ndarray) -> dict[str, np.ndarray]:
    """viser's wxyz/position of a 4x4 pose."""
    return {"wxyz": vtf.SO3.from_matrix(M[:3, :3]).wxyz, "position": M[:3, 3].copy()}


def load_mesh(path: str, scale: Any) -> trimesh.Trimesh:
    """The mesh file at path, scaled, loaded once per process (shared, do not mutate)."""
    s = tuple(float(x) for x in np.broadcast_to(np.asarray(scale, dtype=float), (3,)))
    key = (path, s)
    with _MESH_LOCK:
        mesh = _MESH_CACHE.get(key)
        if mesh is None:
            loaded = trimesh.load(path, force="mesh")
            loaded.apply_transform(np.diag([*s, 1.0]))
            mesh = _MESH_CACHE[key] = loaded
    return mesh


def geometry_mesh(g: Any) -> trimesh.Trimesh | None:
    """A fresh trimesh of one `robots.geometry` placement (a mesh file or a primitive)."""
    if g.mesh_path:
        return load_mesh(g.mesh_path, g.scale).copy()
    dims = tuple(getattr(g, "dimensions", ()) or ())
    if g.shape == "box" and len(dims) == 3:
        return trimesh.creation.box(extents=dims)
    if g.shape == "cylinder" and len(dims) == 2:
        return trimesh.creation.cylinder(radius=dims[0], height=dims[1])
    if g.shape == "capsule" and len(dims) == 2:
        return trimesh.creation.capsule(radius=dims[0], height=dims[1])
    if g.shape == "sphere" and len(dims) == 1:
        return trimesh.creation.icosphere(radius=dims[0])
    return None


def frustum_fov(camera: Intrinsics) -> float:
    """Vertical field of view [rad] of the camera."""
    return 2.0 * math.atan(camera.height / (2.0 * camera.fy))


def add_frustum(
    scene: viser.SceneApi,
    name: str,
    camera: Intrinsics,
    color: tuple[int, int, int],
    scale: float = 1.0,
    thickness: float = 0.0015,
    **kwargs: Any,
) -> viser.CameraFrustumHandle:
    """A frustum with the camera's field of view and aspect, scale × FRUSTUM_SCALE deep."""
    return scene.add_camera_frustum(
        name,
        fov=frustum_fov(camera),
        aspect=camera.width / camera.height,
        scale=scale * FRUSTUM_SCALE,
        thickness=thickness,
        color=color,
        **kwargs,
    )


class LabScene:
    """Scene nodes of one client, updated in place (handles, never re-added)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.wMo = FREE_CAMERA_wMo.copy()
        self.static: list[Any] = []
        self.camera: viser.CameraFrustumHandle | None = None
        self.ghost: viser.CameraFrustumHandle | None = None
        self.trajectory: viser.LineSegmentsHandle | None = None
        self.arm_nodes: dict[str, Any] = {}
        self._task_key: tuple | None = None
        self.arm_key: str | None = None
        self.arm_visible = True
        self.trajectory_visible = True
        self.view_target = np.array([0.0, 0.0, 0.4])  # where the viewer's camera looks
        self.view_eye = np.array([0.5, -0.5, 0.8])  # where it stands
        scene.set_up_direction("+z")
        scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, section_size=0.5)
        # The initial camera's drag handle (the session wires its on_update): its pose is
        # set only when the initial pose changed by other means than dragging it.
        self.handle = scene.add_transform_controls(
            "/initial_camera", scale=HANDLE_SCALE, depth_test=False, visible=False
        )
        self._handle_wMc: np.ndarray | None = None  # the pose the handle was put or dragged to

    # -- the task: table, board, goal ------------------------------------------------
    def set_task(
        self,
        wMo: np.ndarray,
        board: Board,
        camera: Intrinsics,
        desired_pose: np.ndarray,
        robot_base: bool = False,
    ) -> None:
        """(Re)draw what a scenario fixes: the table, the board at wMo, the ghost frustum;
        robot_base: an arm stands at the world origin (the view frames it too). Nothing is
        sent when they are the same as the last time."""
        key = (
            np.asarray(wMo, float).tobytes(),
            board.corners.tobytes(),
            board.marks.tobytes(),
            board.mark_radius_m,
            camera,
            np.asarray(desired_pose, float).tobytes(),
            robot_base,
        )
        if key == self._task_key:
            return
        self._task_key = key
        for h in self.static:  # root nodes: their children go with them
            h.remove()
        self.static = []
        self.wMo = np.array(wMo, dtype=float)
        sc = self.scene
        target = sc.add_frame("/task/target", show_axes=False, **pose_args(self.wMo))
        self.static.append(target)
        lo = board.corners[:, :2].min(axis=0)
        hi = board.corners[:, :2].max(axis=0)
        size = hi - lo
        centre = (lo + hi) / 2.0
        sc.add_box(
            "/task/target/board",
            color=(15, 15, 15),
            dimensions=(float(size[0]), float(size[1]), BOARD_THICKNESS),
            position=(float(centre[0]), float(centre[1]), BOARD_THICKNESS / 2.0),
        )
        for j, p in enumerate(board.marks):
            sc.add_cylinder(
                f"/task/target/mark{j}",
                radius=board.mark_radius_m,
                height=0.0008,
                color=(250, 250, 250),
                position=(float(p[0]), float(p[1]), -0.0004),
            )
        table_h = float(self.wMo[2, 3]) - 0.0005
        if table_h > 0.05:
            self._add_table(self.wMo[:3, :3] @ np.array([*centre, 0.0]) + self.wMo[:3, 3], table_h)
        wMcd = self.wMo @ desired_pose
        centre_w = self.wMo[:3, :3] @ np.array([*centre, 0.0]) + self.wMo[:3, 3]
        self._frame_view([centre_w, wMcd[:3, 3]] + ([np.zeros(3)] if robot_base else []))
        self.ghost = add_frustum(sc, "/task/goal", camera, (60, 200, 60), **pose_args(wMcd))
        self.static.append(self.ghost)
        self.static.append(sc.add_label("/task/goal_label", "goal", position=wMcd[:3, 3]))

    def _add_table(self, centre_w: np.ndarray, height: float, half: float = 0.2) -> None:
        """A wooden table whose top (at `height`) is centred under the board."""
        top = 0.025
        wood = (160, 125, 90)
        x, y = float(centre_w[0]), float(centre_w[1])
        self.static.append(
            self.scene.add_box(
                "/task/table/top",
                color=wood,
                dimensions=(2 * half, 2 * half, top),
                position=(x, y, height - top / 2.0),
            )
        )
        leg = height - top
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            self.static.append(
                self.scene.add_box(
                    f"/task/table/leg{i}",
                    color=(120, 95, 70),
                    dimensions=(0.03, 0.03, leg),
                    position=(x + sx * (half - 0.03), y + sy * (half - 0.03), leg / 2.0),
                )
            )

    def _frame_view(self, points: list[np.ndarray]) -> None:
        """A viewpoint (view_eye, view_target) from the front right that sees every point."""
        pts = np.array(points, dtype=float)
        target = pts.mean(axis=0)
        radius = float(np.linalg.norm(pts - target, axis=1).max()) + 0.15
        direction = np.array([1.0, -1.2, 0.9])
        self.view_target = target
        self.view_eye = target + 2.2 * radius * direction / np.linalg.norm(direction)

    # -- the live camera --------------------------------------------------------------
    def update_camera(self, oMc: np.ndarray, camera: Intrinsics, image: np.ndarray | None) -> None:
        """Put the live frustum at wMo · oMc, with image (H, W, 3) on it when given."""
        pose = pose_args(self.wMo @ oMc)
        if self.camera is None:
            self.camera = add_frustum(
                self.scene,
                "/camera",
                camera,
                (230, 60, 40),
                thickness=0.003,
                image=image,
                format="jpeg",
                jpeg_quality=80,
                **pose,
            )
            return
        self.camera.wxyz = pose["wxyz"]
        self.camera.position = pose["position"]
        if image is not None:
            self.camera.image = image

    def update_trajectory(self, centres_o: np.ndarray) -> None:
        """The camera centres so far (k, 3) in O, as a polyline."""
        if len(centres_o) < 2:
            pts = np.zeros((1, 2, 3), dtype=np.float32)
        else:
            w = centres_o @ self.wMo[:3, :3].T + self.wMo[:3, 3]
            pts = np.stack([w[:-1], w[1:]], axis=1).astype(np.float32)
        if self.trajectory is None:
            self.trajectory = self.scene.add_line_segments(
                "/trajectory",
                pts,
                colors=(230, 60, 40),
                thickness=0.0015,
                visible=self.trajectory_visible,
            )
        else:
            self.trajectory.points = pts
        self.trajectory.visible = self.trajectory_visible and len(centres_o) >= 2

    def set_trajectory_visible(self, visible: bool) -> None:
        self.trajectory_visible = visible
        if self.trajectory is not None:
            self.trajectory.visible = visible

    # -- the initial camera's drag handle ---------------------------------------------
    def note_handle_pose(self, wMc: np.ndarray) -> None:
        """The user dragged the handle to wMc (the client shows it there already)."""
        self._handle_wMc = np.array(wMc, dtype=float)

    def update_handle(self, visible: bool, wMc: np.ndarray | None) -> None:
        """Show (or hide) the handle, at wMc (None: where it is). The pose is sent only when
        it differs from where the handle was last put or dragged: the pose a drag produced
        never goes back to a client still dragging."""
        if wMc is not None and not _same_pose(wMc, self._handle_wMc):
            self._handle_wMc = np.array(wMc, dtype=float)
            pose = pose_args(self._handle_wMc)
            self.handle.wxyz = pose["wxyz"]
            self.handle.position = pose["position"]
        if self.handle.visible != visible:
            self.handle.visible = visible

    # -- the arm ----------------------------------------------------------------------
    def set_arm(self, key: str | None, geometries: list[Any] | None) -> str:
        """Show the arm's meshes (`robots.geometry` placements), or none (key None).

        Returns "" or why some meshes could not be loaded (those are left out)."""
        if key == self.arm_key:
            return ""
        for h in self.arm_nodes.values():
            h.remove()
        self.arm_nodes = {}
        self.arm_key = key
        problem = ""
        for g in geometries or []:
            try:  # a mesh that cannot be read or sent is left out, never the whole lab
                mesh = geometry_mesh(g)
                if mesh is None:
                    continue
                color = np.asarray(getattr(g, "color", None) or (0.8, 0.8, 0.8, 1.0), float)
                if color.max() <= 1.0:
                    color = color * 255.0
                mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=color.astype(np.uint8))
                self.arm_nodes[g.name] = self.scene.add_mesh_trimesh(
                    f"/arm/{_node_name(g.name)}",
                    mesh,
                    visible=self.arm_visible,
                    **pose_args(g.wMg),
                )
            except (ImportError, ValueError, OSError) as exc:  # e.g. .dae needs pycollada
                problem = problem or f"{type(exc).__name__}: {exc}"
        return problem

    def update_arm(self, geometries: list[Any]) -> None:
        """Move the arm's meshes to their placements (same names as in set_arm)."""
        for g in geometries:
            h = self.arm_nodes.get(g.name)
            if h is not None:
                p = pose_args(g.wMg)
                h.wxyz = p["wxyz"]
                h.position = p["position"]

    def set_arm_visible(self, visible: bool) -> None:
        self.arm_visible = visible
        for h in self.arm_nodes.values():
            h.visible = visible


def _same_pose(a: np.ndarray, b: np.ndarray | None, tol: float = 1e-7) -> bool:
    return b is not None and bool(np.abs(np.asarray(a, float) - b).max() < tol)


def _node_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in name)
