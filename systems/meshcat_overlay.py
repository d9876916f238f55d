"""MeshcatOverlay: the reference pose as a ghost of the object and each source's rotation axis.

What SceneGraph cannot draw because it is not geometry of the world: the pose the controller is
asked to reach (a translucent copy of the object's shapes at the reference trajectory's pose) and
the commanded rotation axis omega_hat of each source's dipole (an arrow from the source's centre
whose length grows with the commanded dipole strength m; hidden while m = 0).

Every update is also recorded (``time_in_recording`` = the Context's time) when the Meshcat is
recording, so a ``Meshcat.StaticHtml()`` page replays the ghost and the arrows with the geometry.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import Cylinder, Meshcat, MeshcatCone, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import EventStatus, LeafSystem

from eddy_drake.common import layouts
from eddy_drake.common.validation import as_positive_array

ARROW_BASE_M = 0.03  # an arrow of m = 0+ still reaches out of the drawn Omnimagnet cube
ARROW_SPAN_M = 0.07  # added at m = m_max
_ARROW_RADIUS_M = 0.003
_HEAD_LENGTH_M = 0.015
_ARROW_COLOR = Rgba(0.95, 0.15, 0.10, 1.0)


class MeshcatOverlay(LeafSystem):
    """Draws the reference ghost and the dipole rotation axes in a Meshcat (a visualiser).

    Input ports:
        desired_state (19): [pose (7: p m, q w x y z), velocity (6), acceleration (6)] of the
            reference; only the pose is drawn.
        dipole_commands (5 n): per source [m A m^2, omega_hat (3), frequency Hz].

    No output ports.  A periodic publish every ``period_s`` (and one at initialization) sets the
    Meshcat transforms.  Its only Python state is the Meshcat handle (a visualiser's, as Drake's
    own MeshcatVisualizer).

    Args:
        meshcat: the Meshcat to draw in.
        ghost_shapes: (name, Shape, RigidTransform in the body frame, Rgba) of the object.
        source_positions: (n, 3) m, the arrows' origins.
        max_dipole: m_max, A m^2 (an arrow's full length).
        period_s: the publish period, s.
        prefix: the Meshcat path everything is drawn under.
        ghost_alpha: the ghost's opacity.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        ghost_shapes,
        source_positions,
        max_dipole: float,
        *,
        period_s: float = 0.1,
        prefix: str = "overlay",
        ghost_alpha: float = 0.3,
    ):
        super().__init__()
        self._meshcat = meshcat
        self._ghost_shapes = list(ghost_shapes)
        self._positions = np.asarray(source_positions, dtype=float).reshape(-1, 3)
        self._max_dipole = float(as_positive_array("max_dipole", max_dipole))
        self._prefix = "/" + prefix.strip("/")
        self._alpha = float(ghost_alpha)
        count = len(self._positions)
        self._desired = self.DeclareVectorInputPort("desired_state", layouts.DESIRED_STATE_SIZE)
        self._dipoles = self.DeclareVectorInputPort(
            "dipole_commands", layouts.DIPOLE_COMMAND_WIDTH * count
        )
        period_s = float(as_positive_array("period_s", period_s))
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._initialize)

    def _initialize(self, context):
        meshcat, prefix = self._meshcat, self._prefix
        for name, shape, pose, color in self._ghost_shapes:
            path = f"{prefix}/reference/{name}"
            meshcat.SetObject(path, shape, Rgba(color.r(), color.g(), color.b(), self._alpha))
            meshcat.SetTransform(path, pose)
        for k in range(len(self._positions)):
            add_arrow(meshcat, f"{prefix}/dipole_axis_{k}", _ARROW_COLOR)
        return self._publish(context)

    def _publish(self, context):
        meshcat, prefix, time = self._meshcat, self._prefix, context.get_time()
        pose = self._desired.Eval(context)[layouts.DESIRED_POSE]
        if np.all(np.isfinite(pose)):
            rotation = RotationMatrix(Quaternion(pose[3:7] / np.linalg.norm(pose[3:7])))
            meshcat.SetTransform(
                f"{prefix}/reference", RigidTransform(rotation, pose[0:3]), time_in_recording=time
            )
        dipoles = self._dipoles.Eval(context).reshape(-1, layouts.DIPOLE_COMMAND_WIDTH)
        for k, (strength, *axis) in enumerate(dipoles[:, 0:4]):
            path = f"{prefix}/dipole_axis_{k}"
            axis = np.asarray(axis)
            norm = np.linalg.norm(axis)
            visible = bool(strength > 0.0 and np.isfinite(norm) and norm > 0.0)
            meshcat.SetProperty(path, "visible", visible, time_in_recording=time)
            if not visible:
                continue
            length = ARROW_BASE_M + ARROW_SPAN_M * min(strength / self._max_dipole, 1.0)
            set_arrow(meshcat, path, self._positions[k], axis, length, time)
        return EventStatus.Succeeded()


def add_arrow(
    meshcat: Meshcat, path: str, color: Rgba, *, radius=_ARROW_RADIUS_M, head=_HEAD_LENGTH_M
) -> None:
    """An arrow at ``path`` along its +z: a unit shaft (``set_arrow`` scales it) and a cone head."""
    meshcat.SetObject(f"{path}/shaft/body", Cylinder(radius, 1.0), color)
    meshcat.SetTransform(f"{path}/shaft/body", RigidTransform([0.0, 0.0, 0.5]))
    meshcat.SetObject(f"{path}/head", MeshcatCone(head, 2 * radius, 2 * radius), color)


def set_arrow(meshcat: Meshcat, path: str, origin, direction, length: float, time: float) -> None:
    """Points the arrow at ``path`` from ``origin`` along ``direction`` (nonzero), ``length`` m
    long, recorded at ``time``."""
    direction = np.asarray(direction, dtype=float)
    rotation = RotationMatrix.MakeFromOneVector(direction / np.linalg.norm(direction), 2)
    meshcat.SetTransform(path, RigidTransform(rotation, origin), time_in_recording=time)
    meshcat.SetProperty(f"{path}/shaft", "scale", [1.0, 1.0, length], time)
    meshcat.SetTransform(
        f"{path}/head",
        RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.0, 0.0, length]),
        time_in_recording=time,
    )
