"""The control stack shared, unchanged, by the simulation and the hardware diagrams.

ReferenceTrajectorySource -> WrenchInverseController <- PoseTracker <- (measured_pose in)
                                   |  ^                      |
                                   v  |                      v
                           OmnimagnetDriver      AdaptiveEstimator (object_parameters)
                                   |
                   (dipole_commands, coil_currents out)

``add_control_stack(builder, scenario)`` adds and wires these systems and returns the two ends the
caller connects: the tracker's ``measured_pose`` input and the driver's outputs.
``connect_control_stack(builder, station, stack)`` connects them to the ports of a station
(``eddy_drake.diagrams.station.MakeEddyStation``), and to nothing else: nothing here knows whether the station
simulates the world or talks to the rig.  ``stack_log_ports(stack)`` names the stack's signals that
both diagrams log, and ``add_loggers`` adds the loggers of such a list.

``controller.actuation: superposition`` (§6): the controller solves over every source's phasor and
writes ``phasor_command``, which a ``PhasorOmnimagnetDriver`` turns into limited ``dipole_phasors``
(to the station's port of that name) and the coil currents; the estimator identifies from the same
phasors.  The one-source driver stays wired to the controller's ``command``, which is then always
invalid, so the station's ``dipole_commands`` carry zero field.

``controller.object_model: response``: the controller models the known shape's FEM response
(``scenario.build.controller_response``: ``controller.object_shape`` or the scenario's object) and
that shape's mass (``scenario.build.known_mass_diagonal``); the estimator stays wired but is off
(the scenario checks refuse it on), so its ``object_parameters`` hold their initial values unused.

``estimator.model: tensor`` (§6): a ``TensorEstimator`` (``scenario.build.tensor_spec``) takes the
adaptive estimator's place and ports; with ``controller.object_model: tensor`` its
``tensor_parameters`` (the identified response and mass) feed the controller's input of that name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from eddy_drake.control.trajectories import TimeScalingOptions
from eddy_drake.estimation.data import ModelSpec
from eddy_drake.estimation.online import OnlineOptions
from eddy_drake.physics.dynamics import PAPER_DRAG
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.schema import Scenario
from eddy_drake.systems.adaptive_estimator import AdaptiveEstimator
from eddy_drake.systems.excitation_dither import ExcitationDither
from eddy_drake.systems.omnimagnet_driver import OmnimagnetDriver
from eddy_drake.systems.phasor_omnimagnet_driver import PhasorOmnimagnetDriver
from eddy_drake.systems.pose_tracker import PoseTracker
from eddy_drake.systems.reference_trajectory import (
    ReferenceTrajectorySource,
    TimeScaledReferenceSource,
)
from eddy_drake.systems.tensor_estimator import TensorEstimator
from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

# The ingest runs at the sensor's instants (so the integrator is interrupted once, not twice, per
# sample) and so takes in the previous sample; the fit also appends the newest one, so no sample is
# lost and the fit is not delayed.
TRACKER_INGEST_DELAY_S = 0.0
TRACKER_FIT_LEAD_S = 2e-3  # before the control tick, so the controller reads a fresh estimate


@dataclass
class ControlStack:
    reference: ReferenceTrajectorySource | TimeScaledReferenceSource
    tracker: PoseTracker
    controller: WrenchInverseController
    estimator: AdaptiveEstimator | TensorEstimator
    driver: OmnimagnetDriver
    measured_pose_input: InputPort
    dipole_commands_output: OutputPort
    coil_currents_output: OutputPort
    #: The reference the controller follows: ``reference``'s, or the dither's when
    #: ``estimator.excitation`` is on (§6).
    desired_state_output: OutputPort | None = None
    dither: ExcitationDither | None = None
    phasor_driver: PhasorOmnimagnetDriver | None = None
    dipole_phasors_output: OutputPort | None = None


def _add_driver(builder: DiagramBuilder, name: str, driver_class, layout, scenario: Scenario):
    """One Omnimagnet driver (either kind) within the scenario's limits and watchdog."""
    return builder.AddNamedSystem(
        name,
        driver_class(
            layout,
            scenario_build.omnimagnet_limits(scenario),
            watchdog_timeout_s=scenario.sources.watchdog_timeout_s,
        ),
    )


