"""Superposition inverse: feasibility, reachable targets, and never worse than one at a time.

Independent references: a reachable target is made from random feasible phasors (so the optimum
cost is 0); the best one-source-at-a-time command is found by a dense grid of rotating axes per
source with the dipole strength in closed form (the wrench of one rotating source is m^2 times a
function of its axis), evaluated with ``physics_model.sphere_wrench``.  Superposition includes every
one-at-a-time command, so its cost can only be lower.
"""

import numpy as np
import pytest

from eddy_drake.control import superposition_inverse as si
from eddy_drake.control import superposition_kernels as kernels
from eddy_drake.control.inverse import fibonacci_sphere
from eddy_drake.physics import physics_model
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.sources import OmnimagnetLimits, equidistant_layout
from eddy_drake.rig import phasor_drive

LIMITS = OmnimagnetLimits()
COPPER = 5.8e7


def setting(rng, count=4):
    positions = equidistant_layout(count, 0.1).positions
    sphere = rng.normal(size=3) * 0.01
    radius = 0.02
    model = sp.DipoleOrderModel(positions, radius, COPPER)
    return positions, sphere, radius, model


def one_at_a_time_best(positions, sphere, radius, target, weights, axes=4000):
    grid = fibonacci_sphere(axes)
    root = np.sqrt(weights)
    y = root * target
    best = y @ y
    for source in positions:
        unit = physics_model.sphere_wrench(sphere - source, grid, 1.0, radius, COPPER) * root
        gq = unit @ y
        gg = np.sum(unit * unit, axis=1)
        s = np.clip(gq / gg, 0.0, LIMITS.max_dipole**2)
        costs = y @ y - 2 * s * gq + s * s * gg
        best = min(best, costs.min())
    return best


def test_reachable_targets_are_met_within_the_limits():
    rng = np.random.default_rng(0)
    for _ in range(4):
        positions, sphere, radius, model = setting(rng)
        matrices = model.wrench_matrices(sphere)
        phasors = phasor_drive.limit_phasors(
            60 * (rng.normal(size=(4, 3)) + 1j * rng.normal(size=(4, 3))),
            np.stack([np.eye(3)] * 4),
            LIMITS,
        )
        target = sp.quadratic_wrench(matrices, phasors.reshape(-1))
        weights = (
            1.0
            / np.r_[np.full(3, np.abs(target[:3]).max()), np.full(3, np.abs(target[3:]).max())] ** 2
        )
        result = si.solve_wrench(model, sphere, target, weights)
        assert result.cost <= 1e-8 * result.target_cost
        np.testing.assert_allclose(result.wrench, target, atol=1e-3 * np.abs(target).max())
        assert phasor_drive.within_limits(result.phasors, np.stack([np.eye(3)] * 4), LIMITS)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_never_worse_than_the_best_single_source_and_always_feasible(seed):
    rng = np.random.default_rng(seed)
    positions, sphere, radius, model = setting(rng)
    unit = physics_model.sphere_wrench(sphere - positions, [0, 0, 1], 40.0, radius, COPPER)
    scales = np.r_[np.full(3, np.abs(unit[:, :3]).max()), np.full(3, np.abs(unit[:, 3:]).max())]
    for _ in range(3):
        target = rng.normal(size=6) * scales * 10 ** rng.uniform(0.0, 1.0)
        weights = scales**-2 * 10 ** rng.uniform(-1, 1, 6)
        result = si.solve_wrench(model, sphere, target, weights)
        reference = one_at_a_time_best(positions, sphere, radius, target, weights)
        assert result.cost <= reference * (1 + 1e-6)
        assert phasor_drive.within_limits(result.phasors, np.stack([np.eye(3)] * 4), LIMITS)
        # The reported cost is the cost of the reported phasors under the model.
        w = sp.quadratic_wrench(model.wrench_matrices(sphere), result.phasors.reshape(-1))
        residual = np.sqrt(weights) * (target - w)
        assert abs(residual @ residual - result.cost) <= 1e-9 * result.target_cost


def test_acceleration_policy_inactive_sources_and_zero_target():
    rng = np.random.default_rng(3)
    positions, sphere, radius, model = setting(rng)
    mass = np.r_[np.full(3, 0.3), np.full(3, 1e-4)]
    active = np.array([True, False, True, True])
    target = rng.normal(size=6) * 1e-3
    result = si.solve_acceleration(model, sphere, target, np.ones(6), mass, active=active)
    np.testing.assert_array_equal(result.phasors[1], 0)
    residual = target - result.wrench / mass
    assert abs(residual @ residual - result.cost) <= 1e-9 * result.target_cost
    assert result.cost < result.target_cost
    zero = si.solve_wrench(model, sphere, np.zeros(6), np.ones(6))
    np.testing.assert_array_equal(zero.phasors, 0)
    with pytest.raises(ValueError, match="mass_matrix"):
        si.solve_acceleration(model, sphere, target, np.ones(6), None)
    with pytest.raises(ValueError, match="weights"):
        si.solve_wrench(model, sphere, target, -np.ones(6))
    with pytest.raises(ValueError, match="active"):
        si.solve_wrench(model, sphere, target, np.ones(6), active=np.zeros(4, bool))
    # Non-finite or non-numeric weights and masses are refused, naming the field.
    for bad in (np.r_[np.ones(5), np.nan], np.r_[np.ones(5), np.inf], "heavy"):
        with pytest.raises(ValueError, match="weights"):
            si.solve_wrench(model, sphere, target, bad)
        with pytest.raises(ValueError, match="mass_matrix"):
            si.solve_acceleration(model, sphere, target, np.ones(6), bad)
    with pytest.raises(ValueError, match="mass_matrix: diagonal entries must be > 0"):
        si.solve_acceleration(model, sphere, target, np.ones(6), np.r_[mass[:5], 0.0])


def test_cap_barrier_derivatives_match_central_differences():
    rng = np.random.default_rng(4)
    x = 0.35 * rng.normal(size=12)
    size = x.size

    def parts(z):
        grad, hess = np.zeros(size), np.zeros((size, size))
        value = kernels._barrier_parts(z, 2, True, grad, hess)
        return value, grad, hess

    value, grad, hess = parts(x)
    blocks = x.reshape(2, 2, 3)
    expected = -sum(np.log(np.linalg.det(np.eye(2) - b @ b.T)) for b in blocks)
    assert value == pytest.approx(expected, rel=1e-12)
    step = 1e-6
    for i in range(size):
        up, down = parts(x + step * np.eye(size)[i]), parts(x - step * np.eye(size)[i])
        assert (up[0] - down[0]) / (2 * step) == pytest.approx(grad[i], abs=1e-7)
        np.testing.assert_allclose((up[1] - down[1]) / (2 * step), hess[:, i], atol=1e-6)
    outside = x.copy()
    outside[:3] *= 5.0 / np.linalg.norm(outside[:3])
    assert parts(outside)[0] == np.inf


@pytest.mark.slow  # ~50 SLSQP runs
def test_saturated_states_match_a_dense_multistart_reference():
    # Independent reference: scipy's SLSQP from 12 random starts on the smooth form of the caps.
    from analysis.benchmarks import bench_superposition as bench

    rng = np.random.default_rng(2024)
    checked = 0
    while checked < 4:
        case = bench.random_case(rng, 4)
        if case["kind"] != "random":
            continue
        ours = bench.ours(case)
        reference = bench.slsqp(case, 12, 99 + checked)
        assert ours <= reference + 1e-4
        checked += 1
