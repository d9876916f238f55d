"""The controller's model in the servicer's frame: a turned, offset servicer sees the same debris.

The field is rotation-invariant (``eddy_drake.physics.reaction``, identity 1.), so a whole mission
turned by a rotation R and moved by an offset o (the servicer's initial pose, the debris's pose and
spin) must give the same motion turned and moved: p'(t) = o + R p(t) for
both bodies, when the controller solves in the servicer's frame (the regulated setpoint is a
world point, so the position PD keeps only its damping here: v* = 0 is the same in every frame).  Independent of the code: the
expected run is the unturned one, mapped by hand.  A fixed-step integrator and a noise-free sensor
keep the two runs the same up to round-off.
"""

import numpy as np

from eddy_drake.common import layouts, rotations
from eddy_drake.control.feedback import PdGains
from eddy_drake.diagrams.simulation import run_simulation
from eddy_drake.physics import superposition, wrench_model
from eddy_drake.physics.sources import equidistant_layout
from eddy_drake.runs.summary import collect_logs
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

DEBRIS_START = np.array([0.004, -0.003, 0.002])  # m, off the sources' centre
SPIN = np.array([0.08, -0.06, 0.09])  # rad/s, world frame
TURN = np.array([1.0, 1.0, -1.0]) / np.sqrt(3.0) * (np.pi / 2.0)  # 90 deg about an oblique axis
OFFSET = np.array([0.3, -0.2, 0.5])  # m


def _mission(servicer_position, servicer_turn, debris_position, debris_turn, spin) -> str:
    def row(values):
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    return f"""
sensing:
  sensor: !NoisyPose
    position_noise_m: 0.0
    orientation_noise_rad: 0.0
    dropout_probability: 0.0
controller:
  position_stiffness: 0.0  # the task's setpoint is a world point: only damping, frame-free
servicer:
  mass: 12.0
  inertia: [0.18, 0.21, 0.15]
  initial_position: {row(servicer_position)}
  initial_rotation_vector: {row(servicer_turn)}
trajectory: !Regulate
  duration_s: 0.0
  initial_position: {row(debris_position)}
  initial_rotation_vector: {row(debris_turn)}
  initial_angular_velocity: {row(spin)}
simulation:
  duration_s: 8.0
simulator_config:
  integration_scheme: runge_kutta2
  max_step_size: 0.05
  use_error_control: false
"""


def _run(text):
    return collect_logs(
        run_simulation(load_scenario("detumble_6dof_6_sources", scenario_text=text))
    )


def _matrix(rotation_vector):
    return rotations.quaternion_to_matrix(
        rotations.quaternion_from_rotation_vector(rotation_vector)
    )


def test_a_turned_and_offset_servicer_gives_the_same_debris_motion():
    turn = _matrix(TURN)
    debris_turn = np.array([0.2, -0.1, 0.3])
    turned_debris = rotations.rotation_vector_from_quaternion(
        rotations.matrix_to_quaternion(turn @ _matrix(debris_turn))
    )
    plain = _run(_mission(np.zeros(3), np.zeros(3), DEBRIS_START, debris_turn, SPIN))
    turned = _run(_mission(OFFSET, TURN, OFFSET + turn @ DEBRIS_START, turned_debris, turn @ SPIN))
    # The debris was braked and moved (a run that did nothing would agree trivially).
    spin = plain["true_state"][:, 10:13]
    assert np.linalg.norm(spin[-1]) < 0.8 * np.linalg.norm(spin[0])
    for name in ("true_state", "servicer_state"):
        expected_position = OFFSET + plain[name][:, 0:3] @ turn.T
        np.testing.assert_allclose(turned[name][:, 0:3], expected_position, rtol=0, atol=1e-12)
        expected_velocity = plain[name][:, 7:10] @ turn.T
        scale = np.abs(plain[name][:, 7:10]).max()
        np.testing.assert_allclose(turned[name][:, 7:10], expected_velocity, atol=1e-9 * scale)
        expected_spin = plain[name][:, 10:13] @ turn.T
        scale = np.abs(plain[name][:, 10:13]).max()
        np.testing.assert_allclose(turned[name][:, 10:13], expected_spin, atol=1e-9 * scale)


def _controller(actuation):
    return WrenchInverseController(
        equidistant_layout(6, 0.1).positions,
        policy="wrench",
        model="continuous",
        gains=PdGains(0.01, 0.2, 0.01, 0.2),
        weights=np.r_[np.ones(3), np.full(3, 6250.0)],
        period_s=0.5,
        max_dipole=40.0,
        frequency_hz=15.0,
        coefficients="experiment",
        density=8940.0,
        nominal_mass_diagonal=np.r_[np.full(3, 0.3), np.full(3, 4.8e-5)],
        actuation=actuation,
        orientation_mode="detumble",  # no world-frame orientation target: -K_w omega
    )


