"""WrenchInverseController: PD on the reference, then invert the wrench model (Eq. 17 or Eq. 18).

Inputs ``estimated_state`` (13), ``desired_state`` (19), ``object_parameters`` (2); outputs
``command`` (6: source index, m, psi, xi, valid, time) and ``solver_cost`` (1), both held in
discrete state and updated once per control period (sample-and-hold, like the rig).  The policy is
``"wrench"`` (Eq. 17, desired wrench = nominal mass x PD acceleration) or ``"inverse_dynamics"``
(Eq. 18 with M(lambda) of Eq. 19 plus the raft); the model ``"continuous"`` (Eqs. 2-16) or
``"discrete"`` (the Pham-2021 baseline).  A state with NaN, or a solver error, yields an invalid
command, which the driver turns into a zero field.

``actuation="superposition"`` (the paper's §6) solves the same Eq. 17 / Eq. 18 over every source's
dipole phasor at once (``eddy_drake.control.superposition_inverse`` on ``superposition_model``: the exact
sphere, ``superposition.ExactSphereModel``, or the dipole-order model, with the estimated radius
and conductivity) and writes an extra output ``phasor_command`` (6 n + 2,
layouts.py) for ``PhasorOmnimagnetDriver``; ``command`` then stays invalid (zero field from the
one-source driver), so a diagram wired for one source at a time stays safe.

``object_model="response"`` replaces the equivalent sphere with a known shape's FEM response at the
estimated pose (``eddy_drake.control.response_inverse.KnownShapeInverse``, one source at a time or
superposed); ``object_parameters`` and ``object_density`` are then unused, and Eq. 18's mass is the
given ``known_mass_diagonal`` (plus the raft).

In orbit the sources ride on the servicer: with ``servicer_state`` connected (its navigation) the
controller's model holds the sources at their mounting positions in the servicer's frame and solves
there (``eddy_drake.physics.reaction``, identity 3.): the debris estimate seen from the servicer, the
PD's world-frame target turned into its frame, the chosen axis or phasors turned back into the
world for the command.  A servicer state with NaN yields an invalid command (zero field).

``object_model="tensor"`` (§6) inverts the identified anisotropic response at the estimated pose
(``eddy_drake.control.tensor_inverse``, one source at a time or superposed), read every period from
the extra input ``tensor_parameters`` (``layouts.tensor_parameters_size``: theta, then the
estimated mass (m, I_x, I_y, I_z), Eq. 18's mass with the raft added); a non-finite input or a
non-positive mass there yields an invalid command.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts, rotations
from eddy_drake.common.layouts import (
    ANGULAR_VELOCITY,
    COMMAND_SIZE,
    DESIRED_STATE_SIZE,
    PARAMETER_SIZE,
    POSITION,
    QUATERNION,
    STATE_SIZE,
    VELOCITY,
)
from eddy_drake.common.options import (
    Actuation,
    ControllerCoefficients,
    ControllerModel,
    ObjectModel,
    OrientationMode,
    Policy,
    SuperpositionModel,
    choices,
)
from eddy_drake.control import inverse, superposition_inverse
from eddy_drake.control.feedback import PdGains, pd_acceleration_floats
from eddy_drake.control.response_inverse import KnownShapeInverse
from eddy_drake.control.tensor_inverse import TensorInverse
from eddy_drake.estimation.tensor_identification import mass_diagonal
from eddy_drake.physics import reaction, superposition
from eddy_drake.physics.dynamics import DragCoefficients, drag_wrench
from eddy_drake.physics.objects import sphere_mass_matrix_diagonal
from eddy_drake.physics.sources import OmnimagnetLimits


def _require_one_of(name: str, value, option_set) -> None:
    """ValueError naming ``name`` unless ``value`` is one of ``option_set``'s choices."""
    if value not in choices(option_set):
        raise ValueError(f"{name}: must be one of {list(choices(option_set))} (got {value!r})")


def _check_tensor(tensor) -> None:
    """ValueError (an invalid command) for ``tensor_parameters`` that are not usable."""
    if tensor is not None and tensor[0] is None:
        raise ValueError("tensor_parameters: not finite, or a mass not > 0")


