"""Linearising the simulated plant around a pose: ``linearize_station(scenario, pose, commands)``.

Drake's ``Linearize`` / ``FirstOrderTaylorApproximation`` cannot be used on this project's diagrams,
and on the closed loop they abort the process (a failed C++ condition, not a Python exception):

* they need a system whose state is all continuous or all discrete; the station mixes the plant's
  continuous state with sampled sensors and the wrench's ZeroOrderHold, and the closed loop adds
  the controller, tracker and estimator, which sample and hold (periodic discrete updates) and
  keep abstract state (the tracker's window of poses, the estimator's batch);
* they differentiate with AutoDiffXd, and the Python LeafSystems (the eddy-current wrench, drag,
  sensors, the inverse solver) have no scalar conversion.

So the closed loop has no linearisation in Drake's sense: it is a sampled-data system whose
controller solves a nonconvex program (Eqs. 17-18) at every tick.  What is well defined, and what
``linearize_station`` gives, is the continuous plant x' = f(x, u) (the MultibodyPlant body with
the world's eddy-current wrench and, in the tank, Eq. 24 drag; no hold) around an operating point
(pose, velocity, dipole commands), by central finite differences of ``CalcTimeDerivatives``:

    x' ~ f0 + A (x - x0) + B (u - u0)

x is the plant's continuous state in its own coordinates (``state_names``: PlanarJoint
[x, y, theta, vx, vy, omega_z] in the tank; for a free body [qw, qx, qy, qz, x, y, z, wx, wy, wz,
vx, vy, vz], the quaternion as four coordinates) and u the station's ``dipole_commands`` (5 n;
the wrench model normalises the axis entries, so their columns are the derivative along each raw
entry; an idle source's columns are zero, since its wrench is m^2 K).
``affine_system()`` returns it as a Drake ``AffineSystem`` (with f0, since a pose with a nonzero
field is not an equilibrium) to analyse or simulate with Drake's tools.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram
from pydrake.systems.primitives import AffineSystem

from eddy_drake.common import layouts
from eddy_drake.diagrams.station import MakeEddyStation, initial_pose_transform
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario

CLOSED_LOOP_SYSTEMS = ("wrench_inverse_controller", "pose_tracker", "omnimagnet_driver")


@dataclass
class PlantLinearization:
    """x' ~ f0 + A (x - x0) + B (u - u0) (module docstring)."""

    A: np.ndarray
    B: np.ndarray
    f0: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    state_names: list[str]
    input_names: list[str]

    def affine_system(self) -> AffineSystem:
        """The linearisation as a Drake AffineSystem in the deviations (x - x0, u - u0); its
        output is the deviation of the state."""
        n = len(self.x0)
        return AffineSystem(
            self.A, self.B, self.f0, np.eye(n), np.zeros((n, len(self.u0))), np.zeros(n)
        )


