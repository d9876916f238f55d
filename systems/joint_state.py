"""JointStateReporter: the object's 13-vector state read from the plant's generalized state.

The station's object hangs from the world by one joint: a PlanarJoint (the tank: q = [x, y, yaw],
v = [vx, vy, yaw rate], world frame, z = 0) or the floating body's QuaternionFloatingJoint (6-DOF:
q = [qw, qx, qy, qz, x, y, z], v = [omega, v], both in the world frame).  Either way the body's pose
and spatial velocity are the joint coordinates themselves, so this reads them from
``plant.get_state_output_port()`` in plain floats instead of evaluating the kinematics and
converting the plant's lists of poses and velocities (``BodyStateReporter``, the general form, gives
the same numbers; tests/common/test_fast_paths.py).  A simulation-only "cheat" port, as BodyStateReporter.
"""

from __future__ import annotations

import math

from pydrake.systems.framework import LeafSystem

from eddy_drake.common.layouts import STATE_SIZE


class JointStateReporter(LeafSystem):
    """The state [p (3) m, q (4) w x y z, v (3) m/s, omega (3) rad/s] (world frame) of a body on a
    world PlanarJoint or a floating body.

    Input ports:
        plant_state: the plant's [q; v] (``plant.get_state_output_port()``).
    Output ports:
        state (13).
    """

    def __init__(self, plant, body, planar_joint=None):
        """Args: ``plant`` finalized; ``body`` the object; ``planar_joint`` its PlanarJoint with
        the world frame as parent and the body frame as child, or None for a floating body."""
        super().__init__()
        positions = plant.num_positions()
        if planar_joint is not None:
            if (
                planar_joint.frame_on_parent().index() != plant.world_frame().index()
                or planar_joint.frame_on_child().index() != body.body_frame().index()
            ):
                raise ValueError("planar_joint: must join the world frame to the body frame")
            self._planar = True
            self._q = planar_joint.position_start()
            self._v = positions + planar_joint.velocity_start()
        else:
            if not body.is_floating_base_body():
                raise ValueError(f"body: {body.name()!r} is neither planar-jointed nor floating")
            self._planar = False
            self._q = body.floating_positions_start()
            self._v = positions + body.floating_velocities_start_in_v()
        self._plant_state = self.DeclareVectorInputPort(
            "plant_state", positions + plant.num_velocities()
        )
        self.DeclareVectorOutputPort(
            "state",
            STATE_SIZE,
            self._calc_state,
            prerequisites_of_calc={self._plant_state.ticket()},
        )

    def _calc_state(self, context, output):
        x = self._plant_state.Eval(context)
        q, v = self._q, self._v
        if self._planar:
            yaw = float(x[q + 2])
            w, z = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
            if w < 0.0:  # the canonical quaternion (w >= 0), as RotationMatrix.ToQuaternion
                w, z = -w, -z
            output.SetFromVector(
                [x[q], x[q + 1], 0.0, w, 0.0, 0.0, z, x[v], x[v + 1], 0.0, 0.0, 0.0, x[v + 2]]
            )
            return
        qw, qx, qy, qz = x[q : q + 4].tolist()
        norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if qw < 0.0:
            norm = -norm
        output.SetFromVector(
            [
                x[q + 4],
                x[q + 5],
                x[q + 6],
                qw / norm,
                qx / norm,
                qy / norm,
                qz / norm,
                x[v + 3],
                x[v + 4],
                x[v + 5],
                x[v],
                x[v + 1],
                x[v + 2],
            ]
        )