def add_control_stack(builder: DiagramBuilder, scenario: Scenario) -> ControlStack:
    """Adds the reference, tracker, controller, estimator and driver, wired; see the module doc."""
    planar = scenario_build.is_planar(scenario)
    layout = scenario_build.source_layout(scenario)
    ctl = scenario.controller
    superposed = ctl.actuation == "superposition"
    est = scenario.estimator
    src = scenario.sources
    known_active = (
        scenario_build.active_sources(scenario) if src.controller_knows_failures else None
    )
    added_mass = scenario_build.added_mass_for_controller(scenario)
    tank_drag = PAPER_DRAG if (planar and scenario.tank.drag) else None

    scaling = ctl.time_scaling
    reference = _add_reference(builder, scenario)
    tracker = _add_tracker(builder, scenario, planar)
    controller = _add_controller(builder, scenario, layout, added_mass, tank_drag, known_active)
    estimator = _add_estimator(builder, scenario, layout, added_mass, tank_drag)
    driver = _add_driver(builder, "omnimagnet_driver", OmnimagnetDriver, layout, scenario)
    builder.Connect(
        tracker.GetOutputPort("estimated_state"), controller.GetInputPort("estimated_state")
    )
    desired_state = reference.GetOutputPort("desired_state")
    dither = None
    excitation = est.excitation
    if excitation.enabled:
        dither = _add_dither(builder, scenario, planar)
        builder.Connect(desired_state, dither.GetInputPort("desired_state"))
        builder.Connect(estimator.GetOutputPort("information"), dither.GetInputPort("information"))
        desired_state = dither.GetOutputPort("desired_state")
    builder.Connect(desired_state, controller.GetInputPort("desired_state"))
    builder.Connect(
        estimator.GetOutputPort("object_density"), controller.GetInputPort("object_density")
    )
    builder.Connect(
        estimator.GetOutputPort("object_parameters"), controller.GetInputPort("object_parameters")
    )
    builder.Connect(
        tracker.GetOutputPort("estimated_state"), estimator.GetInputPort("estimated_state")
    )
    builder.Connect(controller.GetOutputPort("command"), estimator.GetInputPort("command"))
    builder.Connect(controller.GetOutputPort("command"), driver.GetInputPort("command"))
    if ctl.object_model == "tensor":
        builder.Connect(
            estimator.GetOutputPort("tensor_parameters"),
            controller.GetInputPort("tensor_parameters"),
        )
    if scaling.enabled:
        builder.Connect(controller.GetOutputPort("command"), reference.GetInputPort("command"))
    phasor_driver = None
    currents = driver.GetOutputPort("coil_currents")
    if superposed:
        phasor_driver = _add_driver(
            builder, "phasor_omnimagnet_driver", PhasorOmnimagnetDriver, layout, scenario
        )
        builder.Connect(
            controller.GetOutputPort("phasor_command"), phasor_driver.GetInputPort("phasor_command")
        )
        builder.Connect(
            controller.GetOutputPort("phasor_command"), estimator.GetInputPort("phasor_command")
        )
        currents = phasor_driver.GetOutputPort("coil_currents")
    return ControlStack(
        reference=reference,
        tracker=tracker,
        controller=controller,
        estimator=estimator,
        driver=driver,
        measured_pose_input=tracker.GetInputPort("measured_pose"),
        dipole_commands_output=driver.GetOutputPort("dipole_commands"),
        coil_currents_output=currents,
        desired_state_output=desired_state,
        dither=dither,
        phasor_driver=phasor_driver,
        dipole_phasors_output=(
            None if phasor_driver is None else phasor_driver.GetOutputPort("dipole_phasors")
        ),
    )


def _add_reference(builder: DiagramBuilder, scenario: Scenario):
    """The reference: the task's trajectory, on a clock that slows while the command saturates
    when ``controller.time_scaling`` is on (§6)."""
    ctl, src = scenario.controller, scenario.sources
    trajectory = scenario_build.reference_trajectory(scenario)
    scaling = ctl.time_scaling
    if scaling.enabled:
        reference = builder.AddNamedSystem(
            "reference_trajectory",
            TimeScaledReferenceSource(
                trajectory,
                TimeScalingOptions(scaling.min_rate, scaling.slow_down_s, scaling.speed_up_s),
                period_s=ctl.period_s,
                max_dipole=src.max_dipole,
            ),
        )
    else:
        reference = builder.AddNamedSystem(
            "reference_trajectory", ReferenceTrajectorySource(trajectory)
        )
    return reference


