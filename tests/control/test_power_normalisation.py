"""The superposition policy's power term capped at the least power the target needs, and the
one-source command as its floor.

Independent references: a hand-made model whose wrench is |M|^2 along x, where the least power that
reaches a target a is that of |M|^2 = a (p_min = a / (2 c^2) of one source's dipole at the cap c),
and the cost (1 - s)^2 + mu s of a push s = |M|^2 / a, mu = min(lambda p_min, 1), has its minimum
at s = 1 - mu / 2; a brute-force search over every source and a grid of axes of the one-source
command's cost, computed from the phasors' wrench; random commands that push along the target
never using less than the least power.
"""

import numpy as np
import pytest

from eddy_drake.control import superposition_inverse as si
from eddy_drake.control import superposition_kernels as kernels
from eddy_drake.control.inverse import fibonacci_sphere
from eddy_drake.physics import superposition as sp
from eddy_drake.physics.sources import equidistant_layout

COPPER = 5.8e7


def force_along_x_problem(size, power_weight):
    """One source whose wrench is (|M|^2, 0, ..., 0): H_fx = I, every other form zero."""
    matrices = np.zeros((6, 3, 3), dtype=complex)
    matrices[0] = np.eye(3)
    return si.prepare(matrices, [size, 0, 0, 0, 0, 0], np.ones(6), power_weight=power_weight)


@pytest.mark.parametrize("size", [1.0, 100.0])
def test_the_push_is_one_minus_half_the_capped_price_for_every_target_size(size):
    # |M|^2 <= 100 keeps the peak dipole (<= 10 A m^2) inside the cap.
    cap = force_along_x_problem(size, 0.0).cap
    least = size / (2.0 * cap * cap)  # P_min / P_ref: |M|^2 = size, P_ref at |M|^2 = 2 c^2
    for weight in (0.0, 0.5 / least, 1.0 / least, 1e4, 1e6):
        price = min(weight * least, 1.0)
        result = si.solve(force_along_x_problem(size, weight))
        reached = float(np.sum(np.abs(result.phasors) ** 2)) / size
        assert reached == pytest.approx(1.0 - price / 2.0, abs=1e-6)
        np.testing.assert_allclose(
            result.wrench, [size * (1.0 - price / 2.0), 0, 0, 0, 0, 0], atol=1e-6 * size
        )


def test_least_power_is_never_undercut_by_a_command_that_pushes_along_the_target():
    rng = np.random.default_rng(5)
    model = sp.DipoleOrderModel(equidistant_layout(3, 0.1).positions, 0.02, COPPER)
    matrices = model.wrench_matrices(rng.normal(size=3) * 0.01)
    problem = si.prepare(matrices, rng.normal(size=6), np.ones(6), power_weight=1.0)
    unit = problem.target / problem.target_norm
    # Equal coil resistances: P / P_ref = x^T x / 2 (one circular dipole at the cap has P_ref).
    reference = 0.5 * np.eye(problem.real_matrices.shape[1])
    least = si.least_power(problem.real_matrices, unit, reference)
    # Below the cap the term is lambda P / P_ref; above it, P / P_min.
    for weight in (0.1 / least, 1e3 / least):
        weighted = si.prepare(matrices, problem.target, np.ones(6), power_weight=weight)
        expected = reference * min(weight, 1.0 / least)
        np.testing.assert_allclose(weight * weighted.scaled_power, expected, rtol=1e-9)
    pushes, ratios = 0, []
    for _ in range(4000):
        x = rng.normal(size=problem.real_matrices.shape[1])
        along = float(unit @ np.einsum("a,kab,b->k", x, problem.real_matrices, x))
        if along > 0.0:
            pushes += 1
            ratios.append(float(x @ reference @ x) / along)
    assert pushes > 100 and min(ratios) >= least * (1.0 - 1e-9)
    # Nothing pushes against the wrench of a model that only pulls: no least power.
    matrices = np.zeros((6, 3, 3), dtype=complex)
    matrices[0] = np.eye(3)
    pulling = si.prepare(matrices, [-1.0, 0, 0, 0, 0, 0], np.ones(6))
    assert si.least_power(pulling.real_matrices, [-1.0, 0, 0, 0, 0, 0], np.eye(6)) == np.inf


def brute_force_one_source_cost(problem) -> float:
    """The least |yhat - s q|^2 over every source, 2000 axes and s in closed form, from the
    phasors' own wrench (a circular dipole sqrt(s) (u - j v) about u x v)."""
    unit = problem.target / problem.target_norm
    count = problem.real_matrices.shape[1] // 6
    best = np.inf
    for i in range(count):
        for axis in fibonacci_sphere(2000):
            u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
            u /= np.linalg.norm(u)
            x = np.zeros(6 * count)
            x[6 * i : 6 * i + 6] = np.r_[u, -np.cross(axis, u)]
            q = np.einsum("a,kab,b->k", x, problem.real_matrices, x)
            s = np.clip(unit @ q / (q @ q), 0.0, 1.0)
            best = min(best, float(np.sum((unit - s * q) ** 2)))
    return best


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_the_one_source_command_and_the_policy_never_worse_than_it():
    rng = np.random.default_rng(11)
    model = sp.DipoleOrderModel(equidistant_layout(3, 0.1).positions, 0.02, COPPER)
    for trial in range(4):
        matrices = model.wrench_matrices(rng.normal(size=3) * 0.01)
        desired = rng.normal(size=6) * np.r_[np.full(3, 1e-4), np.full(3, 1e-6)]
        plain = si.prepare(matrices, desired, np.ones(6))
        single = si.one_at_a_time(plain)
        blocks = single.reshape(-1, 6)
        driven = np.flatnonzero(np.linalg.norm(blocks, axis=1))
        assert len(driven) == 1  # one source, rotating: Re M and Im M orthogonal, equal length
        real, imaginary = blocks[driven[0], :3], blocks[driven[0], 3:]
        assert real @ imaginary == pytest.approx(0.0, abs=1e-12)
        assert np.linalg.norm(real) == pytest.approx(np.linalg.norm(imaginary), rel=1e-12)
        assert np.linalg.norm(real) <= 1.0 + 1e-12  # within the cap
        assert plain.scaled_cost(single) <= brute_force_one_source_cost(plain) + 1e-9
        weight = (0.0, 0.3, 1.0, 1.8)[trial]
        problem = si.prepare(matrices, desired, np.ones(6), power_weight=weight)
        result = si.solve(problem)
        y = problem.target / problem.target_norm
        scaled = kernels.best_scale(
            problem.real_matrices, y, single, 3, problem.scaled_power, problem.power_weight
        )
        chosen = problem.scaled_cost(problem.variables(result.phasors))
        assert chosen <= problem.scaled_cost(scaled) + 1e-12
        assert chosen <= problem.scaled_cost(single) + 1e-12
