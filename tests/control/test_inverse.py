"""Inverse wrench model (Eqs. 17-18) and the Pham-2021 baseline, against independent numbers.

The reference optimum below is written independently of ``eddy_drake.control.inverse``: it evaluates the
forward model ``sphere_wrench`` (Eqs. 1-16) on a dense world-frame grid of rotation axes, takes the
best dipole strength of each axis in closed form (the wrench is m^2 times a function of the axis,
so the cost is a quadratic in m^2), and zooms in around the best few grid axes of every source.
"""

import functools
import json
import os
import subprocess
import sys
import types

import numpy as np
import pytest

from eddy_drake.control import inverse, inverse_cases, inverse_kernels
from eddy_drake.control.inverse_cases import LAYOUTS, random_unit
from eddy_drake.physics.sources import equidistant_layout
from eddy_drake.physics.wrench_model import omega_hat_from_angles, sphere_wrench

MAX_DIPOLE = 40.0
COEFFICIENTS = "experiment"


# ---------------------------------------------------------------------------------------------
# Random states and an independent reference optimum.
# ---------------------------------------------------------------------------------------------


def random_case(rng, layout=None, policy=None, kind=None):
    """A random state: layout, object, target (reachable or not), weights, mass matrix."""
    layout = layout or LAYOUTS[rng.integers(len(LAYOUTS))]
    return inverse_cases.random_case(
        rng,
        layout,
        max_dipole=MAX_DIPOLE,
        coefficients=COEFFICIENTS,
        policy=policy,
        kind=kind,
        full_mass_probability=0.3,
    )


