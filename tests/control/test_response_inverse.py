"""The known-shape wrench model (FEM response as Hermitian forms) and its one-source inverse.

Independent references: the FEM world's own wrench (``fem.WorldObject.wrench``: the field fitted at
the response's points, the forms applied to the fit) for random phasors and for rotating dipoles
(``fem.phasors_from_rotating``); the sphere's multipole solution (``exact.phasor_wrench_matrices``)
for an FEM sphere; a hand-made one-source form whose optimum is known; and a dense brute-force
search over rotation axes (the dipole strength in closed form per axis) for the global optimum.
"""

import numpy as np
import pytest

from eddy_drake.common import rotations
from eddy_drake.control import inverse, response_inverse
from eddy_drake.physics import exact, fem, response_wrench
from eddy_drake.physics.sources import tank_layout

SOURCES = tank_layout().positions
WEIGHTS = np.array([1.0, 1.0, 1.0, 100.0, 100.0, 100.0])


@pytest.fixture(scope="module", params=["aluminum_structure", "aluminum_box_iron_40g"])
def library_world(request):
    """(WorldObject, ResponseWrenchModel) of a shipped library response (the frame's closed loop,
    the box with its iron insert)."""
    world = fem.WorldObject(*fem.library_conductor(request.param), name=request.param)
    model = response_wrench.ResponseWrenchModel(world.response_at(15.0), SOURCES)
    return world, model


def random_pose(rng):
    quaternion = rng.normal(size=4)
    rotation = rotations.quaternion_to_matrix(quaternion / np.linalg.norm(quaternion))
    return np.append(rng.uniform(-0.04, 0.04, 2), 0.0), rotation


def test_forms_reproduce_the_fem_world_for_random_phasors(library_world):
    world, model = library_world
    rng = np.random.default_rng(0)
    for _ in range(4):
        position, rotation = random_pose(rng)
        matrices = model.wrench_matrices(position, rotation)
        assert np.allclose(matrices, np.conj(np.swapaxes(matrices, -1, -2)), atol=0.0, rtol=0.0)
        phasors = 40.0 * (rng.normal(size=(4, 3)) + 1j * rng.normal(size=(4, 3)))
        expected = world.wrench(position, rotation, SOURCES, phasors, 15.0)
        stacked = phasors.reshape(-1)
        got = np.real(np.einsum("a,kab,b->k", stacked.conj(), matrices, stacked))
        # The world's kernel stores its arrays in float32 (sums in float32 lanes): 1e-5 of the
        # largest component leaves room for a CPU with fewer lanes (more terms in each sum).
        assert np.allclose(got, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())


def test_single_precision_forms_are_the_double_ones_to_float32_rounding(library_world):
    world, model = library_world
    single = response_wrench.ResponseWrenchModel(world.response_at(15.0), SOURCES, True)
    position, rotation = random_pose(np.random.default_rng(5))
    double = model.wrench_matrices(position, rotation)
    error = np.abs(single.wrench_matrices(position, rotation) - double).max()
    assert error <= 1e-5 * np.abs(double).max()


def test_source_blocks_are_the_diagonal_blocks(library_world):
    _, model = library_world
    position, rotation = random_pose(np.random.default_rng(1))
    matrices = model.wrench_matrices(position, rotation)
    blocks = model.source_blocks(position, rotation)
    for i in range(4):
        diagonal = matrices[:, 3 * i : 3 * i + 3, 3 * i : 3 * i + 3]
        assert np.allclose(blocks[i], diagonal, rtol=1e-12, atol=1e-12 * np.abs(diagonal).max())


@pytest.mark.parametrize("path", ["from the blocks", "compiled at the pose"])
def test_rotating_forms_give_the_rotating_dipoles_wrench(library_world, path):
    # g(w) = tr S - w^T S w - 2 a . w with A x = a x x: the sign of the a term is what this checks
    # (a dipole turning the other way, -w, flips only that term).
    world, model = library_world
    rng = np.random.default_rng(2)
    position, rotation = random_pose(rng)
    if path == "from the blocks":
        quadratic, linear = response_wrench.rotating_forms(model.source_blocks(position, rotation))
    else:
        quadratic, linear = model.rotating_forms(position, rotation)
    for i in range(4):
        for sign in (1.0, -1.0):
            axis = sign * np.array([0.3, -0.5, 0.81])
            axis /= np.linalg.norm(axis)
            strength = 35.0
            phasor = fem.phasors_from_rotating(axis, strength)
            expected = world.wrench(position, rotation, SOURCES[i : i + 1], phasor, 15.0)
            got = strength**2 * (
                np.einsum("a,kab,b->k", axis, quadratic[i], axis) + linear[i] @ axis
            )
            # float32 kernel arrays in the world (above)
            assert np.allclose(got, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())


