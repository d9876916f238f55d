"""The scenario knob ``controller.actuation``: validation, the superposing world, and a
short closed loop through the simulation diagram with every source at once.

Independent checks: the world's superposed wrench of one rotating source equals the one-source
world (``ObjectWrenchModel.wrench``, a separate code path: the exact sphere's rotating-source
evaluator, or the FEM world fed one source at a time); for several sources the wrench is a
quadratic form (the parallelogram law w(a + b) + w(a - b) = 2 w(a) + 2 w(b), which a sum of
one-source wrenches would violate unless the cross terms vanish); the closed loop is judged by the
error falling to a fraction of the start and every coil within its limit.
"""

import numpy as np
import pytest

from eddy_drake.common import layouts
from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.estimation.buffers import ROW_COMMAND_VALID, ROW_WIDTH
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.objects import single_sphere
from eddy_drake.physics.sources import OmnimagnetLimits, equidistant_layout
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.rig import omnimagnet
from eddy_drake.runs.files import write_outputs
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

LAYOUT = equidistant_layout(4, 0.1)


def test_actuation_knob_rejects_an_unknown_value_naming_the_field():
    with pytest.raises(ScenarioError, match=r"controller\.actuation.*both"):
        load_scenario("regulate_6dof_4_sources", scenario_text="controller: {actuation: both}")


def test_superposition_needs_a_world_whose_fields_superpose():
    text = "controller: {actuation: superposition}\nobject: {truth_model: fea}"
    with pytest.raises(ScenarioError, match=r"controller\.actuation.*truth_model 'fea'"):
        load_scenario("regulate_6dof_4_sources", scenario_text=text)


def test_default_is_one_at_a_time():
    assert load_scenario("square_copper_tank").controller.actuation == "one_at_a_time"


@pytest.mark.parametrize("truth", ["exact", "physics"])
def test_superposed_world_of_one_rotating_source_is_the_one_source_world(truth):
    body = single_sphere("copper", 0.015)
    world = ObjectWrenchModel(body, LAYOUT.positions, truth)
    position = np.array([0.01, -0.02, 0.015])
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    command = np.zeros((4, 5))
    command[2] = [30.0, *axis, 15.0]
    phasors = np.zeros((4, 3), dtype=complex)
    phasors[2] = sp.rotating_phasor(30.0, axis)
    expected = world.wrench(position, np.eye(3), command.reshape(-1))
    got = world.phasor_wrench(position, np.eye(3), phasors, 15.0)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_superposed_world_is_a_quadratic_form_with_cross_terms():
    body = single_sphere("copper", 0.02)
    world = ObjectWrenchModel(body, LAYOUT.positions, "exact")
    rng = np.random.default_rng(3)
    a, b = (rng.normal(size=(4, 3)) + 1j * rng.normal(size=(4, 3)) for _ in range(2))
    p = np.array([0.005, 0.01, -0.01])

    def w(m):
        return world.phasor_wrench(p, np.eye(3), 10.0 * m, 15.0)

    scale = np.abs(w(a)).max()
    np.testing.assert_allclose(w(a + b) + w(a - b), 2 * w(a) + 2 * w(b), atol=1e-9 * scale)
    # ... and not a sum of one-source wrenches (the cross terms are there).
    singles = sum(w(np.where(np.arange(4)[:, None] == i, a, 0.0)) for i in range(4))
    assert np.abs(w(a) - singles).max() > 0.05 * scale


def test_the_table_worlds_refuse_phasors():
    body = single_sphere("copper", 0.02)
    world = ObjectWrenchModel(body, LAYOUT.positions, "experiment")
    with pytest.raises(ValueError, match="truth_model"):
        world.phasor_wrench(np.zeros(3), np.eye(3), np.ones((4, 3)), 15.0)


REGULATION = """
controller:
  actuation: superposition
  period_s: 0.1
  position_stiffness: 1.0
  position_damping: 2.0
  orientation_stiffness: 1.0
  orientation_damping: 2.0
estimator: {enabled: true, start_time_s: 100.0, initial_radius: 0.02, initial_conductivity: 5.8e7}
sensing:
  sensor: !NoisyPose {position_noise_m: 1.0e-5, orientation_noise_rad: 1.0e-4, dropout_probability: 0.0}
  rate_hz: 20.0
  tracker_window_s: 1.0
trajectory: !Regulate
  initial_position: [0.012, -0.008, 0.006]
  initial_rotation_vector: [0.0, 0.0, 0.0]
  duration_s: 1.0
simulation: {duration_s: 10.0, wrench_update_period_s: 0.05, log_period_s: 0.1}
"""


@pytest.mark.slow
def test_closed_loop_regulation_with_every_source_at_once_converges_within_limits(tmp_path):
    scenario = load_scenario("regulate_6dof_4_sources", scenario_text=REGULATION)
    run = run_simulation(scenario)
    assert run.completed
    summary = write_outputs(scenario, run, tmp_path)  # the phasor command counts as the command
    assert summary["completed"] and summary["actuation"] == "superposition"
    assert summary["source_use_fraction"] == [1.0] * 4
    logs = {name: log.FindLog(run.context).data().T for name, log in run.sim.loggers.items()}
    positions = logs["true_state"][:, 0:3]
    assert np.all(np.isfinite(logs["true_state"]))
    start = np.linalg.norm(positions[0])
    assert np.linalg.norm(positions[-1]) < 0.2 * start
    count = 4
    # The one-source command is never valid; the phasor command is, and the world got its phasors.
    assert np.all(logs["command"][:, 4] == 0.0)
    valid = logs["phasor_command"][:, layouts.phasor_command_valid(count)]
    assert valid[5:].min() == 1.0
    applied = np.array([layouts.unpack_phasors(row) for row in logs["dipole_phasors"]])
    assert np.abs(applied).max() > 1.0
    # Within every limit over the cycle: the dipole peak and the coil amplitudes.
    limits = scenario_build.omnimagnet_limits(scenario)
    peaks = np.sqrt(
        0.5 * (np.sum(np.abs(applied) ** 2, axis=2) + np.abs(np.sum(applied * applied, axis=2)))
    )
    assert peaks.max() <= limits.max_dipole * (1 + 1e-9)
    layout = scenario_build.source_layout(scenario)
    amplitude = omnimagnet.coil_amplitude_limit(OmnimagnetLimits(), limits.frequency_hz)
    for row in applied:
        currents = np.einsum("sji,sj->si", layout.orientations, row) / limits.dipole_per_current
        assert np.abs(currents).max() <= amplitude * (1 + 1e-9)
    # The estimator records the superposed commands it will identify from (no step before 100 s).
    estimator = run.sim.stack.estimator
    rows = estimator.sample_buffer(estimator.GetMyContextFromRoot(run.context))
    recorded = rows[:-1]
    assert recorded[:, ROW_COMMAND_VALID].min() == 1.0
    assert np.abs(recorded[:, ROW_WIDTH:]).max() > 1.0
