"""Coil power of a phasor command and the power term of the superposition policy.

Independent references: hand-computed coil currents and Joule heat; the time average of
sum_c R_c i_c(t)^2 over one cycle of the driver's own instantaneous currents; the rotating dipole's
closed form R m^2 / alpha^2; central finite differences of the scaled objective; scipy's SLSQP
from many random starts on the same objective (slow).
"""

import numpy as np
import pytest

from eddy_drake.common.rotations import quaternion_from_rotation_vector, quaternion_to_matrix
from eddy_drake.control import superposition_inverse as si
from eddy_drake.control import superposition_kernels as kernels
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout, equidistant_layout
from eddy_drake.rig import phasor_drive

LIMITS = OmnimagnetLimits()
COPPER = 5.8e7
QUARTER_TURN_Z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def random_rotations(rng, count):
    return np.array(
        [
            quaternion_to_matrix(quaternion_from_rotation_vector(rng.normal(size=3)))
            for _ in range(count)
        ]
    )


def test_coil_power_of_hand_made_commands():
    alpha, resistance = LIMITS.dipole_per_current, LIMITS.coil_resistance_ohm
    # Magnet frame = world: I = M / alpha, so P = R (|1|^2 + |2j|^2) / (2 alpha^2).
    phasors = np.array([[1.0, 2.0j, 0.0]])
    power = phasor_drive.coil_power(phasors, np.eye(3)[None], LIMITS)
    assert power == pytest.approx([resistance * 5.0 / (2.0 * alpha**2)], rel=1e-14)
    # A quarter turn about z: a world-x dipole of alpha A m^2 is -1 A in the magnet's y coil, whose
    # resistance is 2 ohm here: P = 2 * 1^2 / 2 = 1 W.
    power = phasor_drive.coil_power(
        np.array([[alpha, 0.0, 0.0]]), QUARTER_TURN_Z[None], LIMITS, coil_resistances=[1, 2, 3]
    )
    assert power == pytest.approx([1.0], rel=1e-14)


def test_coil_power_is_the_cycle_average_of_the_drivers_currents():
    rng = np.random.default_rng(5)
    count = 3
    layout = SourceLayout("random", rng.normal(size=(count, 3)), random_rotations(rng, count))
    resistances = rng.uniform(1.0, 5.0, size=(count, 3))
    phasors = phasor_drive.limit_phasors(
        30 * (rng.normal(size=(count, 3)) + 1j * rng.normal(size=(count, 3))),
        layout.orientations,
        LIMITS,
    )
    command = np.zeros(6 * count + 2)
    command[: 6 * count] = np.concatenate((phasors.real, phasors.imag), axis=1).reshape(-1)
    command[-2] = 1.0
    period = 1.0 / LIMITS.frequency_hz
    samples = 64  # a trigonometric polynomial of degree 2: the mean over 64 samples is exact
    heat = []
    for t in np.arange(samples) * period / samples:
        command[-1] = t
        _, currents = phasor_drive.drive_phasor_outputs(command, t, layout, LIMITS, 1.0)
        heat.append(np.sum(resistances * currents.reshape(count, 3) ** 2, axis=1))
    power = phasor_drive.coil_power(
        phasors, layout.orientations, LIMITS, coil_resistances=resistances
    )
    np.testing.assert_allclose(power, np.mean(heat, axis=0), rtol=1e-12)
    # The Hermitian form Re(M^H W M) is the same number.
    form = phasor_drive.power_matrix(layout.orientations, LIMITS, coil_resistances=resistances)
    stacked = phasors.reshape(-1)
    assert np.real(stacked.conj() @ form @ stacked) == pytest.approx(power.sum(), rel=1e-12)


def test_rotating_dipole_power_and_the_reference():
    rng = np.random.default_rng(8)
    strength = 23.0
    phasor = sp.rotating_phasor(strength, rng.normal(size=3))
    power = phasor_drive.coil_power(phasor[None], random_rotations(rng, 1), LIMITS)
    expected = LIMITS.coil_resistance_ohm * strength**2 / LIMITS.dipole_per_current**2
    assert power == pytest.approx([expected], rel=1e-12)
    assert phasor_drive.reference_power(LIMITS) == pytest.approx(3.0 * 40.0**2 / 7.0**2)