@pytest.mark.slow  # a coarse FEM sphere (NGSolve, tens of seconds)
def test_fem_sphere_forms_agree_with_the_exact_sphere():
    pytest.importorskip("ngsolve")
    radius, copper = 0.02, 5.8e7
    response = fem.response(
        {"kind": "sphere", "radius": radius}, copper, degree=4, mesh=fem.COARSE_MESH, cache=False
    )
    model = response_wrench.ResponseWrenchModel(response, SOURCES)
    position = np.array([0.01, -0.02, 0.0])
    quaternion = np.array([0.9, 0.1, -0.3, 0.2])  # a sphere's forms do not depend on its turn
    rotation = rotations.quaternion_to_matrix(quaternion / np.linalg.norm(quaternion))
    got = model.wrench_matrices(position, rotation)
    expected = exact.phasor_wrench_matrices(position, SOURCES, radius, copper)
    for k in range(6):
        error = np.linalg.norm(got[k] - expected[k]) / np.linalg.norm(expected[k])
        assert error < SPHERE_TOLERANCE, (k, error)


#: The coarse FEM sphere's relative error in the forms (mesh and degree 4 fit).
SPHERE_TOLERANCE = 0.02


def single_form(strength_per_axis):
    """One source whose wrench per m^2 is fx = c (e_x . w): a linear form, optimum w = e_x."""
    quadratic = np.zeros((1, 6, 3, 3))
    linear = np.zeros((1, 6, 3))
    linear[0, 0, 0] = strength_per_axis
    return quadratic, linear


def test_hand_made_form_closed_form_strength_and_saturation():
    source = np.array([[0.1, 0.0, 0.0]])
    model = inverse.InverseModel(source, WEIGHTS, policy="wrench", max_dipole=50.0)
    quadratic, linear = single_form(2e-6)  # fx = 2e-6 m^2 N at w = e_x
    # Reachable: any axis with e_x . w > 1e-3 / (2e-6 m_max^2) meets it (m in closed form).
    reachable = response_inverse.solve(model, quadratic, linear, [1e-3, 0, 0, 0, 0, 0])
    strength_needed = reachable.dipole_strength**2 * 2e-6 * reachable.omega_hat[0]
    assert strength_needed == pytest.approx(1e-3, rel=1e-9)
    np.testing.assert_allclose(reachable.wrench, [1e-3, 0, 0, 0, 0, 0], atol=1e-12)
    assert reachable.cost == pytest.approx(0.0, abs=1e-15)
    assert not reachable.saturated
    # Beyond reach: the one best command, the reversed axis at m_max.
    beyond = response_inverse.solve(model, quadratic, linear, [-1e-2, 0, 0, 0, 0, 0])
    assert np.allclose(beyond.omega_hat, [-1.0, 0.0, 0.0], atol=1e-6)  # the reversed rotation
    assert beyond.saturated and beyond.dipole_strength == pytest.approx(50.0)
    assert beyond.cost == pytest.approx((1e-2 - 2500 * 2e-6) ** 2, rel=1e-9)
    assert beyond.psi == pytest.approx(np.pi / 2) and abs(beyond.xi) == pytest.approx(np.pi)


