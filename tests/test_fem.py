"""FEM conductors (NGSolve) on a coarse mesh, against independent numbers.

* the harmonic basis and the dipole expansion against the analytic dipole field (numpy);
* the L = 1 response of a copper sphere against the analytic polarizability (physics_model);
* the multipole expansion (L = 3) against a direct FEM solve in the dipole's actual field;
* Maxwell stress on a shell in air against J x B (nonmagnetic: they must agree);
* the Joule loss against the torque of a rotating uniform field (energy balance);
* a permeable (iron) sphere against the analytic magnetisable-sphere force.
"""

import numpy as np
import pytest

from eddy_drake import fem, physics_model

ng = pytest.importorskip("ngsolve")

RADIUS = 0.02
COPPER = 5.8e7


def test_harmonic_basis_is_orthonormal_and_harmonic():
    points, weights = fem.sphere_quadrature()
    for n in range(1, 6):
        basis = fem.harmonic_basis(n)
        values = fem._monomial_values(n, points) @ basis.T
        gram = values.T @ (weights[:, None] * values)
        np.testing.assert_allclose(gram, np.eye(2 * n + 1), atol=1e-10)
        # Harmonic: the Laplacian by central differences vanishes at a random point.
        x = np.array([[0.3, -0.2, 0.5]])
        step = 1e-3
        lap = -6.0 * fem._monomial_values(n, x) @ basis.T
        for axis in range(3):
            for sign in (1.0, -1.0):
                shifted = x.copy()
                shifted[0, axis] += sign * step
                lap += fem._monomial_values(n, shifted) @ basis.T
        # Difference truncation ~ step^2 f''''; a non-harmonic polynomial would give O(n^2).
        np.testing.assert_allclose(lap / step**2, 0.0, atol=1e-3)


def test_dipole_expansion_reproduces_the_dipole_field():
    rng = np.random.default_rng(1)
    sources = np.array([[0.12, -0.05, -0.08], [-0.1, 0.1, 0.03]])
    phasors = rng.normal(size=(2, 3)) + 1j * rng.normal(size=(2, 3))
    scale = 0.03
    c = fem.dipole_coefficients(sources, phasors, 14, scale)
    points = rng.uniform(-0.025, 0.025, size=(20, 3))
    expanded = np.einsum("pla,l->pa", fem.basis_fields(points, 14, scale), c)
    exact = np.zeros((20, 3), dtype=complex)
    for s, m in zip(sources, phasors, strict=True):
        for part, unit in ((m.real, 1.0), (m.imag, 1j)):
            b, _ = physics_model.dipole_field_and_gradient(part, points - s)
            exact += unit * b
    np.testing.assert_allclose(expanded, exact, rtol=0, atol=1e-8 * np.abs(exact).max())


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    """A coarse copper sphere: the solver and its L = 3 response, also stored in a cache dir."""
    solver = fem.Solver({"kind": "sphere", "radius": RADIUS}, COPPER, 15.0, fem.COARSE_MESH)
    result = solver.response(3)
    cache = tmp_path_factory.mktemp("fem_cache")
    key = fem._cache_key(solver.shape, COPPER, 15.0, 3, fem.COARSE_MESH)
    fem.save_response(cache / f"{key}.npz", result)
    return solver, result, cache


def _source(rho_over_r):
    rho = np.array([rho_over_r * RADIUS, 0.0, 0.0])  # sphere at the origin, source at -rho
    omega_hat = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    return rho, omega_hat, -rho[None, :], fem.phasors_from_rotating(omega_hat, 40.0)


def test_dipole_order_equals_the_analytic_polarizability(sphere):
    _, result, _ = sphere
    rho, omega_hat, sources, phasors = _source(6.0)
    ours = result.truncated(1).wrench(np.zeros(3), np.eye(3), sources, phasors)
    analytic = physics_model.sphere_wrench(rho, omega_hat, 40.0, RADIUS, COPPER)
    scale = np.abs(analytic).max()
    np.testing.assert_allclose(ours[:3], analytic[:3], atol=0.02 * np.abs(analytic[:3]).max())
    np.testing.assert_allclose(ours[3:], analytic[3:], atol=0.02 * np.abs(analytic[3:]).max())
    assert scale > 0


def test_expansion_converges_to_the_direct_solve(sphere):
    solver, result, _ = sphere
    _, _, sources, phasors = _source(3.0)
    direct = solver.direct_wrench(sources, phasors)
    errors = []
    for degree in (1, 2, 3):
        w = result.truncated(degree).wrench(np.zeros(3), np.eye(3), sources, phasors)
        errors.append(np.linalg.norm(w[:3] - direct[:3]) / np.linalg.norm(direct[:3]))
    assert errors[0] > 0.05  # the dipole order misses the near field at rho = 3 r
    assert errors[2] < 0.02
    assert errors[2] < errors[1] < errors[0]