class WrenchInverseController(LeafSystem):
    """WrenchInverseController.

    Input ports:
        estimated_state (13): [p (3) m, q (4) w x y z, v (3) m/s, omega (3) rad/s], world frame
        desired_state (19): [pose (7), velocity (6), acceleration (6)], m, m/s, m/s^2 (rad for angles)
        object_parameters (2): [radius m, conductivity S/m]
        object_density (1, optional): kg/m^3 for Eq. 19 (the estimator's, §6); unconnected: the
            fixed ``density``
        servicer_state (13, optional): the servicer's [p, q, v, omega] that carries the sources
            (module docstring); unconnected: the sources are fixed in the world
        tensor_parameters (P + 4, only with object_model="tensor"): the identified response's
            theta, then m kg, I_x, I_y, I_z kg m^2 (``layouts.tensor_parameters_size``)
    Output ports:
        command (6): [source index, dipole strength A m^2, psi rad, xi rad (Eq. 8), valid, time s]
        solver_cost (1): the Eq. 17 / 18 objective at the chosen command (weighted units)
        phasor_command (6 n + 2, only with actuation="superposition"): per source [Re M (3),
            Im M (3)] A m^2, then [valid, time s] (layouts.py)
    """

    def __init__(
        self,
        source_positions,
        *,
        policy: Policy,
        model: ControllerModel,
        gains: PdGains,
        weights,
        period_s: float,
        max_dipole: float,
        frequency_hz: float,
        coefficients: ControllerCoefficients,
        density: float,
        added_mass_diagonal=None,
        nominal_mass_diagonal=None,
        active=None,
        planar: bool = False,
        drag: DragCoefficients | None = None,
        orientation_mode: OrientationMode = "track",
        actuation: Actuation = "one_at_a_time",
        motion_induced: bool = False,
        superposition_model: SuperpositionModel = "exact",
        power_weight: float = 0.0,
        object_model: ObjectModel = "sphere",
        object_response=None,
        known_mass_diagonal=None,
        tensor_order: int = 1,
    ):
        """Args:
        source_positions: (n, 3) positions of the field sources: world, or the servicer's frame
            when ``servicer_state`` is connected.
        policy, model: see the module docstring.
        gains: PD gains (accelerations).
        weights: diagonal of Q (6).
        period_s: control period.
        max_dipole, frequency_hz, coefficients: the controller's model of the sources (Table 1 set).
        density: the object's assumed density for Eq. 19 (inverse dynamics).
        added_mass_diagonal: known extra mass (the raft), added to Eq. 19 (inverse dynamics).
        nominal_mass_diagonal: the wrench policy's scaling of the PD acceleration.
        active: boolean mask of usable sources (None: all).
        planar: the 3-DOF tank (the object's z is the water surface; ``inverse.InverseModel``).
        drag: if given, the known drag (Eq. 24) is fed forward.
        orientation_mode: "track" (PD on the pose) or "detumble" (position PD, angular part
            -orientation_damping * omega; see ``eddy_drake.control.feedback.pd_acceleration``).
        actuation: "one_at_a_time" or "superposition" (module docstring).
        motion_induced: the one-source model is evaluated at the spin-shifted frequency
            f + |omega| / (2 pi) of the estimated spin: a sphere spinning at omega sees a field
            turning against its spin at that frequency (``eddy_drake.physics.exact``), the braking axis
            of detumble; other axes see shifts between -|omega| and +|omega|.
        superposition_model: "exact" or "dipole_order" (``eddy_drake.physics.superposition``).
        power_weight: superposition only, lambda of the coil power term
            (``eddy_drake.control.superposition_inverse``; 0: none).
        object_model: "sphere" (the estimated r, sigma) or "response" (module docstring).
        object_response: the known shape's ``fem.Response`` (object_model "response").
        known_mass_diagonal: (6,) the known shape's mass matrix diagonal for Eq. 18, without the
            raft (object_model "response", policy "inverse_dynamics").
        tensor_order: the identified response's order (object_model "tensor").
        """
        super().__init__()
        _require_one_of("actuation", actuation, Actuation)
        self._actuation = actuation
        _require_one_of("superposition_model", superposition_model, SuperpositionModel)
        self._superposition_model = superposition_model
        self._power_weight = float(power_weight)
        self._source_positions = np.asarray(source_positions, dtype=float).reshape(-1, 3)
        self._frequency_hz = float(frequency_hz)
        self._active = None if active is None else np.asarray(active, dtype=bool)
        self._limits = OmnimagnetLimits(
            max_dipole=float(max_dipole), frequency_hz=float(frequency_hz)
        )
        if policy not in choices(Policy) or model not in choices(ControllerModel):
            raise ValueError(
                f"policy/model: expected policy in {sorted(choices(Policy))} and model in "
                f"{list(choices(ControllerModel))} (got {policy!r}, {model!r})"
            )
        _require_one_of("orientation_mode", orientation_mode, OrientationMode)
        self._orientation_mode = orientation_mode
        self._motion_induced = bool(motion_induced)
        self._policy = policy
        # Everything of Eq. 17/18 that does not change between control steps, validated once.
        self._inverse_model = inverse.InverseModel(
            np.asarray(source_positions, dtype=float).reshape(-1, 3),
            weights,
            policy=policy,
            discrete=model == "discrete",
            max_dipole=max_dipole,
            frequency_hz=frequency_hz,
            coefficients=coefficients,
            active=None if active is None else np.asarray(active, dtype=bool),
            planar=planar,
        )
        self._known_shape = self._known_shape_inverse(
            object_model, object_response, known_mass_diagonal, added_mass_diagonal
        )
        self._tensor = (
            TensorInverse(self._inverse_model, tensor_order, self._limits)
            if object_model == "tensor"
            else None
        )
        self._gains = gains
        self._density = float(density)
        self._added_mass = (
            np.zeros(6)
            if added_mass_diagonal is None
            else np.asarray(added_mass_diagonal, dtype=float)
        )
        self._nominal_mass = (
            np.ones(6) if nominal_mass_diagonal is None else np.asarray(nominal_mass_diagonal)
        )
        self._nominal_mass_floats = self._nominal_mass.astype(float).tolist()
        self._planar = planar
        self._drag = drag
        # Instrumentation only (wall-clock solve times for the summary), not dynamic state: it is
        # deliberately outside the Context and does not affect any output.
        self._solve_times_ms: list[float] = []
        # Eq. 19 (+ the raft) of the last (radius, density): a memo of the inputs, not state.
        self._mass_key = None
        self._mass = self._mass_floats = None

        self._declare_ports_and_state(period_s, actuation)

    def _known_shape_inverse(self, object_model, response, known_mass, added_mass):
        """The known-shape inverse (object_model "response"), or None; its Eq. 19 replacement."""
        if object_model not in choices(ObjectModel):
            raise ValueError(
                f"object_model: must be one of {list(choices(ObjectModel))} (got {object_model!r})"
            )
        self._known_mass = None
        if object_model in ("sphere", "tensor"):
            return None
        if response is None:
            raise ValueError("object_response: object_model 'response' needs the shape's response")
        if self._policy == "inverse_dynamics":
            if known_mass is None:
                raise ValueError("known_mass_diagonal: Eq. 18 on a known shape needs its mass")
            extra = np.zeros(6) if added_mass is None else np.asarray(added_mass, dtype=float)
            self._known_mass = np.asarray(known_mass, dtype=float).reshape(6) + extra
        return KnownShapeInverse(response, self._inverse_model, self._limits)

    def _declare_ports_and_state(self, period_s: float, actuation: str) -> None:
        """The ports, the command held in discrete state and its periodic update."""
        self._state = self.DeclareVectorInputPort("estimated_state", STATE_SIZE)
        self._desired = self.DeclareVectorInputPort("desired_state", DESIRED_STATE_SIZE)
        self._parameters = self.DeclareVectorInputPort("object_parameters", PARAMETER_SIZE)
        self._density_input = self.DeclareVectorInputPort("object_density", 1)
        self._servicer_input = self.DeclareVectorInputPort("servicer_state", STATE_SIZE)
        self._tensor_input = None
        if self._tensor is not None:
            theta_count = self._tensor.wrench_model.parameter_count
            self._tensor_input = self.DeclareVectorInputPort(
                "tensor_parameters", layouts.tensor_parameters_size(theta_count)
            )
        command_index = self.DeclareDiscreteState(BasicVector(np.zeros(COMMAND_SIZE)))
        cost_index = self.DeclareDiscreteState(BasicVector(np.zeros(1)))
        self._command_index = command_index
        self._cost_index = cost_index
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.DeclareStateOutputPort("command", command_index)
        self.DeclareStateOutputPort("solver_cost", cost_index)
        self._phasor_index = None
        if actuation == "superposition":
            count = len(self._source_positions)
            self._phasor_index = self.DeclareDiscreteState(
                BasicVector(np.zeros(layouts.phasor_command_size(count)))
            )
            self.DeclareStateOutputPort("phasor_command", self._phasor_index)

    def solve_times_ms(self) -> np.ndarray:
        """Wall-clock milliseconds of every solve so far (instrumentation)."""
        return np.asarray(self._solve_times_ms)

    def _update(self, context, discrete_state):
        # Plain floats and inverse.solve_command on this path (every period): numpy's per-call
        # overhead on 3- and 6-vectors and solve's re-validation of checked inputs were most of
        # the update's cost around the compiled solve.
        state = self._state.Eval(context).tolist()
        desired = self._desired.Eval(context).tolist()
        radius, conductivity = self._parameters.Eval(context).tolist()
        density = (
            float(self._density_input.Eval(context)[0])
            if self._density_input.HasValue(context)
            else self._density
        )
        command = [0.0, 0.0, 0.0, 0.0, 0.0, context.get_time()]
        cost = math.nan
        servicer = self._servicer_pose(context)
        if (
            all(map(math.isfinite, state))
            and all(map(math.isfinite, desired))
            and (servicer is None or np.all(np.isfinite(servicer[0])))
        ):
            acceleration = pd_acceleration_floats(
                state, desired, self._gains, self._planar, self._orientation_mode
            )
            position = state[POSITION]
            velocity = state[VELOCITY]
            if servicer is not None:  # the model's sources sit at their mounts in its frame
                position = reaction.pose_in_frame(*servicer, position)[0].tolist()
                acceleration = reaction.wrench_in_frame(servicer[1], acceleration).tolist()
            drag = None if self._drag is None else drag_wrench(velocity, self._drag).tolist()
            if self._planar and drag is not None:
                drag[2:5] = [0.0, 0.0, 0.0]
            started = time.perf_counter()
            frequency_hz = self._frequency_hz
            if self._motion_induced:
                wx, wy, wz = state[ANGULAR_VELOCITY]
                spin = math.sqrt(wx * wx + wy * wy + wz * wz)
                frequency_hz = self._frequency_hz + spin / (2.0 * math.pi)
            tensor = self._tensor_parameters(context)
            if self._actuation == "superposition":
                self._update_superposition(
                    context,
                    discrete_state,
                    np.array(position),
                    self._rotation(state, servicer),
                    np.array(acceleration),
                    None if drag is None else np.array(drag),
                    radius,
                    conductivity,
                    density,
                    servicer,
                    tensor,
                )
                discrete_state.get_mutable_vector(self._command_index).SetFromVector(command)
                return
            try:
                _check_tensor(tensor)
                if self._policy == "wrench":
                    target = [
                        n * a for n, a in zip(self._nominal_mass_floats, acceleration, strict=True)
                    ]
                    if drag is not None:
                        target = [t - d for t, d in zip(target, drag, strict=True)]
                    mass = None
                else:
                    mass = self._eq19_mass(radius, density) if tensor is None else tensor[1]
                    mass_floats = self._mass_floats if tensor is None else mass.tolist()
                    target = acceleration
                    if drag is not None:
                        target = [
                            a - d / m
                            for a, d, m in zip(acceleration, drag, mass_floats, strict=True)
                        ]
                if tensor is not None:
                    result = self._tensor.one_source(
                        np.array(position),
                        self._rotation(state, servicer),
                        tensor[0],
                        np.array(target),
                        mass,
                    )
                    source, dipole = result.source_index, result.dipole_strength
                    psi, xi, cost = result.psi, result.xi, result.cost
                elif self._known_shape is not None:
                    result = self._known_shape.one_source(
                        np.array(position), self._rotation(state, servicer), np.array(target), mass
                    )
                    source, dipole = result.source_index, result.dipole_strength
                    psi, xi, cost = result.psi, result.xi, result.cost
                else:
                    source, dipole, psi, xi, cost = inverse.solve_command(
                        self._inverse_model,
                        position,
                        target,
                        radius,
                        conductivity,
                        mass,
                        frequency_hz,
                    )
                if servicer is not None:
                    psi, xi = reaction.axis_angles_in_world(servicer[1], psi, xi)
                command[0:5] = (source, dipole, psi, xi, 1.0)
                self._solve_times_ms.append(1e3 * (time.perf_counter() - started))
            except ValueError:
                # e.g. the object inside a source's radius: no safe command exists; hold none.
                command[4] = 0.0
                cost = math.nan
        discrete_state.set_value(self._command_index, np.array(command))
        discrete_state.set_value(self._cost_index, np.array([cost]))

    def _tensor_parameters(self, context):
        """(theta, Eq. 18's mass (6,) with the raft) of ``tensor_parameters``, None without the
        tensor, or (None, None) for a non-finite input or a mass not > 0 (``_check_tensor``)."""
        if self._tensor_input is None:
            return None
        values = self._tensor_input.Eval(context)
        theta_count = self._tensor.wrench_model.parameter_count
        mass = values[layouts.tensor_mass(theta_count)]
        if not (np.all(np.isfinite(values)) and np.all(mass > 0.0)):
            return (None, None)
        return values[layouts.tensor_theta(theta_count)], mass_diagonal(mass) + self._added_mass

    def _eq19_mass(self, radius, density):
        """Eq. 19 (+ the raft) of the last (radius, density), or the known shape's mass; keeps
        ``_mass_floats`` (the drag feed-forward's divisor) in step."""
        if self._known_mass is not None:
            self._mass_floats = self._known_mass.tolist()
            return self._known_mass
        if (radius, density) != self._mass_key:  # Eq. 19 changes only when estimated
            self._mass = sphere_mass_matrix_diagonal(radius, density) + self._added_mass
            self._mass_floats = self._mass.tolist()
            self._mass_key = (radius, density)
        return self._mass

    @staticmethod
    def _rotation(state, servicer=None) -> np.ndarray:
        """world_R_body of the estimated state's quaternion (normalised), or servicer_R_body."""
        quaternion = np.array(state[QUATERNION])
        rotation = rotations.quaternion_to_matrix(quaternion / np.linalg.norm(quaternion))
        return rotation if servicer is None else servicer[1].T @ rotation

    def _servicer_pose(self, context):
        """(p_S, world_R_S) of ``servicer_state``, or None when unconnected; a pose with NaN
        gives a NaN position (the caller's invalid command)."""
        if not self._servicer_input.HasValue(context):
            return None
        servicer = self._servicer_input.Eval(context)
        quaternion = servicer[QUATERNION]
        norm = np.linalg.norm(quaternion)
        if not (np.all(np.isfinite(servicer[: QUATERNION.stop])) and norm > 0.0):
            return np.full(3, np.nan), np.eye(3)
        return servicer[POSITION], rotations.quaternion_to_matrix(quaternion / norm)

    def _superposed_forms(self, position, rotation, radius, conductivity, tensor):
        """H_k (6, 3n, 3n) of the object model at the pose: the one input of every model into the
        shared superposition solve (its weights, limits and power weight)."""
        if tensor is not None:
            return self._tensor.wrench_model.wrench_matrices(position, rotation, tensor[0])
        if self._known_shape is not None:
            return self._known_shape.wrench_model.wrench_matrices(position, rotation)
        model = superposition.make_model(
            self._superposition_model,
            self._source_positions,
            radius,
            conductivity,
            frequency_hz=self._frequency_hz,
        )
        return model.wrench_matrices(position)

    def _update_superposition(
        self,
        context,
        discrete_state,
        position,
        rotation,
        acceleration,
        drag,
        radius,
        conductivity,
        density,
        servicer,
        tensor=None,
    ):
        count = len(self._source_positions)
        phasor_command = np.zeros(layouts.phasor_command_size(count))
        phasor_command[layouts.phasor_command_time(count)] = context.get_time()
        cost = np.nan
        started = time.perf_counter()
        try:
            _check_tensor(tensor)
            if self._policy == "wrench":
                target = self._nominal_mass * acceleration
                if drag is not None:
                    target = target - drag
                mass = None
            else:
                if tensor is not None:
                    mass = tensor[1]
                elif self._known_mass is not None:
                    mass = self._known_mass
                else:
                    mass = sphere_mass_matrix_diagonal(radius, density) + self._added_mass
                target = acceleration if drag is None else acceleration - drag / mass
            result = superposition_inverse.solve_forms(
                self._superposed_forms(position, rotation, radius, conductivity, tensor),
                target,
                self._inverse_model.weights,
                mass_matrix=mass,
                active=self._active,
                limits=self._limits,
                power_weight=self._power_weight,
            )
            phasors = result.phasors
            if servicer is not None:
                phasors = reaction.vectors_in_world(servicer[1], phasors)
            phasor_command[: layouts.PHASOR_WIDTH * count] = layouts.pack_phasors(phasors)
            phasor_command[layouts.phasor_command_valid(count)] = 1.0
            cost = result.cost
            self._solve_times_ms.append(1e3 * (time.perf_counter() - started))
        except ValueError:
            phasor_command[layouts.phasor_command_valid(count)] = 0.0
        discrete_state.get_mutable_vector(self._phasor_index).SetFromVector(phasor_command)
        discrete_state.get_mutable_vector(self._cost_index).SetFromVector([cost])
