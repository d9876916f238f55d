"""What the 3D view draws: the object's shape, the raft, the tank walls and water, the sources.

``object_primitives(scenario)`` are the object's real shape (``eddy_drake.physics.shapes``: the library's
solids, not the sphere lattices the truth model integrates) in its body frame (the raft in the
tank); ``world_primitives(scenario)`` the fixed scene (tank walls and water surface in 3-DOF, one
box per Omnimagnet; they ride on the servicer when there is one, ``servicer_primitives`` its bus).
The station registers both as SceneGraph illustration geometry on its
MultibodyPlant, and ``eddy_drake.systems.meshcat_overlay`` draws the same object shapes as the reference's
ghost, so the two always agree.

The tank's depth and wall thickness and the Omnimagnet's size are not in the paper; they only
change the picture (the physics uses the tank's half-widths and the sources' positions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Cylinder, Mesh, Rgba, Shape, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from eddy_drake.physics import mesh_files, shapes
from eddy_drake.physics.objects import MATERIALS
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario

# Picture only (module docstring): the tank's depth below and rim above the water, its walls.
TANK_DEPTH_M = 0.05
TANK_RIM_M = 0.02
TANK_WALL_M = 0.004
OMNIMAGNET_SIDE_M = 0.05  # the cube drawn at each source (the paper's Omnimagnet is ~ this size)
RAFT_THICKNESS_M = 0.006

_MATERIAL_COLORS = {
    "copper": Rgba(0.80, 0.45, 0.20, 1.0),
    "aluminum": Rgba(0.78, 0.80, 0.83, 1.0),
    "aluminium": Rgba(0.78, 0.80, 0.83, 1.0),
    "brass": Rgba(0.85, 0.70, 0.25, 1.0),
    "titanium": Rgba(0.50, 0.52, 0.60, 1.0),
}
_DEFAULT_COLOR = Rgba(0.6, 0.6, 0.65, 1.0)
#: Pieces of a conductivity that is no named material's, one colour per distinct sigma.
_OTHER_CONDUCTOR_COLORS = (
    Rgba(0.30, 0.60, 0.35, 1.0),
    Rgba(0.55, 0.35, 0.65, 1.0),
    Rgba(0.20, 0.55, 0.60, 1.0),
)
INSERT_COLOR = Rgba(0.25, 0.25, 0.28, 1.0)
RAFT_COLOR = Rgba(0.95, 0.95, 0.90, 1.0)
WALL_COLOR = Rgba(0.45, 0.65, 0.90, 0.35)
WATER_COLOR = Rgba(0.30, 0.55, 0.95, 0.15)
SOURCE_COLOR = Rgba(0.35, 0.10, 0.10, 1.0)
FAILED_SOURCE_COLOR = Rgba(0.40, 0.40, 0.40, 1.0)
SERVICER_COLOR = Rgba(0.85, 0.75, 0.30, 0.6)


@dataclass(frozen=True)
class VisualPrimitive:
    """One shape at ``pose`` (in the body frame, or the world's) with a colour."""

    name: str
    shape: Shape
    pose: RigidTransform
    color: Rgba


def _color(material_name: str) -> Rgba:
    return _MATERIAL_COLORS.get(material_name, _DEFAULT_COLOR)


def object_shape_spec(scenario: Scenario) -> dict:
    """The object's real shape as an ``eddy_drake.physics.shapes`` spec (body frame, origin at the com):
    ``ObjectConfig.to_shape_spec``, not the sphere lattice a truth model may stand in for it."""
    return scenario.object.to_shape_spec()


def _object_material(scenario: Scenario) -> str:
    return scenario.object.conductor_material()


def _drake_shape(item: dict) -> Shape:
    if item["kind"] == "mesh":
        # Drake's Mesh reads OBJ: the body-frame surface, written once into the cache.
        return Mesh(
            str(mesh_files.obj_for_drawing(item["geometry"], mesh_files.drawing_cache_dir()))
        )
    if item["kind"] == "sphere":
        return Sphere(item["radius"])
    if item["kind"] == "cylinder":
        return Cylinder(item["radius"], item["length"])
    return Box(*item["size"])


def _piece_colors(items, object_color: Rgba) -> list[Rgba]:
    """One colour per material: a piece without its own conductivity takes the object's, one with
    a named material's sigma that material's, any other sigma one of ``_OTHER_CONDUCTOR_COLORS``
    (in order of first appearance); inserts are iron."""
    by_sigma = {m.conductivity: _color(name) for name, m in MATERIALS.items()}
    others: dict[float, Rgba] = {}
    colors = []
    for item in items:
        sigma = item.get("conductivity")
        if item["role"] == "insert":
            colors.append(INSERT_COLOR)
        elif sigma is None:
            colors.append(object_color)
        elif sigma in by_sigma:
            colors.append(by_sigma[sigma])
        else:
            palette = _OTHER_CONDUCTOR_COLORS
            colors.append(others.setdefault(sigma, palette[len(others) % len(palette)]))
    return colors


def object_primitives(scenario: Scenario) -> list[VisualPrimitive]:
    """The object's visual shapes in its body frame (plus the raft when it floats in one), each
    piece in its material's colour (``_piece_colors``)."""
    items = shapes.visual_primitives(object_shape_spec(scenario))
    colors = _piece_colors(items, _color(_object_material(scenario)))
    prims: list[VisualPrimitive] = []
    for k, (item, color) in enumerate(zip(items, colors, strict=True)):
        pose = RigidTransform(RotationMatrix(np.asarray(item["rotation"])), item["position"])
        prims.append(VisualPrimitive(f"{item['kind']}_{k}", _drake_shape(item), pose, color))
    obj = scenario.object
    if scenario_build.is_planar(scenario) and obj.in_raft:
        raft = Cylinder(scenario.tank.object_clearance, RAFT_THICKNESS_M)
        prims.append(VisualPrimitive("raft", raft, RigidTransform(), RAFT_COLOR))
    return prims


def servicer_primitives(scenario: Scenario) -> list[VisualPrimitive]:
    """The servicer's bus, a box at its centre of mass (servicer frame; none without one).  The
    sources' cubes (``world_primitives``) ride on the servicer too."""
    config = scenario.servicer
    if config is None:
        return []
    box = Box(*[float(side) for side in config.size])
    pose = RigidTransform(np.asarray(config.center_of_mass, float))
    return [VisualPrimitive("servicer_bus", box, pose, SERVICER_COLOR)]


def world_primitives(scenario: Scenario) -> list[VisualPrimitive]:
    """The fixed scene: one cube per source; in the tank also its walls and the water surface."""
    prims: list[VisualPrimitive] = []
    layout = scenario_build.source_layout(scenario)
    active = scenario_build.active_sources(scenario)
    side = OMNIMAGNET_SIDE_M
    for k, position in enumerate(layout.positions):
        rotation = RotationMatrix(np.asarray(layout.orientations[k], float))
        prims.append(
            VisualPrimitive(
                f"source_{k}",
                Box(side, side, side),
                RigidTransform(rotation, np.asarray(position, float)),
                SOURCE_COLOR if active[k] else FAILED_SOURCE_COLOR,
            )
        )
    if scenario_build.is_planar(scenario):
        tank = scenario.tank
        hx, hy, t = tank.half_width_x, tank.half_width_y, TANK_WALL_M
        height = TANK_DEPTH_M + TANK_RIM_M
        z = 0.5 * (TANK_RIM_M - TANK_DEPTH_M)
        for name, size, center in [
            ("wall_px", (t, 2 * hy + 2 * t, height), (hx + t / 2, 0.0, z)),
            ("wall_nx", (t, 2 * hy + 2 * t, height), (-hx - t / 2, 0.0, z)),
            ("wall_py", (2 * hx, t, height), (0.0, hy + t / 2, z)),
            ("wall_ny", (2 * hx, t, height), (0.0, -hy - t / 2, z)),
            ("floor", (2 * hx + 2 * t, 2 * hy + 2 * t, t), (0.0, 0.0, -TANK_DEPTH_M - t / 2)),
        ]:
            prims.append(VisualPrimitive(name, Box(*size), RigidTransform(center), WALL_COLOR))
        prims.append(
            VisualPrimitive(
                "water",
                Box(2 * hx, 2 * hy, 1e-3),
                RigidTransform([0.0, 0.0, -RAFT_THICKNESS_M / 2]),
                WATER_COLOR,
            )
        )
    return prims