def test_maxwell_stress_agrees_with_lorentz_force(sphere):
    solver, _, _ = sphere
    _, _, sources, phasors = _source(4.0)
    lorentz = solver.direct_wrench(sources, phasors, stress=False)
    stress = solver.direct_wrench(sources, phasors, stress=True)
    np.testing.assert_allclose(stress[:3], lorentz[:3], atol=0.01 * np.abs(lorentz[:3]).max())
    np.testing.assert_allclose(stress[3:], lorentz[3:], atol=0.01 * np.abs(lorentz[3:]).max())


def test_energy_balance_in_a_rotating_uniform_field(sphere):
    # A uniform field rotating at w about z drags the body: Joule loss = tau_z w.
    _, result, _ = sphere
    uniform = fem.basis_fields(np.zeros((1, 3)), 1, result.scale)[0]  # (3 basis, 3)
    field = 1e-3 * np.array([1.0, -1j, 0.0])
    c = np.zeros(fem.basis_size(4), dtype=complex)
    c[:3] = np.linalg.solve(uniform.T.astype(complex), field)
    torque = result.wrench_from_coefficients(c)[3:]
    loss = result.joule_loss(c)
    omega = 2 * np.pi * 15.0
    assert torque[2] > 0
    assert loss == pytest.approx(torque[2] * omega, rel=0.01)
    np.testing.assert_allclose(
        result.wrench_from_coefficients(c)[:3], 0.0, atol=1e-3 * torque[2] / RADIUS
    )


def test_object_wrench_uses_the_cache_and_rotates(sphere, monkeypatch):
    _, result, cache = sphere
    monkeypatch.setenv("EDDY_DRAKE_FEM_CACHE", str(cache))

    def no_solver(*args, **kwargs):
        raise AssertionError("the cached response should have been used")

    monkeypatch.setattr(fem, "Solver", no_solver)
    _, _, sources, phasors = _source(4.0)
    position = np.array([0.01, -0.02, 0.005])
    shape = {"kind": "sphere", "radius": RADIUS}
    kwargs = dict(degree=3, mesh=fem.COARSE_MESH)
    here = fem.object_wrench(
        shape, COPPER, position, [1, 0, 0, 0], sources + position, phasors, **kwargs
    )
    np.testing.assert_allclose(
        here, result.wrench(np.zeros(3), np.eye(3), sources, phasors), rtol=1e-9
    )
    # A body rotated by 90 deg about z with the sources rotated along: the wrench rotates.
    q = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    turned = fem.object_wrench(
        shape, COPPER, position, q, sources @ rz.T + position, phasors @ rz.T, **kwargs
    )
    np.testing.assert_allclose(turned[:3], rz @ here[:3], atol=1e-9 * np.abs(here).max())
    np.testing.assert_allclose(turned[3:], rz @ here[3:], atol=1e-9 * np.abs(here).max())
    with pytest.raises(ValueError, match="conductivity"):
        fem.object_wrench(shape, -1.0, position, [1, 0, 0, 0], sources, phasors)


@pytest.mark.slow  # its own mesh and factorisation (tens of seconds on a loaded machine)
def test_iron_sphere_force_matches_the_magnetisable_sphere():
    # A non-conducting permeable sphere (the insert) next to a tiny weak conductor: the Maxwell
    # stress gives the force on the magnetisation, F = alpha/(4 mu0) grad |B|^2,
    # alpha = 4 pi a^3 (mu_r - 1)/(mu_r + 2).
    a, mu_r = 0.01, 50.0
    shape = {
        "kind": "union",
        "parts": [{"shape": {"kind": "sphere", "radius": 0.002}, "offset": [0.0, 0.0, 0.016]}],
        "inserts": [{"shape": {"kind": "sphere", "radius": a}, "mu_r": mu_r}],
    }
    mesh = fem.MeshParameters(order=2, body_h=0.3, feature_h=3.0, air_h=2.5, box=5.0, curve=2)
    solver = fem.Solver(shape, 1.0, 15.0, mesh)
    source = np.array([[-0.1, 0.0, 0.0]])  # rho = 10 a: higher multipoles ~ 2 %
    moment = np.array([[40.0, 0.0, 0.0]], dtype=complex)
    force = solver.direct_wrench(source, moment)[:3]
    alpha = 4 * np.pi * a**3 * (mu_r - 1) / (mu_r + 2)

    def b2(x):
        b, _ = physics_model.dipole_field_and_gradient(moment[0].real, x - source[0])
        return b @ b

    h = 1e-4
    grad = np.array([(b2(h * e) - b2(-h * e)) / (2 * h) for e in np.eye(3)])
    expected = alpha / (4 * fem.MU0) * grad
    assert force[0] < 0  # attracted towards the source
    np.testing.assert_allclose(force, expected, atol=0.05 * np.abs(expected).max())