def _add_tracker(builder: DiagramBuilder, scenario: Scenario, planar: bool) -> PoseTracker:
    """The pose tracker on the sensor's samples (smoothing splines, ``sensing``)."""
    ctl, sensing = scenario.controller, scenario.sensing
    # Timing within one control period T: the sensor samples every 1/rate (offset 0); the tracker
    # ingests samples at the same instants and fits just before the control tick, so the
    # controller at k T acts on an estimate from k T - 2 ms; the world's wrench is resampled 1 ms
    # after the tick (diagrams/station.py).
    position_noise, orientation_noise = sensing.sensor.tracker_noise()
    tracker = builder.AddNamedSystem(
        "pose_tracker",
        PoseTracker(
            period_s=ctl.period_s,
            window=int(np.ceil(sensing.tracker_window_s * sensing.rate_hz)) + 4,
            planar=planar,
            position_noise_m=position_noise,
            orientation_noise_rad=orientation_noise,
            initial_pose=scenario_build.initial_pose(scenario),
            window_duration_s=sensing.tracker_window_s,
            method=sensing.tracker_method,
            ingest_period_s=1.0 / sensing.rate_hz,
            ingest_offset_s=TRACKER_INGEST_DELAY_S,
            fit_offset_s=ctl.period_s - TRACKER_FIT_LEAD_S,
            stale_timeout_s=sensing.stale_timeout_s,
            warm_start=sensing.tracker_warm_start,
        ),
    )
    return tracker


def _add_controller(
    builder: DiagramBuilder, scenario: Scenario, layout, added_mass, tank_drag, known_active
) -> WrenchInverseController:
    """The inverse controller (Eq. 17 or 18, one source at a time or superposed)."""
    planar = scenario_build.is_planar(scenario)
    ctl, est, src = scenario.controller, scenario.estimator, scenario.sources
    controller = builder.AddNamedSystem(
        "wrench_inverse_controller",
        WrenchInverseController(
            layout.positions,
            policy=ctl.policy,
            model=ctl.model,
            gains=scenario_build.pd_gains(scenario),
            weights=scenario_build.controller_weights(scenario),
            period_s=ctl.period_s,
            max_dipole=src.max_dipole,
            frequency_hz=src.frequency_hz,
            coefficients=ctl.coefficients,
            density=est.density,
            added_mass_diagonal=added_mass,
            nominal_mass_diagonal=scenario_build.nominal_mass_diagonal(scenario),
            active=known_active,
            planar=planar,
            drag=tank_drag if ctl.compensate_drag else None,
            orientation_mode=ctl.orientation_mode,
            motion_induced=ctl.motion_induced,
            actuation=ctl.actuation,
            superposition_model=ctl.superposition_model,
            power_weight=ctl.power_weight,
            **controller_object_model(scenario),
        ),
    )
    return controller


def controller_object_model(scenario: Scenario) -> dict:
    """The controller's object-model arguments (``WrenchInverseController``, also the
    ``ReactionPredictor``'s): the known shape's (``controller.object_model: response``), the
    tensor's order (``tensor``), or none (the sphere)."""
    if scenario.controller.object_model == "tensor":
        return {"object_model": "tensor", "tensor_order": scenario.estimator.tensor_order}
    if scenario.controller.object_model != "response":
        return {}
    return {
        "object_model": "response",
        "object_response": scenario_build.controller_response(scenario),
        "known_mass_diagonal": scenario_build.known_mass_diagonal(scenario),
    }