def _solve(system, debris_state, servicer_state):
    context = system.CreateDefaultContext()
    system.GetInputPort("estimated_state").FixValue(context, debris_state)
    system.GetInputPort("desired_state").FixValue(context, np.r_[0, 0, 0, 1, np.zeros(15)])
    system.GetInputPort("object_parameters").FixValue(context, [0.02, 5.8e7])
    if servicer_state is not None:
        system.GetInputPort("servicer_state").FixValue(context, servicer_state)
    updated = system.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(updated)
    return system, context


def _turned(state, turn, offset):
    """A 13-state [p, q, v, omega] turned by ``turn`` about the origin, then moved by ``offset``."""
    q_turn = rotations.matrix_to_quaternion(turn)
    return np.r_[
        offset + turn @ state[0:3],
        rotations.quaternion_multiply(q_turn, state[3:7]),
        turn @ state[7:10],
        turn @ state[10:13],
    ]


def test_the_controller_commands_the_turned_axis_for_a_turned_servicer():
    # The setpoint is the world origin: the debris is moved with the servicer so that the PD's
    # world-frame target turns with it (p* - p = R (0 - p_0) needs offset 0 for the setpoint).
    turn = _matrix(TURN)
    debris = np.r_[DEBRIS_START, 1.0, 0, 0, 0, 1e-4, -2e-4, 0.0, SPIN]
    servicer = np.r_[np.zeros(3), 1.0, np.zeros(9)]
    plain = _solve(_controller("one_at_a_time"), debris, servicer)
    turned = _solve(
        _controller("one_at_a_time"), _turned(debris, turn, 0.0), _turned(servicer, turn, 0.0)
    )
    a = plain[0].GetOutputPort("command").Eval(plain[1])
    b = turned[0].GetOutputPort("command").Eval(turned[1])
    assert a[4] == 1.0 and b[4] == 1.0
    assert b[0] == a[0]
    np.testing.assert_allclose(b[1], a[1], rtol=1e-9)
    axis_a = wrench_model.omega_hat_from_angles(a[2], a[3])
    axis_b = wrench_model.omega_hat_from_angles(b[2], b[3])
    np.testing.assert_allclose(axis_b, turn @ axis_a, atol=1e-9)


def test_the_superposed_phasors_of_a_turned_servicer_are_turned_and_give_the_turned_wrench():
    # As above with every phasor at once: the controller solves in the servicer's frame, where the
    # turned problem is the plain one, and turns the phasors back: M_world = R M_plain, defined up
    # to a common phase; the wrench they give in the world (the model at the turned mounts) is
    # the plain wrench turned, [R f; R tau].
    turn = _matrix(TURN)
    debris = np.r_[DEBRIS_START, 1.0, 0, 0, 0, 1e-4, -2e-4, 0.0, SPIN]
    servicer = np.r_[np.zeros(3), 1.0, np.zeros(9)]
    mounts = equidistant_layout(6, 0.1).positions
    count = len(mounts)
    phasors = []
    for state, frame in (
        (debris, servicer),
        (_turned(debris, turn, 0.0), _turned(servicer, turn, 0.0)),
    ):
        system, context = _solve(_controller("superposition"), state, frame)
        command = system.GetOutputPort("phasor_command").Eval(context)
        assert command[layouts.phasor_command_valid(count)] == 1.0
        phasors.append(layouts.unpack_phasors(command[: layouts.PHASOR_WIDTH * count]))
    plain, turned = phasors
    expected = plain @ turn.T
    phase = np.vdot(expected.reshape(-1), turned.reshape(-1))
    phase /= abs(phase)
    np.testing.assert_allclose(turned, phase * expected, atol=1e-9 * np.abs(plain).max())
    world = superposition.make_model("exact", mounts, 0.02, 5.8e7, frequency_hz=15.0)
    turned_world = superposition.make_model(
        "exact", mounts @ turn.T, 0.02, 5.8e7, frequency_hz=15.0
    )
    wrench = superposition.quadratic_wrench(world.wrench_matrices(DEBRIS_START), plain.reshape(-1))
    turned_wrench = superposition.quadratic_wrench(
        turned_world.wrench_matrices(turn @ DEBRIS_START), turned.reshape(-1)
    )
    assert np.linalg.norm(wrench[:3]) > 0.0
    np.testing.assert_allclose(
        turned_wrench[:3], turn @ wrench[:3], atol=1e-9 * np.abs(wrench[:3]).max()
    )
    np.testing.assert_allclose(
        turned_wrench[3:], turn @ wrench[3:], atol=1e-9 * np.abs(wrench[3:]).max()
    )


def test_a_servicer_state_with_nan_gives_an_invalid_command():
    debris = np.r_[DEBRIS_START, 1.0, 0, 0, 0, np.zeros(3), SPIN]
    servicer = np.r_[np.zeros(3), 1.0, np.zeros(9)]
    servicer[1] = np.nan
    for actuation, port, valid in (
        ("one_at_a_time", "command", 4),
        ("superposition", "phasor_command", -2),
    ):
        system, context = _solve(_controller(actuation), debris, servicer)
        assert system.GetOutputPort(port).Eval(context)[valid] == 0.0