def problem_with(rng, power_weight, count=4, reachable=True):
    positions = equidistant_layout(count, 0.1).positions
    sphere = rng.normal(size=3) * 0.01
    model = sp.DipoleOrderModel(positions, 0.02, COPPER)
    matrices = model.wrench_matrices(sphere)
    phasors = 20 * (rng.normal(size=(count, 3)) + 1j * rng.normal(size=(count, 3)))
    target = sp.quadratic_wrench(matrices, phasors.reshape(-1))
    if not reachable:
        target = target * 30.0
    scales = np.r_[np.full(3, np.abs(target[:3]).max()), np.full(3, np.abs(target[3:]).max())]
    return si.prepare(matrices, target, scales**-2, power_weight=power_weight)


def test_zero_power_weight_is_bit_identical():
    rng = np.random.default_rng(1)
    for reachable in (True, False):
        plain = problem_with(np.random.default_rng(rng.integers(1 << 30)), 0.0, reachable=reachable)
        y = plain.target / plain.target_norm
        starts = si.seeds(plain)
        count = len(plain.sources)
        square = rng.normal(size=(6 * count, 6 * count))
        some_power = square @ square.T  # ignored at weight 0
        args = (plain.real_matrices, y, starts, count, 8, 4, 60, 30, 1e-9)
        x_plain, f_plain = kernels.solve_hybrid(*args)
        x_zero, f_zero = kernels.solve_hybrid_with_power(*args, some_power, 0.0)
        assert np.array_equal(x_plain, x_zero) and f_plain == f_zero
        barrier = (plain.real_matrices, y, 0.95 * x_plain, count, 1e-3, 1e-9, 1e-2, 20, 1e-8)
        b_plain = kernels.barrier_newton(*barrier, np.zeros((1, 1)), 0.0)
        b_zero = kernels.barrier_newton(*barrier, some_power, 0.0)
        assert np.array_equal(b_plain[0], b_zero[0])


def test_power_weight_trades_tracking_for_power_within_every_limit():
    rng = np.random.default_rng(3)
    for reachable in (True, False):
        seed = rng.integers(1 << 30)
        powers, costs = [], []
        for weight in (0.0, 1e-3, 1e-1, 1.0):
            problem = problem_with(np.random.default_rng(seed), weight, reachable=reachable)
            result = si.solve(problem)
            assert phasor_drive.within_limits(result.phasors, problem.orientations, problem.limits)
            assert result.power == pytest.approx(
                float(np.sum(phasor_drive.coil_power(result.phasors, problem.orientations, LIMITS)))
            )
            powers.append(result.power)
            costs.append(result.cost / result.target_cost)
        # Optimal trade-off: a larger weight never buys more power nor better tracking.
        assert all(b <= a * (1 + 1e-6) + 1e-9 for a, b in zip(powers, powers[1:], strict=False))
        assert all(b >= a - 1e-6 for a, b in zip(costs, costs[1:], strict=False))
        # A reachable target costs much less power at lambda = 1; one 30x beyond reach is priced
        # at the cap (its least power is many P_ref: pushed at least half of it), so every
        # source still saturates.
        assert powers[-1] < (0.9 if reachable else 1.0 + 1e-6) * powers[0]


