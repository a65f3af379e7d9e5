"""The arm's meshes placed at a configuration: plain data for a 3-D scene (no viewer here).

Geometry comes from the URDF through Pinocchio (one source of kinematics), loaded once per
arm and kind; visual meshes take about 0.5 s to load, collision meshes much less.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robots.arms import Arm
from vs25.errors import InputError

GEOMETRY_KINDS = ("collision", "visual")


class GeometryPlacement(NamedTuple):
    """One geometry object of the arm, placed in the robot world frame.

    mesh_path is "" for a primitive shape (then `shape` and `dimensions` describe it).
    """

    name: str
    mesh_path: str  # absolute path of the mesh file (.stl, .dae, ...)
    scale: np.ndarray  # (3,) mesh scale
    wMg: np.ndarray  # (4, 4) pose of the geometry in the world
    color: tuple[float, float, float, float] | None  # rgba from the URDF material, or None
    shape: str  # "mesh", "box", "cylinder", "sphere", "capsule" or the coal class name
    dimensions: tuple[float, ...]  # box (lx, ly, lz); cylinder, capsule (r, length); sphere (r,)


def geometry_model(arm: Arm, kind: str = "collision") -> pin.GeometryModel:
    """The arm's reduced geometry model of this kind (cached on the arm)."""
    if kind not in GEOMETRY_KINDS:
        raise InputError(
            f"Unknown geometry kind {kind!r}; choose one of {', '.join(GEOMETRY_KINDS)}."
        )
    with arm._geometry_lock:
        geom = arm._geometry.get(kind)
        if geom is None:
            gtype = pin.GeometryType.COLLISION if kind == "collision" else pin.GeometryType.VISUAL
            full_geom = pin.buildGeomFromUrdf(
                arm.full_model, arm.urdf_path, gtype, package_dirs=[arm.package_dir]
            )
            if arm.locked_joint_ids:
                _, geom = pin.buildReducedModel(
                    arm.full_model, full_geom, list(arm.locked_joint_ids), arm.q_full_reference
                )
            else:
                geom = full_geom
            arm._geometry[kind] = geom
    return geom


def _shape(obj: pin.GeometryObject) -> tuple[str, tuple[float, ...]]:
    if obj.meshPath and not obj.meshPath.startswith(("BOX", "CYLINDER", "SPHERE", "CAPSULE")):
        return "mesh", ()
    g = obj.geometry
    name = type(g).__name__
    if name == "Box":
        return "box", tuple(float(x) for x in 2.0 * np.asarray(g.halfSide))
    if name in ("Cylinder", "Capsule"):
        return name.lower(), (float(g.radius), 2.0 * float(g.halfLength))
    if name == "Sphere":
        return "sphere", (float(g.radius),)
    return name, ()


def geometry_placements(
    arm: Arm, q: np.ndarray, kind: str = "collision"
) -> list[GeometryPlacement]:
    """Every geometry object of the arm at configuration q (nq,), in the robot world frame."""
    q = np.asarray(q, dtype=float)
    if q.shape != (arm.nq,):
        raise InputError(f"q must have {arm.nq} values for the {arm.name}, got shape {q.shape}.")
    geom = geometry_model(arm, kind)
    data = arm.model.createData()
    gdata = pin.GeometryData(geom)
    pin.updateGeometryPlacements(arm.model, data, geom, gdata, q)
    out = []
    for obj, oMg in zip(geom.geometryObjects, gdata.oMg, strict=True):
        shape, dims = _shape(obj)
        color = tuple(float(c) for c in obj.meshColor) if obj.overrideMaterial else None
        out.append(
            GeometryPlacement(
                name=obj.name,
                mesh_path=obj.meshPath if shape == "mesh" else "",
                scale=np.array(obj.meshScale, dtype=float),
                wMg=oMg.homogeneous.copy(),
                color=color,
                shape=shape,
                dimensions=dims,
            )
        )
    return out