def _add_estimator(
    builder: DiagramBuilder, scenario: Scenario, layout, added_mass, tank_drag
) -> AdaptiveEstimator | TensorEstimator:
    """The adaptive estimator (Eq. 23 on Eq. 20 or 21, prior Eq. 25) with the controller's model,
    or the tensor estimator (``estimator.model: tensor``)."""
    ctl, est, src = scenario.controller, scenario.estimator, scenario.sources
    superposed = ctl.actuation == "superposition"
    if est.model == "tensor":
        return builder.AddNamedSystem(
            "tensor_estimator",
            TensorEstimator(
                layout.positions,
                scenario_build.tensor_spec(scenario, tank_drag),
                period_s=ctl.period_s,
                enabled=est.enabled,
                start_time_s=est.start_time_s,
                phasor_sources=superposed,
                sphere_parameters=(est.initial_radius, est.initial_conductivity),
                density=est.density,
            ),
        )
    initial, prior_center, prior_weight = scenario_build.estimator_start(scenario)
    spec = ModelSpec(
        density=est.density,
        frequency_hz=src.frequency_hz,
        # "exact" has no identification model (scenario_checks: the estimator is then off)
        coefficients="experiment" if ctl.coefficients == "exact" else ctl.coefficients,
        added_mass_diagonal=added_mass,
        drag=tank_drag,
        weights=scenario_build.identification_weights(scenario),
        prior_center=prior_center,
        prior_weight=prior_weight,
        acceleration_horizon=est.acceleration_horizon,
        density_bounds=tuple(est.density_bounds) if est.estimate_density else None,
    )
    options = OnlineOptions(
        method=est.method,
        momentum=est.momentum,
        initial_step=est.initial_step,
        use_prior=est.use_prior,
    )
    estimator = builder.AddNamedSystem(
        "adaptive_estimator",
        AdaptiveEstimator(
            layout.positions,
            spec,
            options,
            initial_parameters=initial,
            period_s=ctl.period_s,
            batch_size=est.batch_size,
            enabled=est.enabled,
            start_time_s=est.start_time_s,
            phasor_sources=superposed,
            frequency_hz=src.frequency_hz,
        ),
    )
    return estimator


def _add_dither(builder: DiagramBuilder, scenario: Scenario, planar: bool) -> ExcitationDither:
    """The persistent-excitation dither on the reference (§6, ``estimator.excitation``)."""
    ctl, excitation = scenario.controller, scenario.estimator.excitation
    return builder.AddNamedSystem(
        "excitation_dither",
        ExcitationDither(
            period_s=ctl.period_s,
            threshold=excitation.threshold,
            recover_factor=excitation.recover_factor,
            amplitude_m=excitation.amplitude_m,
            angle_rad=excitation.angle_rad,
            dither_period_s=excitation.period_s,
            planar=planar,
        ),
    )


def connect_control_stack(builder: DiagramBuilder, station: Diagram, stack: ControlStack) -> None:
    """Connects ``stack`` to the station's ports: measured pose in, dipole commands and coil
    currents out.  The station's other ports stay free for the caller (loggers, visualisers)."""
    builder.Connect(station.GetOutputPort("measured_pose"), stack.measured_pose_input)
    builder.Connect(stack.dipole_commands_output, station.GetInputPort("dipole_commands"))
    builder.Connect(stack.coil_currents_output, station.GetInputPort("coil_currents"))
    if stack.dipole_phasors_output is not None:
        if not station.HasInputPort("dipole_phasors"):
            raise ValueError(
                "controller.actuation: the control stack drives phasors (superposition) but the "
                "station has no dipole_phasors port (build both from the same scenario)"
            )
        builder.Connect(stack.dipole_phasors_output, station.GetInputPort("dipole_phasors"))


def stack_log_ports(stack: ControlStack) -> list[tuple[str, OutputPort]]:
    """The stack's signals the simulation and the hardware diagrams both log, in their logs' order
    (the estimate, the reference the controller follows, the estimator's outputs, the command)."""
    return [
        ("estimated_state", stack.tracker.GetOutputPort("estimated_state")),
        ("desired_state", stack.desired_state_output),
        ("reference_time", stack.reference.GetOutputPort("reference_time")),
        ("object_density", stack.estimator.GetOutputPort("object_density")),
        ("information", stack.estimator.GetOutputPort("information")),
        ("command", stack.controller.GetOutputPort("command")),
    ]


def add_loggers(
    builder: DiagramBuilder, ports: list[tuple[str, OutputPort]], period_s: float
) -> dict[str, VectorLogSink]:
    """A ``LogVectorOutput`` named ``log_<name>`` for each (name, port), sampled every
    ``period_s``; returns them by name, in the order given."""
    loggers = {}
    for name, port in ports:
        loggers[name] = LogVectorOutput(port, builder, period_s)
        loggers[name].set_name(f"log_{name}")
    return loggers
