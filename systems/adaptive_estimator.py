"""AdaptiveEstimator: online identification of the sphere parameters (Eq. 23, §5.4-5.5).

Inputs ``estimated_state`` (13) and ``command`` (6: source index, m, psi, xi, valid, time; see
``eddy_drake.common.layouts``); outputs ``object_parameters`` (2: radius, conductivity), ``object_density``
(1: the estimate when ``spec.density_bounds`` makes gamma a third parameter (§6), else the spec's
fixed density) and ``information`` (6, ``INFORMATION_*``: the excitation of the latest mini-batch,
``information.information`` at the new parameters; NaN before the first usable batch).  Once per
``period_s`` a periodic discrete update

1. records the current sample: the state at t_k, and the command read at t_k filed under the row
   whose interval it acted over (``buffers.record_sample``: a sample-and-hold controller
   updated at the same instants shows at t_k the command it computed at t_{k-1}, which drove the
   motion from v[k-1] to v[k]; its time stamp says so);
2. takes one ``online.online_step`` (projected gradient or momentum, backtracking, optional
   prior of Eq. 25) on the usable pairs of the latest ``batch_size`` intervals.

Everything lives in the Context's discrete state: group 0 the parameters (r, sigma[, gamma]), group 1
the optimiser (momentum, sample count, last sample time, last mini-batch loss, accepted steps),
group 2 the sample buffer (``batch_size + 1`` rows of ``buffers.ROW_WIDTH``), group 3 the
information summary.  With ``enabled=False``
no event is declared and the output is the initial parameters (the fixed-parameter baselines).
Samples with an invalid command (valid = 0, unknown source, NaN) or a state with NaN are kept out
of the losses.

``phasor_sources=True`` (superposition, §6): an extra input ``phasor_command`` (6 n + 2,
layouts.py) is the command instead of ``command``; every source's phasor is recorded with the
sample and the losses use the dipole-order model of the superposed field
(``losses.phasor_magnitudes``), the model the superposition controller inverts.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts
from eddy_drake.common.layouts import (
    COMMAND_DIPOLE,
    COMMAND_PSI,
    COMMAND_SIZE,
    COMMAND_SOURCE,
    COMMAND_TIME,
    COMMAND_VALID,
    COMMAND_XI,
    POSITION,
    STATE_SIZE,
    VELOCITY,
)
from eddy_drake.common.validation import as_finite_array, as_positive_array
from eddy_drake.estimation.buffers import (
    ROW_WIDTH,
    BufferBatch,
    data_from_buffer,
    empty_sample_buffer,
    record_sample,
)
from eddy_drake.estimation.data import ModelSpec
from eddy_drake.estimation.information import information_summary_into
from eddy_drake.estimation.losses import prepare_batch
from eddy_drake.estimation.online import OnlineOptions, online_step
from eddy_drake.physics.wrench_model import omega_hat_from_angles

# Layout of the optimiser's discrete state (group 1).
MOMENTUM = slice(0, 3)  # scaled units (r, sigma * 1e-9[, gamma * 1e-5]); the first n are used
SAMPLE_COUNT = 3
LAST_SAMPLE_TIME = 4
LAST_LOSS = 5  # the mini-batch objective after the last step (NaN before any data)
ACCEPTED_STEPS = 6
OPTIMIZER_SIZE = 7

# Layout of the ``information`` output (information.Information of the latest mini-batch).
INFORMATION_SMALLEST = 0  # smallest eigenvalue of the relative (d ln lambda) information
INFORMATION_LARGEST = 1
INFORMATION_CONDITION = 2
INFORMATION_RELATIVE_STD = slice(3, 6)  # r, sigma, gamma (NaN when gamma is fixed)
INFORMATION_SIZE = 6


def information_vector(info) -> np.ndarray:
    """The ``information`` port's 6 numbers of an ``information.Information``."""
    vector = np.full(INFORMATION_SIZE, np.nan)
    vector[INFORMATION_SMALLEST] = info.smallest
    vector[INFORMATION_LARGEST] = info.eigenvalues[-1]
    vector[INFORMATION_CONDITION] = info.condition
    vector[3 : 3 + len(info.relative_std)] = info.relative_std
    return vector