def test_the_reference_starts_are_the_best_axes_apart_from_each_other():
    near = [np.cos(0.1), np.sin(0.1), 0.0]
    directions = np.array([[1.0, 0.0, 0.0], near, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    costs = np.array([1.0, 0.0, 2.0, 3.0])
    # axis 0 is 0.1 rad from the best (axis 1): the same basin, skipped
    assert inverse_cases.separated_best(costs, directions, 2) == [1, 2]
    assert inverse_cases.separated_best(costs, directions, 2, min_angle_rad=0.05) == [1, 0]


def model_of(case, discrete=False, **options):
    """The InverseModel of a case (options: InverseModel fields such as max_dipole, active)."""
    return inverse.InverseModel(
        case["source_positions"],
        case["weights"],
        policy="wrench" if case["policy"] == "wrench" else "inverse_dynamics",
        discrete=discrete,
        coefficients=COEFFICIENTS,
        **options,
    )


def solve(case, discrete=False, **options):
    return inverse.solve(
        model_of(case, discrete, **options),
        case["object_position"],
        case["target"],
        case["radius"],
        case["conductivity"],
        case["mass_matrix"],
    )


def weighted_target(case):
    return np.sqrt(case["weights"]) * case["target"]


def _case_wrench(case, source, omega_hat, dipole_strength):
    """The forward model's wrench of one source of a case, (..., 6)."""
    return sphere_wrench(
        case["object_position"] - case["source_positions"][source],
        omega_hat,
        dipole_strength,
        case["radius"],
        case["conductivity"],
        coefficients=COEFFICIENTS,
    )


def _case_mass_matrix(case):
    """The case's M of Eq. 18 as a (6, 6) matrix, or None for the wrench policy."""
    matrix = case["mass_matrix"]
    if matrix is None:
        return None
    return matrix if np.ndim(matrix) == 2 else np.diag(matrix)


def command_cost(case, source, dipole_strength, omega_hat):
    """Eq. 17 or Eq. 18 cost of a command, straight from the forward model."""
    wrench = _case_wrench(case, source, omega_hat, dipole_strength)
    matrix = _case_mass_matrix(case)
    if matrix is not None:
        wrench = np.linalg.solve(matrix, wrench[..., None])[..., 0]
    residual = np.sqrt(case["weights"]) * (case["target"] - wrench)
    return np.sum(residual * residual, axis=-1)


def fibonacci_directions(count):
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * k
    planar = np.sqrt(1.0 - z * z)
    return np.column_stack([planar * np.cos(azimuth), planar * np.sin(azimuth), z])


def best_over_strength(case, source, axes):
    """Cost of each axis (G, 3) with its best m, by the closed form in s = m^2 (clipped)."""
    wrench = _case_wrench(case, source, axes, 1.0)
    matrix = _case_mass_matrix(case)
    if matrix is not None:
        wrench = np.linalg.solve(matrix, wrench.T).T
    g = np.sqrt(case["weights"]) * wrench
    y = weighted_target(case)
    s = np.clip((g @ y) / np.maximum(np.sum(g * g, axis=1), 1e-300), 0.0, MAX_DIPOLE**2)
    residual = y - s[:, None] * g
    return np.sum(residual * residual, axis=1)


def reference_optimum(case, grid=3000, starts=4, rounds=9):
    """Dense grid over the rotation axis per source, then a zoom around the best few axes."""
    axes = fibonacci_directions(grid)
    best = np.inf
    for source in range(len(case["source_positions"])):
        costs = best_over_strength(case, source, axes)
        chosen = inverse_cases.separated_best(costs, axes, starts)
        centres, centre_costs = axes[chosen], costs[chosen]
        half_width = 0.08
        ticks = np.linspace(-1.0, 1.0, 11)
        offsets = np.stack(np.meshgrid(ticks, ticks), axis=-1).reshape(-1, 2)
        for _ in range(rounds):
            helper = np.where(np.abs(centres[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
            first = np.cross(centres, helper)
            first /= np.linalg.norm(first, axis=1, keepdims=True)
            second = np.cross(centres, first)
            candidates = (
                centres[:, None]
                + half_width * offsets[None, :, :1] * first[:, None]
                + half_width * offsets[None, :, 1:] * second[:, None]
            )
            candidates /= np.linalg.norm(candidates, axis=-1, keepdims=True)
            flat = best_over_strength(case, source, candidates.reshape(-1, 3))
            flat = flat.reshape(len(centres), -1)
            pick = np.argmin(flat, axis=1)
            improved = flat[np.arange(len(centres)), pick] < centre_costs
            centres = np.where(
                improved[:, None], candidates[np.arange(len(centres)), pick], centres
            )
            centre_costs = np.minimum(centre_costs, flat[np.arange(len(centres)), pick])
            half_width /= 3.0
        best = min(best, centre_costs.min())
    return best


# ---------------------------------------------------------------------------------------------
# Derivatives.
# ---------------------------------------------------------------------------------------------


def prepare(case):
    return inverse.prepare(
        model_of(case),
        case["object_position"],
        case["target"],
        case["radius"],
        case["conductivity"],
        case["mass_matrix"],
    )


def pulled_back_cost(case, problem, v, tangents, saturated, d):
    """Relative cost at the retracted axis (v + T d)/|v + T d| of source 0, best or full m."""
    axis = v + tangents @ d
    omega = problem.frames[0] @ (axis / np.linalg.norm(axis))
    if saturated:
        return command_cost(case, 0, MAX_DIPOLE, omega) / problem.target_norm**2
    return best_over_strength(case, 0, omega[None])[0] / problem.target_norm**2


@pytest.mark.slow
def test_reduced_cost_derivatives_match_finite_differences():
    rng = np.random.default_rng(1)
    for _ in range(40):
        case = random_case(rng)
        problem = prepare(case)
        v = random_unit(rng)
        first = np.cross(v, random_unit(rng))
        first /= np.linalg.norm(first)
        second = np.cross(v, first)
        # a skewed (not orthonormal) tangent basis: the derivatives hold for any basis
        tangents = np.column_stack([first, 0.3 * first + 0.8 * second])
        for saturated in (0.0, 1.0):
            f, s, gradient, hessian = inverse_kernels.reduced_cost_derivatives(
                problem.stacked, 0, v, tangents, saturated
            )

            pulled_back = functools.partial(pulled_back_cost, case, problem, v, tangents, saturated)

            eye = np.eye(2)
            step = 1e-5
            numeric_gradient = [
                (pulled_back(step * eye[i]) - pulled_back(-step * eye[i])) / (2 * step)
                for i in range(2)
            ]
            step = 1e-4
            numeric_hessian = [
                [
                    (
                        pulled_back(step * (eye[i] + eye[j]))
                        - pulled_back(step * (eye[i] - eye[j]))
                        - pulled_back(step * (eye[j] - eye[i]))
                        + pulled_back(-step * (eye[i] + eye[j]))
                    )
                    / (4 * step * step)
                    for j in range(2)
                ]
                for i in range(2)
            ]
            assert f == pytest.approx(pulled_back(np.zeros(2)), rel=1e-9, abs=1e-12)
            tolerance = 1e-5 * max(1e-2, np.abs(hessian).max())
            np.testing.assert_allclose(gradient, numeric_gradient, atol=tolerance)
            np.testing.assert_allclose(hessian, numeric_hessian, atol=tolerance)
            if saturated:
                assert s == 1.0
            # one tangent (a great circle, as on the baseline's equator): the same numbers
            _, _, gradient_1, hessian_1 = inverse_kernels.reduced_cost_derivatives(
                problem.stacked, 0, v, tangents[:, :1], saturated
            )
            assert gradient_1[0] == pytest.approx(gradient[0], rel=1e-12, abs=1e-15)
            assert hessian_1[0, 0] == pytest.approx(hessian[0, 0], rel=1e-12, abs=1e-15)


def test_scaled_residual_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    for _ in range(30):
        case = random_case(rng, policy="acceleration")
        problem = prepare(case)
        source = int(rng.integers(len(problem.sources)))
        x = np.array([rng.uniform(), rng.uniform(0.1, 3.0), rng.uniform(-3.0, 3.0)])
        residual, jacobian = problem.scaled_residual(source, x)
        numeric = np.column_stack(
            [
                (
                    problem.scaled_residual(source, x + 1e-6 * e)[0]
                    - problem.scaled_residual(source, x - 1e-6 * e)[0]
                )
                / 2e-6
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(jacobian, numeric, atol=1e-7 * np.abs(jacobian).max())
        # and the residual is the Eq. 18 error of the forward model, scaled by |y|
        omega = omega_hat_from_angles(x[1], x[2])
        expected = command_cost(case, source, MAX_DIPOLE * x[0], omega)
        assert problem.target_norm**2 * residual @ residual == pytest.approx(expected, rel=1e-9)


# ---------------------------------------------------------------------------------------------
# Behaviour.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("layout", ["tank", "eq2", "eq4", "eq6"])
@pytest.mark.parametrize("policy", ["wrench", "acceleration"])
def test_target_from_a_known_command_comes_back_at_zero_cost(layout, policy):
    rng = np.random.default_rng([LAYOUTS.index(layout), len(policy)])
    for _ in range(5):
        case = random_case(rng, layout, policy, "reachable")
        result = solve(case)
        # the solver stops once its Newton model predicts < 1e-7 |y|^2 of further decrease
        assert result.cost <= 1e-6 * result.target_cost
        # the reported command, run through the forward model, gives the reported cost
        assert command_cost(
            case, result.source_index, result.dipole_strength, result.omega_hat
        ) == pytest.approx(result.cost, rel=1e-6, abs=1e-12 * result.target_cost)
        np.testing.assert_allclose(
            result.omega_hat, omega_hat_from_angles(result.psi, result.xi), atol=1e-12
        )


def test_reported_wrench_and_cost_follow_the_forward_model():
    rng = np.random.default_rng(3)
    for _ in range(20):
        case = random_case(rng)
        for discrete in (False, True):
            result = solve(case, discrete=discrete)
            wrench = sphere_wrench(
                case["object_position"] - case["source_positions"][result.source_index],
                result.omega_hat,
                result.dipole_strength,
                case["radius"],
                case["conductivity"],
                coefficients=COEFFICIENTS,
            )
            np.testing.assert_allclose(result.wrench, wrench, rtol=1e-9, atol=1e-15)
            cost = command_cost(case, result.source_index, result.dipole_strength, result.omega_hat)
            assert result.cost == pytest.approx(cost, rel=1e-9, abs=1e-15 * result.target_cost)
            assert result.target_cost == pytest.approx(
                weighted_target(case) @ weighted_target(case)
            )
            assert result.source_costs[result.source_index] == pytest.approx(
                result.cost, rel=1e-9, abs=1e-12 * result.target_cost
            )


def test_acceleration_policy_is_the_wrench_policy_with_transformed_weights():
    # Eq. 18 with diagonal M: sum_i w_i (a_i - f_i / M_i)^2 = sum_i (w_i / M_i^2) (M_i a_i - f_i)^2
    rng = np.random.default_rng(4)
    for _ in range(10):
        case = random_case(rng, "eq4", "acceleration")
        mass = case["mass_matrix"] if np.ndim(case["mass_matrix"]) == 1 else None
        if mass is None:
            continue
        by_acceleration = solve(case)
        by_wrench = inverse.solve(
            inverse.InverseModel(
                case["source_positions"], case["weights"] / mass**2, coefficients=COEFFICIENTS
            ),
            case["object_position"],
            mass * case["target"],
            case["radius"],
            case["conductivity"],
        )
        assert by_acceleration.cost == pytest.approx(by_wrench.cost, rel=1e-6, abs=1e-9)
        assert by_acceleration.source_index == by_wrench.source_index


def test_bounds_are_respected_and_an_unreachable_target_saturates():
    rng = np.random.default_rng(5)
    for max_dipole in (40.0, 12.5):
        for _ in range(10):
            case = random_case(rng)
            result = solve(case, max_dipole=max_dipole)
            assert 0.0 <= result.dipole_strength <= max_dipole
            assert 0.0 <= result.psi <= np.pi and -np.pi <= result.xi <= np.pi
            assert result.cost <= result.target_cost * (1 + 1e-12)
            assert result.saturated == (result.dipole_strength == max_dipole)
    # A force straight away from the only source, far beyond what it can do: full strength on
    # the axis that pushes hardest along rho.
    positions = np.array([[0.0, 0.0, -0.1], [0.3, 0.0, 0.0]])
    model = inverse.InverseModel(positions, [1, 1, 1, 0, 0, 0], active=np.array([True, False]))
    result = inverse.solve(model, np.zeros(3), [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], 0.02, 5.8e7)
    assert result.saturated and result.dipole_strength == 40.0 and result.source_index == 0
    assert result.wrench[2] > 0.0 and result.source_costs[1] == np.inf


def test_active_mask_excludes_failed_sources():
    rng = np.random.default_rng(6)
    case = random_case(rng, "eq4", "wrench", "random")
    positions = case["source_positions"]
    target = sphere_wrench(
        case["object_position"] - positions[2],
        random_unit(rng),
        30.0,
        case["radius"],
        case["conductivity"],
        coefficients=COEFFICIENTS,
    )

    def solve_with(active):
        model = inverse.InverseModel(positions, case["weights"], active=active)
        return inverse.solve(
            model, case["object_position"], target, case["radius"], case["conductivity"]
        )

    assert solve_with(None).source_index == 2
    active = np.array([True, True, False, True])
    result = solve_with(active)
    assert result.source_index != 2 and np.isinf(result.source_costs[2])
    assert result.cost > 1e-6 * result.target_cost  # the exact producer is gone
    only = np.array([False, False, False, True])
    assert solve_with(only).source_index == 3
    with pytest.raises(ValueError, match="active"):
        solve_with(np.zeros(4, dtype=bool))
    with pytest.raises(ValueError, match="active"):
        solve_with([1, 0, 1, 1])


@pytest.mark.parametrize("discrete", [False, True])
def test_zero_target_or_zero_weights_give_zero_dipole(discrete):
    rng = np.random.default_rng(7)
    for policy in ("wrench", "acceleration"):
        case = random_case(rng, "eq3", policy)
        case["target"] = np.zeros(6)
        result = solve(case, discrete=discrete)
        assert result.dipole_strength == 0.0 and result.cost == 0.0
        assert not result.saturated and np.all(np.isfinite(result.omega_hat))
        case = random_case(rng, "eq3", policy)
        case["weights"] = np.zeros(6)
        assert solve(case, discrete=discrete).dipole_strength == 0.0


def test_a_target_no_source_can_help_with_gives_zero_dipole():
    # Every source repels: a pure pull towards a single source cannot be helped by any axis.
    model = inverse.InverseModel([[0.0, 0.0, -0.1]], [1, 1, 1, 0, 0, 0])
    result = inverse.solve(model, np.zeros(3), [0.0, 0.0, -1.0, 0, 0, 0], 0.02, 5.8e7)
    assert result.dipole_strength == 0.0
    assert result.cost == pytest.approx(result.target_cost)


def test_discrete_baseline_never_beats_the_continuous_policy():
    # "Never" up to the continuous solver's stopping tolerance (1e-7 of the target cost).
    rng = np.random.default_rng(8)
    for _ in range(100):
        case = random_case(rng)
        continuous = solve(case)
        discrete = solve(case, discrete=True)
        assert continuous.cost <= discrete.cost + 1e-6 * continuous.target_cost
        # the baseline's axis sits at theta = 0, 90 or 180 degrees from rho
        if discrete.dipole_strength > 0.0:
            rho = case["object_position"] - case["source_positions"][discrete.source_index]
            cos_theta = discrete.omega_hat @ rho / np.linalg.norm(rho)
            assert min(abs(cos_theta), 1.0 - abs(cos_theta)) < 1e-9


def test_discrete_baseline_finds_its_own_optimum():
    rng = np.random.default_rng(9)
    azimuths = np.linspace(-np.pi, np.pi, 4001)
    for _ in range(30):
        case = random_case(rng)
        result = solve(case, discrete=True)
        best = np.inf
        for source, position in enumerate(case["source_positions"]):
            rho = case["object_position"] - position
            rho_hat = rho / np.linalg.norm(rho)
            first = np.cross(rho_hat, random_unit(rng))
            first /= np.linalg.norm(first)
            second = np.cross(rho_hat, first)
            axes = np.vstack(
                [
                    np.cos(azimuths)[:, None] * first + np.sin(azimuths)[:, None] * second,
                    [rho_hat, -rho_hat],
                ]
            )
            best = min(best, best_over_strength(case, source, axes).min())
        assert result.cost <= best + 1e-6 * result.target_cost


# ---------------------------------------------------------------------------------------------
# Input validation.
# ---------------------------------------------------------------------------------------------


GOOD = {
    "source_positions": equidistant_layout(4, 0.1).positions,
    "weights": np.ones(6),
    "object_position": np.array([0.01, 0.0, 0.0]),
    "desired": np.array([1e-4, 0, 0, 0, 0, 1e-6]),
    "radius": 0.02,
    "conductivity": 5.8e7,
    "mass_matrix": np.full(6, 0.3),
}
MODEL_FIELDS = ("source_positions", "weights")
CALL_ARGUMENTS = ("object_position", "desired", "radius", "conductivity")


def solve_arguments(arguments, policy="wrench", discrete=False, **model_options):
    """inverse.solve on GOOD with some entries replaced (the model built inside, so that its
    validation is exercised too)."""
    model = inverse.InverseModel(
        *[arguments[key] for key in MODEL_FIELDS],
        policy=policy,
        discrete=discrete,
        **model_options,
    )
    mass = arguments["mass_matrix"] if policy == "inverse_dynamics" else None
    return inverse.solve(model, *[arguments[key] for key in CALL_ARGUMENTS], mass)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_raise_value_error_naming_the_argument(bad):
    for name in GOOD:
        for policy in inverse.POLICIES:
            if name == "mass_matrix" and policy == "wrench":
                continue
            arguments = {key: np.array(value, dtype=float) for key, value in GOOD.items()}
            arguments[name].flat[0] = bad
            for discrete in (False, True):
                with pytest.raises(ValueError, match=name):
                    solve_arguments(arguments, policy, discrete)
    for option in ("max_dipole", "frequency_hz"):
        with pytest.raises(ValueError, match=option):
            solve_arguments(GOOD, **{option: bad})


def test_invalid_inputs_raise_value_error_naming_the_argument():
    positions = equidistant_layout(3, 0.1).positions
    cases = [
        ("radius", {"radius": -0.02}, {}),
        ("radius", {"radius": 0.0}, {}),
        ("conductivity", {"conductivity": 0.0}, {}),
        ("weights", {"weights": -np.ones(6)}, {}),
        ("weights", {"weights": np.ones(5)}, {}),
        ("desired", {"desired": np.zeros(3)}, {}),
        ("desired", {"desired": ["a"] * 6}, {}),
        ("object_position", {"object_position": np.zeros(2)}, {}),
        ("source_positions", {"source_positions": positions[:, :2]}, {}),
        ("source_positions", {"object_position": positions[0]}, {}),  # inside the sphere
        ("source_positions", {"radius": 0.2}, {}),
        ("max_dipole", {}, {"max_dipole": 0.0}),
        ("coefficients", {}, {"coefficients": "x"}),
        ("policy", {}, {"policy": "acceleration"}),
        ("planar", {}, {"planar": "yes"}),
    ]
    for name, replaced, options in cases:
        arguments = {**GOOD, "source_positions": positions, **replaced}
        with pytest.raises(ValueError, match=name):
            solve_arguments(arguments, **options)
    for mass, message in [
        (np.full(6, -1.0), "mass_matrix"),
        (np.ones(5), "mass_matrix"),
        (np.diag(np.ones(6)) + np.triu(np.ones((6, 6)), 1), "symmetric"),
        (np.diag([1.0, 1, 1, 1, 1, -1]), "positive definite"),
        (None, "mass_matrix"),
    ]:
        with pytest.raises(ValueError, match=message):
            solve_arguments(dict(GOOD, mass_matrix=mass), "inverse_dynamics")
    # the wrench policy takes no mass matrix, and a model is required
    model = inverse.InverseModel(GOOD["source_positions"], GOOD["weights"])
    with pytest.raises(ValueError, match="mass_matrix"):
        inverse.solve(model, *[GOOD[key] for key in CALL_ARGUMENTS], GOOD["mass_matrix"])
    with pytest.raises(ValueError, match="model"):
        inverse.solve(None, *[GOOD[key] for key in CALL_ARGUMENTS])


def test_model_is_frozen_and_planar_weighs_the_plane_only():
    rng = np.random.default_rng(12)
    case = random_case(rng, "tank", "wrench", "random")
    weights = np.ones(6)
    model = inverse.InverseModel(case["source_positions"], weights, planar=True)
    np.testing.assert_array_equal(model.weights, [1, 1, 0, 0, 0, 1])
    with pytest.raises(ValueError):  # read-only copies
        model.weights[0] = 2.0
    weights[0] = 5.0  # the caller's array is not referenced
    assert model.weights[0] == 1.0
    caller = np.ones(6)
    inverse.InverseModel(case["source_positions"], caller).weights  # noqa: B018
    caller[0] = 2.0  # and stays writable
    with pytest.raises(AttributeError):
        model.max_dipole = 1.0
    # planar: the object's z is taken as 0 (the water surface) and only fx, fy, tau_z count
    lifted = case["object_position"] + [0.0, 0.0, 0.004]
    planar = inverse.solve(model, lifted, case["target"], case["radius"], case["conductivity"])
    flat_model = inverse.InverseModel(case["source_positions"], [1, 1, 0, 0, 0, 1])
    flat = inverse.solve(
        flat_model, case["object_position"], case["target"], case["radius"], case["conductivity"]
    )
    assert planar.cost == pytest.approx(flat.cost, rel=1e-12)
    assert planar.source_index == flat.source_index
    np.testing.assert_allclose(planar.wrench, flat.wrench, rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# Quality against the independent dense reference.
# ---------------------------------------------------------------------------------------------


@functools.cache
def quality_cases():
    """200 random states (every layout x policy x (un)reachable) with their reference optima."""
    rng = np.random.default_rng(2024)
    cases = []
    for index in range(200):
        case = random_case(
            rng,
            layout=LAYOUTS[index % len(LAYOUTS)],
            policy=("wrench", "acceleration")[(index // len(LAYOUTS)) % 2],
        )
        cases.append((case, reference_optimum(case)))
    return tuple(cases)


@pytest.mark.slow
def test_quality_against_dense_reference():
    """>= 99% of random states within 1e-4 ||Q^1/2 y||^2 of the global optimum."""
    gaps, covered = [], set()
    for case, reference in quality_cases():
        covered.add((case["layout"], case["policy"], case["kind"] == "reachable"))
        result = solve(case)
        gaps.append((result.cost - reference) / result.target_cost)
    gaps = np.array(gaps)
    assert len(covered) == 2 * 2 * len(LAYOUTS)  # every layout x policy x (un)reachable
    assert np.mean(gaps <= 1e-4) >= 0.99, np.sort(gaps)[-5:]
    # and the reference is a genuine optimum: the solver does not beat it by more than noise
    assert np.mean(gaps < -1e-4) <= 0.01


# ---------------------------------------------------------------------------------------------
# The compiled kernel.
# ---------------------------------------------------------------------------------------------


def test_import_does_not_compile():
    # numba is imported, and the kernel compiled or loaded, on the first solve, not at import.
    code = "import sys, eddy_drake.control.inverse; assert 'numba' not in sys.modules, 'numba imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("discrete", [False, True])
def test_a_hand_picked_command_comes_back(discrete):
    # A reachable target from a hand-picked command: source 1 of a tetrahedron at m = 30 with the
    # axis along x; it comes back at (nearly) zero cost, for the discrete model too, because the
    # axis is at theta = 90 degrees from rho (object at the centre, rho = -P_1).
    positions = equidistant_layout(4, 0.1).positions
    rho = -positions[1]
    axis = np.cross(rho, [0.0, 0.0, 1.0])
    axis = axis / np.linalg.norm(axis)
    target = sphere_wrench(rho, axis, 30.0, 0.02, 5.8e7, coefficients=COEFFICIENTS)
    model = inverse.InverseModel(positions, np.ones(6), discrete=discrete)
    result = inverse.solve(model, np.zeros(3), target, 0.02, 5.8e7)
    assert result.cost <= 1e-6 * result.target_cost
    assert result.source_index == 1
    assert result.dipole_strength == pytest.approx(30.0, rel=1e-3)
    assert abs(result.omega_hat @ axis) == pytest.approx(1.0, abs=1e-3)


KERNEL_RUN = """
import json, sys
import numpy as np
from eddy_drake.control import inverse
from eddy_drake.physics.sources import equidistant_layout, tank_layout
rng = np.random.default_rng(3)
rows = []
for discrete in (False, True):
    for positions in (equidistant_layout(5, 0.1).positions, tank_layout().positions):
        model = inverse.InverseModel(positions, rng.uniform(0.5, 2.0, 6), discrete=discrete)
        for _ in range(5):
            target = rng.normal(size=6) * [1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6]
            result = inverse.solve(model, [0.01, -0.02, 0.0], target, 0.02, 5.8e7)
            rows.append([result.source_index, result.cost, result.target_cost])
print(json.dumps({"origin": inverse.kernel_origin, "numba": "numba" in sys.modules, "rows": rows}))
"""


def run_kernel(**variables):
    environment = dict(os.environ, **variables)
    output = subprocess.run(
        [sys.executable, "-c", KERNEL_RUN],
        env=environment,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(output.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_ahead_of_time_module_is_used_where_built_and_agrees_with_the_jit():
    # setup.py builds eddy_drake.control._inverse_aot at install; in a plain checkout there is none
    # (and a build whose digest record does not match is not used): both runs below use the JIT.
    # Either way the default must equal the forced JIT.
    path = inverse.aot_extension_path()
    built = [path] if path is not None and inverse.aot_extension_problem(path) is None else []
    default = run_kernel()
    jit = run_kernel(EDDY_DRAKE_INVERSE_KERNEL="jit")
    assert jit["origin"] == "jit" and jit["numba"]
    if built:
        assert default["origin"] == "ahead-of-time", built
        assert not default["numba"]  # the built module needs no numba at run time
    else:
        assert default["origin"] == "jit"
    # The same source code, but the ahead-of-time build targets generic x86-64 and the JIT this
    # CPU: the grid's vectorised sums may round differently, so the two agree to the stopping
    # tolerance (1e-7 of the target cost), not to the last bit.
    default_rows, jit_rows = np.array(default["rows"]), np.array(jit["rows"])
    np.testing.assert_array_equal(default_rows[:, 0], jit_rows[:, 0])
    assert np.all(np.abs(default_rows[:, 1] - jit_rows[:, 1]) <= 1e-6 * jit_rows[:, 2])


def test_a_stale_ahead_of_time_module_is_not_used(monkeypatch):
    import eddy_drake.control

    stale = types.ModuleType("eddy_drake.control._inverse_aot")
    stale.source_digest = lambda: inverse.kernel_source_digest() ^ 1
    stale.solve = None
    monkeypatch.setitem(sys.modules, "eddy_drake.control._inverse_aot", stale)
    monkeypatch.setattr(eddy_drake.control, "_inverse_aot", stale, raising=False)
    monkeypatch.setattr(inverse, "_KERNEL", None)
    monkeypatch.setattr(inverse, "kernel_origin", None)
    # The decision is under test, not numba's compile of the fallback (the slow test above runs
    # the compiled JIT against the default): a stand-in keeps this test free of a cold compile.
    from eddy_drake.control import inverse_kernels

    compiled = object()
    monkeypatch.setattr(inverse_kernels, "jit_solve", lambda: compiled)
    with pytest.warns(RuntimeWarning, match="another version of inverse_kernels.py"):
        kernel = inverse._kernel()
    assert inverse.kernel_origin == "jit" and kernel is compiled
    monkeypatch.setenv("EDDY_DRAKE_INVERSE_KERNEL", "fortran")
    monkeypatch.setattr(inverse, "_KERNEL", None)
    with pytest.raises(ValueError, match="EDDY_DRAKE_INVERSE_KERNEL"):
        inverse._kernel()