def test_interior_optimum_is_stationary_with_a_positive_semidefinite_hessian():
    # Finite differences of the scaled objective f at the policy's point: a local minimum.
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(20):
        problem = problem_with(rng, 0.1)
        result = si.solve(problem)
        x = problem.variables(result.phasors)
        if kernels.largest_singular_value(x, len(problem.sources)) > 0.99:
            continue  # at a cap: not a free stationary point
        h = 1e-5
        eye = np.eye(len(x))
        gradient = np.array(
            [
                (problem.scaled_cost(x + h * e) - problem.scaled_cost(x - h * e)) / (2 * h)
                for e in eye
            ]
        )
        f0 = problem.scaled_cost(x)
        hessian = np.array(
            [
                [
                    (
                        problem.scaled_cost(x + h * a + h * b)
                        - problem.scaled_cost(x + h * a - h * b)
                        - problem.scaled_cost(x - h * a + h * b)
                        + problem.scaled_cost(x - h * a - h * b)
                    )
                    / (4 * h * h)
                    for b in eye
                ]
                for a in eye
            ]
        )
        assert np.linalg.norm(gradient) < 1e-6 * max(1.0, f0)
        assert np.linalg.eigvalsh(0.5 * (hessian + hessian.T))[0] > -1e-5
        checked += 1
        if checked == 2:
            break
    assert checked == 2


def test_power_weight_validation():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="power_weight"):
        problem_with(rng, -1.0)
    with pytest.raises(ValueError, match="power_weight"):
        problem_with(rng, np.nan)


@pytest.mark.slow  # ~20 SLSQP runs per state
def test_power_weighted_states_match_a_dense_multistart_reference():
    from analysis.benchmarks import bench_superposition as bench

    rng = np.random.default_rng(77)
    for index in range(4):
        case = bench.random_case(rng, 4)
        case["power_weight"] = (1e-3, 1e-2, 1e-1, 1.0)[index]
        reference = bench.slsqp(case, 16, 5 + index)
        assert bench.ours(case) <= reference + 1e-6


def test_scenario_power_weight_defaults_to_zero_and_is_validated():
    from eddy_drake.scenario.loading import load_scenario
    from eddy_drake.scenario.schema import ScenarioError

    assert load_scenario("regulate_6dof_4_sources").controller.power_weight == 0.0
    text = "controller: {actuation: superposition, power_weight: 0.01}"
    assert (
        load_scenario("regulate_6dof_4_sources", scenario_text=text).controller.power_weight == 0.01
    )
    with pytest.raises(ScenarioError, match=r"controller\.power_weight.*superposition"):
        load_scenario("regulate_6dof_4_sources", scenario_text="controller: {power_weight: 0.01}")
    text = "controller: {actuation: superposition, power_weight: -1.0}"
    with pytest.raises(ScenarioError, match=r"controller\.power_weight"):
        load_scenario("regulate_6dof_4_sources", scenario_text=text)


def test_both_drivers_output_the_power_of_what_they_apply():
    from eddy_drake.common import layouts
    from eddy_drake.physics.sources import tank_layout
    from eddy_drake.systems.omnimagnet_driver import OmnimagnetDriver
    from eddy_drake.systems.phasor_omnimagnet_driver import PhasorOmnimagnetDriver

    layout = tank_layout()
    strength = 30.0  # below every cap: the rotating dipole spends R m^2 / alpha^2
    expected = LIMITS.coil_resistance_ohm * strength**2 / LIMITS.dipole_per_current**2
    one = OmnimagnetDriver(layout, watchdog_timeout_s=0.5)
    context = one.CreateDefaultContext()
    one.get_input_port(0).FixValue(context, [2.0, strength, 0.3, -0.4, 1.0, 1.0])
    context.SetTime(1.1)
    assert one.GetOutputPort("coil_power").Eval(context)[0] == pytest.approx(expected, rel=1e-12)
    context.SetTime(1.6)  # stale: nothing applied, nothing spent
    assert one.GetOutputPort("coil_power").Eval(context)[0] == 0.0
    phasors = np.zeros((4, 3), dtype=complex)
    phasors[1] = sp.rotating_phasor(strength, [0.0, 0.6, 0.8])
    phasors[3] = sp.rotating_phasor(strength, [1.0, 0.0, 0.0])
    driver = PhasorOmnimagnetDriver(layout, watchdog_timeout_s=0.5)
    context = driver.CreateDefaultContext()
    driver.get_input_port(0).FixValue(context, np.r_[layouts.pack_phasors(phasors), 1.0, 1.0])
    context.SetTime(1.2)
    power = driver.GetOutputPort("coil_power").Eval(context)[0]
    assert power == pytest.approx(2.0 * expected, rel=1e-12)