class AdaptiveEstimator(LeafSystem):
    """AdaptiveEstimator.

    Input ports:
        estimated_state (13): [p (3) m, q (4) w x y z, v (3) m/s, omega (3) rad/s], world frame
        command (6): [source index, dipole strength A m^2, psi rad, xi rad (Eq. 8), valid, time s]
        phasor_command (6 n + 2, only with phasor_sources=True): per source [Re M (3), Im M (3)]
            A m^2, then [valid, time s]; used instead of ``command``
    Output ports:
        object_parameters (2): [radius m, conductivity S/m]
        object_density (1): kg/m^3 (estimated or fixed)
        information (6): [smallest and largest eigenvalue, condition number of the relative
            information, relative standard errors of r, sigma, gamma]
    """

    def __init__(
        self,
        source_positions,
        spec: ModelSpec,
        options: OnlineOptions,
        initial_parameters,
        *,
        period_s: float,
        batch_size: int = 25,
        enabled: bool = True,
        frequency_hz: float | None = None,
        start_time_s: float = 0.0,
        phasor_sources: bool = False,
    ):
        """Args:
        source_positions: (n, 3) world positions of the field sources (the command's index).
        spec: the identification model (density, raft, drag, Q, loss, prior, bounds).
        options: the online step (method, momentum, line search, prior on/off).
        initial_parameters: (r, sigma) to start from, inside ``spec``'s bounds (with gamma
            estimated, (r, sigma, gamma); a pair starts gamma at ``spec.density``).
        period_s: update period; also the dt of the finite differences (Eqs. 20-21).
        batch_size: mini-batch of the latest intervals (the paper's 25).
        enabled: False outputs ``initial_parameters`` for ever.
        frequency_hz: the dipoles' rotation frequency, if it differs from ``spec.frequency_hz``.
        start_time_s: no parameter step before this time (samples are still recorded).
        phasor_sources: identify from ``phasor_command`` (every source at once; module docstring).
        """
        super().__init__()
        self._sources = as_finite_array("source_positions", source_positions).reshape(-1, 3)
        self._spec = spec if frequency_hz is None else spec.with_frequency(frequency_hz)
        self._options = options
        self._period = float(as_positive_array("period_s", period_s))
        if int(batch_size) < 1:
            raise ValueError(f"batch_size: must be >= 1 (got {batch_size})")
        # The latest batch_size samples, each spanning acceleration_horizon intervals.
        self._start_time = float(start_time_s)
        self._rows = int(batch_size) + spec.acceleration_horizon
        # Command stamps and sample times come from the same periodic clock; allow rounding only.
        self._tolerance = 1e-3 * self._period
        initial = as_positive_array("initial_parameters", initial_parameters).reshape(-1)
        count = spec.parameter_count
        if initial.size == 2 and count == 3:
            initial = spec.full_parameters(initial)
        if initial.size != count:
            raise ValueError(f"initial_parameters: expected {count} values (got {tuple(initial)})")
        if not np.allclose(spec.clip(initial), initial, rtol=1e-12, atol=0.0):
            density = f", gamma in {spec.density_bounds}" if count == 3 else ""
            raise ValueError(
                f"initial_parameters: (r, sigma) must lie within r in {spec.radius_bounds}, "
                f"sigma in {spec.conductivity_bounds}{density} (got {tuple(initial)})"
            )
        self._count = count

        self._state = self.DeclareVectorInputPort("estimated_state", STATE_SIZE)
        self._command = self.DeclareVectorInputPort("command", COMMAND_SIZE)
        self._parameters_index = self.DeclareDiscreteState(BasicVector(initial))
        optimizer = np.zeros(OPTIMIZER_SIZE)
        optimizer[LAST_LOSS] = np.nan
        self._optimizer_index = self.DeclareDiscreteState(BasicVector(optimizer))
        self._superposed = bool(phasor_sources)
        count = len(self._sources) if self._superposed else 0
        self._row_width = ROW_WIDTH + 6 * count
        self._buffer_index = self.DeclareDiscreteState(
            BasicVector(empty_sample_buffer(self._rows, source_count=count).reshape(-1))
        )
        # One-source commands: the batch in one compiled pass into arrays allocated once.
        self._buffer_batch = None if self._superposed else BufferBatch(self._rows, self._spec)
        self._information_vector = np.full(INFORMATION_SIZE, np.nan)
        self._information_index = self.DeclareDiscreteState(
            BasicVector(np.full(INFORMATION_SIZE, np.nan))
        )
        self._phasor_command = None
        if self._superposed:
            self._phasor_command = self.DeclareVectorInputPort(
                "phasor_command", layouts.phasor_command_size(count)
            )
        if enabled:
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "object_parameters",
            2,
            lambda context, output: output.SetFromVector(self._parameters(context)[:2]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclareVectorOutputPort(
            "object_density",
            1,
            lambda context, output: output.SetFromVector(
                [self._spec.full_parameters(self._parameters(context))[2]]
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclareStateOutputPort("information", self._information_index)

    def _parameters(self, context) -> np.ndarray:
        return context.get_discrete_state(self._parameters_index).get_value()

    @property
    def spec(self) -> ModelSpec:
        return self._spec

    def optimizer_state(self, context) -> np.ndarray:
        """The optimiser's discrete state (see the module constants) for logging and tests."""
        return context.get_discrete_state(self._optimizer_index).get_value().copy()

    def sample_buffer(self, context) -> np.ndarray:
        """The buffered samples, (batch_size + 1, ROW_WIDTH), oldest first."""
        values = context.get_discrete_state(self._buffer_index).get_value()
        return values.reshape(self._rows, self._row_width).copy()

    def _command_geometry(self, command):
        """(source position, omega_hat, m, usable) of a command row (Eq. 8 for the axis)."""
        index = command[COMMAND_SOURCE]
        usable = (
            layouts.is_valid(command[COMMAND_VALID])
            and math.isfinite(index)
            and index == round(index)
            and 0 <= index < len(self._sources)
        )
        if not usable:
            return np.zeros(3), np.zeros(3), 0.0, False
        axis = omega_hat_from_angles(command[COMMAND_PSI], command[COMMAND_XI])
        return self._sources[int(index)], axis, float(command[COMMAND_DIPOLE]), True

    def _update(self, context, discrete_state):
        time = context.get_time()
        state = self._state.Eval(context)
        command = self._command.Eval(context).tolist()  # plain floats: cheaper scalar tests
        parameters = context.get_discrete_state(self._parameters_index).get_value()
        optimizer = context.get_discrete_state(self._optimizer_index).get_value().tolist()
        buffer = context.get_discrete_state(self._buffer_index).get_value()
        source_position, axis, dipole, command_ok = self._command_geometry(command)
        command_time = command[COMMAND_TIME]
        phasors = None
        if self._superposed:
            count = len(self._sources)
            phasor_command = self._phasor_command.Eval(context)
            phasors = layouts.unpack_phasors(phasor_command[: layouts.PHASOR_WIDTH * count])
            command_ok = bool(layouts.is_valid(phasor_command[layouts.phasor_command_valid(count)]))
            command_time = phasor_command[layouts.phasor_command_time(count)]
            source_position, axis, dipole = np.zeros(3), np.zeros(3), 0.0
        # The new buffer straight into the update's output (Drake's copy of the state).
        new_buffer = discrete_state.get_mutable_value(self._buffer_index).reshape(
            self._rows, self._row_width
        )
        record_sample(
            buffer.reshape(self._rows, self._row_width),
            time=time,
            previous_time=optimizer[LAST_SAMPLE_TIME] if optimizer[SAMPLE_COUNT] > 0 else math.nan,
            position=state[POSITION],
            velocity=state[VELOCITY],
            command_source_position=source_position,
            command_omega_hat=axis,
            command_dipole=dipole,
            command_valid=command_ok,
            command_time=command_time,
            tolerance=self._tolerance,
            command_phasors=phasors,
            out=new_buffer,
        )
        optimizer[SAMPLE_COUNT] = min(optimizer[SAMPLE_COUNT] + 1.0, float(self._rows))
        optimizer[LAST_SAMPLE_TIME] = time
        if time < self._start_time:
            # Warm-up: collect samples but take no step until the tracker's window has filled.
            discrete_state.get_mutable_vector(self._optimizer_index).SetFromVector(optimizer)
            return
        if self._buffer_batch is not None:
            prepared = self._buffer_batch.prepare(new_buffer, self._period)
        else:
            batch = data_from_buffer(new_buffer, self._period, self._sources)
            prepared = prepare_batch(batch, self._spec)
        momentum_slice = slice(MOMENTUM.start, MOMENTUM.start + self._count)
        new_parameters, momentum, info = online_step(
            parameters, optimizer[momentum_slice], prepared, self._spec, self._options
        )
        optimizer[momentum_slice] = momentum.tolist()
        if info.pairs:
            optimizer[LAST_LOSS] = info.loss_after
            optimizer[ACCEPTED_STEPS] += info.step_scale > 0.0
            information = self._information_vector  # NaN after the n relative errors
            information_summary_into(new_parameters, info.data_hessian, information)
            discrete_state.get_mutable_vector(self._information_index).SetFromVector(information)
        discrete_state.get_mutable_vector(self._parameters_index).SetFromVector(new_parameters)
        discrete_state.get_mutable_vector(self._optimizer_index).SetFromVector(optimizer)
