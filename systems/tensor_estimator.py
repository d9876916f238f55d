"""TensorEstimator: online identification of the anisotropic response and the mass (§6).

``estimator.model: tensor``.  Inputs ``estimated_state`` (13) and ``command`` (6) or, with
``phasor_sources=True``, ``phasor_command`` (6 n + 2); outputs ``tensor_parameters`` (P + 4,
``layouts.tensor_parameters_size``: theta then mu = (m, I_x, I_y, I_z)), ``information`` (6, the
``AdaptiveEstimator``'s layout: smallest and largest eigenvalue and condition of the recent
relative information, the rest NaN), and, for the diagrams wired for the sphere estimator,
``object_parameters`` (2) and ``object_density`` (1) held at the given constants (the tensor
controller does not read them).

Once per ``period_s`` a periodic discrete update

1. files the pair (t_{k-1}, t_k): the state at t_{k-1}, and the command read at t_k whose time
   stamp is t_{k-1} (a sample-and-hold controller at the same instants shows at t_k the command it
   computed at t_{k-1}, which drove the motion from v[k-1] to v[k]); a pair is usable when both
   states and the command are valid and finite.  Its wrench basis G (``tensor_response``, at the
   pose of t_{k-1}, the command's phasors) and drag enter a ring of the latest
   ``acceleration_horizon`` pairs;
2. when the ring is all usable (and t >= ``start_time_s``), forms the sample of
   ``estimation.tensor_identification`` (the averaged acceleration against the mean basis),
   accumulates it with forgetting and solves the regularised least squares: the exact step.

Everything lives in the Context's discrete state: group 0 x = (theta, mu), group 1 the long
memory (J, h), group 2 the recent information, group 3 the previous sample [valid, time, p (3),
q (4), v (6)], group 4 the ring [usable, v_start (6), drag (6), G (6 P)] per pair, oldest first,
group 5 the ``information`` summary.  With ``enabled=False`` no event is declared and the output is
the prior.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts, rotations
from eddy_drake.common.validation import as_finite_array, as_positive_array
from eddy_drake.estimation import tensor_identification as ti
from eddy_drake.physics.superposition import rotating_phasor
from eddy_drake.physics.tensor_response import TensorResponseModel
from eddy_drake.physics.wrench_model import omega_hat_from_angles
from eddy_drake.systems.adaptive_estimator import INFORMATION_SIZE  # the same information layout

# The previous sample (group 3).
_PREVIOUS_VALID, _PREVIOUS_TIME = 0, 1
_PREVIOUS_POSITION, _PREVIOUS_QUATERNION, _PREVIOUS_VELOCITY = (
    slice(2, 5),
    slice(5, 9),
    slice(9, 15),
)
_PREVIOUS_SIZE = 15


class TensorEstimator(LeafSystem):
    """TensorEstimator.

    Input ports:
        estimated_state (13): [p (3) m, q (4) w x y z, v (3) m/s, omega (3) rad/s], world frame
        command (6): [source index, dipole strength A m^2, psi rad, xi rad (Eq. 8), valid, time s]
        phasor_command (6 n + 2, only with phasor_sources=True): per source [Re M, Im M] A m^2,
            then [valid, time s]; used instead of ``command``
    Output ports:
        tensor_parameters (P + 4): theta (``physics.tensor_response``), then m kg, I_x, I_y, I_z
            kg m^2
        information (6): [smallest, largest eigenvalue, condition of the recent relative
            information, NaN x 3]
        object_parameters (2), object_density (1): the given constants
    """

    def __init__(
        self,
        source_positions,
        spec: ti.TensorSpec,
        *,
        period_s: float,
        enabled: bool = True,
        start_time_s: float = 0.0,
        phasor_sources: bool = False,
        sphere_parameters=(0.02, 5.8e7),
        density: float = 8940.0,
    ):
        """Args:
        source_positions: (n, 3) world positions of the field sources (the command's index).
        spec: the identification (order, prior, mass, drag, weights, memory, horizon).
        period_s: update period; also the dt of the finite differences.
        enabled: False outputs the prior for ever.
        start_time_s: no step before this time (pairs are still filed).
        phasor_sources: identify from ``phasor_command`` (every source at once).
        sphere_parameters, density: the constants of ``object_parameters``, ``object_density``.
        """
        super().__init__()
        self._sources = as_finite_array("source_positions", source_positions).reshape(-1, 3)
        self._spec = spec
        self._model = TensorResponseModel(self._sources, spec.order)
        self._period = float(as_positive_array("period_s", period_s))
        self._tolerance = 1e-3 * self._period
        self._start_time = float(start_time_s)
        self._superposed = bool(phasor_sources)
        self._horizon = spec.acceleration_horizon
        self._weights = ti.row_weights(spec)
        self._recent_forgetting = 1.0 - 1.0 / spec.batch_size
        unknowns = spec.unknown_count
        self._unknowns = unknowns
        theta_count = spec.theta_count
        self._ring_width = 13 + 6 * theta_count

        self._state = self.DeclareVectorInputPort("estimated_state", layouts.STATE_SIZE)
        self._command = self.DeclareVectorInputPort("command", layouts.COMMAND_SIZE)
        count = len(self._sources)
        self._phasor_command = None
        if self._superposed:
            self._phasor_command = self.DeclareVectorInputPort(
                "phasor_command", layouts.phasor_command_size(count)
            )
        self._x_index = self.DeclareDiscreteState(BasicVector(spec.prior))
        self._memory_index = self.DeclareDiscreteState(
            BasicVector(np.zeros(unknowns * unknowns + unknowns))
        )
        self._recent_index = self.DeclareDiscreteState(BasicVector(np.zeros(unknowns * unknowns)))
        self._previous_index = self.DeclareDiscreteState(BasicVector(np.zeros(_PREVIOUS_SIZE)))
        self._ring_index = self.DeclareDiscreteState(
            BasicVector(np.zeros(self._horizon * self._ring_width))
        )
        self._information_index = self.DeclareDiscreteState(
            BasicVector(np.full(INFORMATION_SIZE, np.nan))
        )
        if enabled:
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareStateOutputPort("tensor_parameters", self._x_index)
        self.DeclareStateOutputPort("information", self._information_index)
        sphere = np.asarray(sphere_parameters, dtype=float).reshape(2)
        self.DeclareVectorOutputPort(
            "object_parameters",
            2,
            lambda context, output: output.SetFromVector(sphere),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclareVectorOutputPort(
            "object_density",
            1,
            lambda context, output: output.SetFromVector([float(density)]),
            prerequisites_of_calc={self.nothing_ticket()},
        )

    @property
    def spec(self) -> ti.TensorSpec:
        return self._spec

    def _phasors(self, context) -> tuple[np.ndarray, float, bool]:
        """(stacked phasors (3n,), time stamp, valid) of the command input."""
        count = len(self._sources)
        if self._superposed:
            command = self._phasor_command.Eval(context)
            phasors = layouts.unpack_phasors(command[: layouts.PHASOR_WIDTH * count])
            valid = layouts.is_valid(command[layouts.phasor_command_valid(count)])
            stamp = float(command[layouts.phasor_command_time(count)])
            finite = np.isfinite(phasors.real).all() and np.isfinite(phasors.imag).all()
            return phasors.reshape(-1), stamp, bool(valid and finite)
        command = self._command.Eval(context).tolist()
        index = command[layouts.COMMAND_SOURCE]
        phasors = np.zeros((count, 3), dtype=complex)
        usable = (
            layouts.is_valid(command[layouts.COMMAND_VALID])
            and all(map(math.isfinite, command))
            and index == round(index)
            and 0 <= index < count
        )
        if usable:
            axis = omega_hat_from_angles(command[layouts.COMMAND_PSI], command[layouts.COMMAND_XI])
            phasors[int(index)] = rotating_phasor(command[layouts.COMMAND_DIPOLE], axis)
        return phasors.reshape(-1), float(command[layouts.COMMAND_TIME]), bool(usable)

    def _update(self, context, discrete_state):
        time = context.get_time()
        state = self._state.Eval(context)
        previous = context.get_discrete_state(self._previous_index).get_value()
        ring = (
            context.get_discrete_state(self._ring_index)
            .get_value()
            .reshape(self._horizon, self._ring_width)
        )
        phasors, stamp, command_ok = self._phasors(context)
        state_ok = bool(np.all(np.isfinite(state)))
        pair_ok = (
            state_ok
            and layouts.is_valid(previous[_PREVIOUS_VALID])
            and command_ok
            and abs(stamp - previous[_PREVIOUS_TIME]) <= self._tolerance
        )
        new_ring = np.roll(ring, -1, axis=0)
        entry = np.zeros(self._ring_width)
        if pair_ok:
            quaternion = previous[_PREVIOUS_QUATERNION]
            rotation = rotations.quaternion_to_matrix(quaternion / np.linalg.norm(quaternion))
            basis = self._model.basis(previous[_PREVIOUS_POSITION], rotation, phasors)
            entry[0] = 1.0
            entry[1:7] = previous[_PREVIOUS_VELOCITY]
            entry[7:13] = ti.drag_of(self._spec, previous[_PREVIOUS_VELOCITY])
            entry[13:] = basis.reshape(-1)
        new_ring[-1] = entry
        discrete_state.get_mutable_vector(self._ring_index).SetFromVector(new_ring.reshape(-1))
        current = np.zeros(_PREVIOUS_SIZE)
        current[_PREVIOUS_VALID] = 1.0 if state_ok else 0.0
        current[_PREVIOUS_TIME] = time
        current[_PREVIOUS_POSITION] = state[layouts.POSITION]
        current[_PREVIOUS_QUATERNION] = state[layouts.QUATERNION]
        current[_PREVIOUS_VELOCITY] = state[layouts.VELOCITY]
        discrete_state.get_mutable_vector(self._previous_index).SetFromVector(current)
        if time < self._start_time or not np.all(new_ring[:, 0] > layouts.FLAG_THRESHOLD):
            return
        self._step(context, discrete_state, new_ring, np.asarray(state[layouts.VELOCITY]))

    def _step(self, context, discrete_state, ring, velocity):
        """Accumulate the horizon's sample and solve (module docstring)."""
        unknowns, spec = self._unknowns, self._spec
        acceleration = (velocity - ring[0, 1:7]) / (self._horizon * self._period)
        drag = ring[:, 7:13].mean(axis=0)
        basis = ring[:, 13:].mean(axis=0).reshape(6, spec.theta_count)
        matrix, target = ti.sample_rows(spec, basis, drag, acceleration)
        memory = context.get_discrete_state(self._memory_index).get_value().copy()
        information = memory[: unknowns * unknowns].reshape(unknowns, unknowns)
        vector = memory[unknowns * unknowns :]
        ti.accumulate(information, vector, matrix, target, self._weights, spec.forgetting)
        recent = context.get_discrete_state(self._recent_index).get_value().copy()
        recent_matrix = recent.reshape(unknowns, unknowns)
        ti.accumulate(
            recent_matrix,
            np.zeros(unknowns),
            matrix,
            target,
            self._weights,
            self._recent_forgetting,
        )
        x = context.get_discrete_state(self._x_index).get_value()
        solution = ti.solve(spec, information, vector, x)
        smallest, largest, condition = ti.information_summary(spec, recent_matrix, information)
        summary = np.full(INFORMATION_SIZE, np.nan)
        summary[0:3] = (smallest, largest, condition)
        discrete_state.get_mutable_vector(self._memory_index).SetFromVector(memory)
        discrete_state.get_mutable_vector(self._recent_index).SetFromVector(recent)
        discrete_state.get_mutable_vector(self._x_index).SetFromVector(solution)
        discrete_state.get_mutable_vector(self._information_index).SetFromVector(summary)