def test_inactive_sources_are_never_chosen(library_world):
    _, model = library_world
    position, rotation = random_pose(np.random.default_rng(3))
    quadratic, linear = response_wrench.rotating_forms(model.source_blocks(position, rotation))
    mask = np.array([False, True, False, True])
    masked = inverse.InverseModel(SOURCES, WEIGHTS, policy="wrench", active=mask)
    for k in range(6):
        result = response_inverse.solve(masked, quadratic, linear, 1e-4 * np.eye(6)[k])
        assert mask[result.source_index]


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
@pytest.mark.parametrize("policy", ["wrench", "inverse_dynamics"])
def test_solver_reaches_the_dense_search_optimum(library_world, policy):
    world, model = library_world
    rng = np.random.default_rng(4)
    dense = inverse.fibonacci_sphere(60000)
    controller = inverse.InverseModel(SOURCES, WEIGHTS, policy=policy, max_dipole=60.0)
    mass = np.array([0.3, 0.3, 0.3, 5e-4, 5e-4, 8e-4]) if policy == "inverse_dynamics" else None
    for _ in range(12):
        position, rotation = random_pose(rng)
        quadratic, linear = response_wrench.rotating_forms(model.source_blocks(position, rotation))
        # Targets around what the sources can do (reachable, saturated and far beyond).
        typical = 3600.0 * np.abs(linear).max() + 3600.0 * np.abs(quadratic).max()
        desired = rng.normal(size=6) * np.r_[1.0, 1.0, 1.0, 0.05, 0.05, 0.05] * typical
        desired *= rng.choice([0.05, 0.5, 5.0])
        if mass is not None:
            desired /= mass  # the acceleration of such a wrench
        result = response_inverse.solve(controller, quadratic, linear, desired, mass)
        sq, sb, unit, norm, transform = response_inverse.scaled_forms(
            controller, quadratic, linear, desired, mass
        )
        reference = response_inverse.dense_search_cost(sq, sb, unit, dense)
        assert result.cost / norm**2 <= reference + 1e-9
        # The command's cost in the FEM world itself (the rotating dipole the driver makes).
        phasor = fem.phasors_from_rotating(result.omega_hat, result.dipole_strength)
        source = result.source_index
        applied = world.wrench(position, rotation, SOURCES[source : source + 1], phasor, 15.0)
        residual = np.sqrt(WEIGHTS) * desired - transform @ applied
        # The world's wrench holds to 1e-5 of its size (float32 kernel arrays, above): the cost
        # |r|^2 moves by at most 2 |r| |T dw|, within 2e-5 norm^2.
        assert residual @ residual == pytest.approx(result.cost, rel=1e-8, abs=2e-5 * norm**2)
        assert 0.0 <= result.dipole_strength <= 60.0


def test_grid_costs_are_the_reduced_cost_at_each_direction():
    """The grid step's matrix product against g(w) = w^T Q w + b . w evaluated per direction."""
    from eddy_drake.control import response_kernels

    rng = np.random.default_rng(11)
    quadratic = rng.normal(size=(3, 6, 3, 3))
    linear = rng.normal(size=(3, 6, 3))
    target = rng.normal(size=6)
    target /= np.linalg.norm(target)
    grid = inverse.fibonacci_sphere(200)
    costs = response_kernels.grid_costs(
        quadratic, linear, target, response_inverse.grid_features(grid)
    )
    g = np.einsum("ga,jkab,gb->jgk", grid, quadratic, grid) + np.einsum("jka,ga->jgk", linear, grid)
    p, q = g @ target, np.sum(g * g, axis=-1)
    s = np.clip(p / q, 0.0, 1.0)
    np.testing.assert_allclose(costs, 1.0 - 2.0 * s * p + s * s * q, rtol=1e-12, atol=1e-12)


def test_scaled_forms_take_a_diagonal_mass_as_vector_or_matrix(library_world):
    _, model = library_world
    position, rotation = random_pose(np.random.default_rng(5))
    quadratic, linear = model.rotating_forms(position, rotation)
    controller = inverse.InverseModel(SOURCES, WEIGHTS, policy="inverse_dynamics", max_dipole=60.0)
    mass = np.array([0.3, 0.3, 0.3, 5e-4, 5e-4, 8e-4])
    desired = np.array([1e-4, -2e-4, 0.0, 1e-3, 0.0, -2e-3])
    vector = response_inverse.scaled_forms(controller, quadratic, linear, desired, mass)
    matrix = response_inverse.scaled_forms(controller, quadratic, linear, desired, np.diag(mass))
    for a, b in zip(vector, matrix, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0.0)
    # By hand: G = (m_max^2 / |y|) Q^1/2 M^-1 g on the first source's force x.
    y = np.sqrt(WEIGHTS) * desired
    expected = 60.0**2 / np.linalg.norm(y) * 1.0 / 0.3 * quadratic[0, 0]
    np.testing.assert_allclose(vector[0][0, 0], expected, rtol=1e-12)