def linearize_station(
    scenario: Scenario | Diagram,
    pose=None,
    dipole_commands=None,
    *,
    velocity=None,
    relative_step: float = 1e-6,
) -> PlantLinearization:
    """Linearises the simulated plant of ``scenario`` around an operating point.

    Args:
        scenario: the scenario (a closed-loop or hardware Diagram is refused, see Raises).
        pose: 7: [p (m), q (w, x, y, z)]; default the scenario's initial pose.
        dipole_commands: 5 n (layouts.py); default zero field.
        velocity: 6: [v (m/s), omega (rad/s)], world frame; default at rest.
        relative_step: the finite-difference step, relative to max(1, |x_i|) (or |u_i|).

    Raises:
        ValueError: ``scenario`` is a built Diagram, e.g. the closed loop: the message says why
            that cannot be linearised (the module docstring) instead of letting Drake abort.
    """
    if isinstance(scenario, Diagram):
        inside = [n for n in CLOSED_LOOP_SYSTEMS if scenario.HasSubsystemNamed(n)]
        what = "the closed loop (it contains " + ", ".join(inside) + ")" if inside else "a Diagram"
        raise ValueError(
            f"scenario: {what} cannot be linearised: its controller, tracker and estimator sample "
            "and hold (discrete updates with abstract state) and its Python systems have no "
            "AutoDiff scalar conversion, so Drake's Linearize would abort. Pass the Scenario: "
            "linearize_station linearises the continuous plant x' = f(x, dipole_commands) around "
            "a pose by finite differences (diagrams/linearization.py)."
        )
    # The plant without the wrench's hold: f is then the wrench at the state itself.
    plain = dataclasses.replace(
        scenario, simulation=dataclasses.replace(scenario.simulation, wrench_update_period_s=0.0)
    )
    station = MakeEddyStation(plain)
    plant = station.GetSubsystemByName("plant")
    body = plant.GetBodyByName("object")
    count = scenario_build.source_layout(scenario).count
    u0 = (
        np.zeros(layouts.DIPOLE_COMMAND_WIDTH * count)
        if dipole_commands is None
        else np.asarray(dipole_commands, dtype=float).reshape(-1)
    )
    if u0.shape != (layouts.DIPOLE_COMMAND_WIDTH * count,):
        raise ValueError(
            f"dipole_commands: expected {layouts.DIPOLE_COMMAND_WIDTH * count} entries "
            f"(5 per source), got {u0.size}"
        )
    context = station.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    if pose is not None:
        transform = initial_pose_transform(scenario, pose)
        if plant.HasJointNamed("planar"):
            yaw = transform.rotation().ToRollPitchYaw().yaw_angle()
            plant.GetJointByName("planar").set_pose(
                plant_context, transform.translation()[0:2], yaw
            )
        else:
            plant.SetFreeBodyPose(plant_context, body, transform)
    if velocity is not None:
        from pydrake.multibody.math import SpatialVelocity

        velocity = np.asarray(velocity, dtype=float).reshape(6)
        if plant.HasJointNamed("planar"):
            joint = plant.GetJointByName("planar")
            joint.set_translational_velocity(plant_context, velocity[0:2])
            joint.set_angular_velocity(plant_context, velocity[5])
        else:
            plant.SetFreeBodySpatialVelocity(
                plant_context, body, SpatialVelocity(velocity[3:6], velocity[0:3])
            )
    input_port = station.GetInputPort("dipole_commands")
    x0 = context.get_continuous_state_vector().CopyToVector()
    derivatives = station.AllocateTimeDerivatives()

    def f(x, u):
        # Through the Context's setter, so every cached value that depends on x is invalidated.
        context.SetContinuousState(x)
        input_port.FixValue(context, u)
        station.CalcTimeDerivatives(context, derivatives)
        return derivatives.CopyToVector()

    f0 = f(x0, u0)
    A = np.empty((len(x0), len(x0)))
    for i in range(len(x0)):
        h = relative_step * max(1.0, abs(x0[i]))
        step = np.zeros_like(x0)
        step[i] = h
        A[:, i] = (f(x0 + step, u0) - f(x0 - step, u0)) / (2 * h)
    B = np.zeros((len(x0), len(u0)))
    for j in range(len(u0)):
        source = j // layouts.DIPOLE_COMMAND_WIDTH
        if u0[source * layouts.DIPOLE_COMMAND_WIDTH] <= 0.0:
            # An idle source: its wrench is m^2 K (m >= 0), so every derivative at m = 0 is 0
            # (and its axis and frequency are not even read).
            continue
        h = relative_step * max(1.0, abs(u0[j]))
        step = np.zeros_like(u0)
        step[j] = h
        B[:, j] = (f(x0, u0 + step) - f(x0, u0 - step)) / (2 * h)
    f(x0, u0)  # leave the context at the operating point
    input_names = [
        f"source_{k}.{name}"
        for k in range(count)
        for name in layouts.DipoleCommandView.get_fields()
    ]
    return PlantLinearization(
        A, B, f0, x0, u0, list(plant.GetStateNames(add_model_instance_prefix=False)), input_names
    )
