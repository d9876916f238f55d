"""FEM conductors (NGSolve) on a coarse mesh, against independent numbers.

* the harmonic basis; the least-squares fit reproducing a basis field exactly and the analytic
  dipole field (numpy);
* the degree-2 response of a copper sphere against the analytic polarizability (physics_model);
* the fitted response against a direct FEM solve in the dipole's actual field, for a sphere and
  for a two-piece union with the source inside its bounding sphere (where a single-centre
  expansion about the body origin cannot converge);
* Maxwell stress on a shell in air against J x B (nonmagnetic: they must agree);
* the Joule loss against the torque of a rotating uniform field (energy balance);
* a permeable (iron) sphere against the analytic magnetisable-sphere force (Kelvin force and
  Maxwell stress).
"""

import numpy as np
import pytest

from eddy_drake.physics import fem, physics_model, shapes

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


def _fit_only(shape, degree):
    """A Response with no FEM forms: only its fit (points and modes) is used."""
    scale = shapes.bounding_radius(shape)
    points = fem.fit_points(shape, fem.fit_count(degree))
    modes = fem.fit_modes(points, degree, scale)
    k = modes.shape[1]
    zero = np.zeros((3, k, k))
    return fem.Response(zero, zero, zero[0], degree, scale, 15.0, {}, points, modes)


@pytest.mark.slow
def test_fit_reproduces_a_basis_field_and_the_dipole_field():
    shape = {"kind": "box", "size": [0.04, 0.03, 0.02]}
    fit = _fit_only(shape, 8)
    assert np.all(shapes.contains(shape, fit.fit_points))
    rng = np.random.default_rng(1)
    # Any combination of basis fields is fitted exactly (zero residual, the same field elsewhere).
    c = rng.normal(size=fem.basis_size(8)) + 1j * rng.normal(size=fem.basis_size(8))
    sampled = np.einsum("pla,l->pa", fem.basis_fields(fit.fit_points, 8, fit.scale), c)
    d, residual = fit.fit(sampled)
    assert residual < 1e-6
    elsewhere = rng.uniform(-0.01, 0.01, size=(30, 3))
    rebuilt = np.einsum("pla,lk,k->pa", fem.basis_fields(elsewhere, 8, fit.scale), fit.modes, d)
    expected = np.einsum("pla,l->pa", fem.basis_fields(elsewhere, 8, fit.scale), c)
    np.testing.assert_allclose(rebuilt, expected, atol=1e-8 * np.abs(expected).max())
    # A dipole's field (physics_model's analytic formula) 6 cm away: fitted to its residual.
    source = np.array([[0.06, 0.01, -0.02]])
    phasor = fem.phasors_from_rotating([0.2, 0.3, 1.0], 40.0)
    b, _ = fem.dipole_fields(fit.fit_points, source, phasor)
    reference = np.zeros_like(b)
    for part, unit in ((phasor[0].real, 1.0), (phasor[0].imag, 1j)):
        field, _ = physics_model.dipole_field_and_gradient(part, fit.fit_points - source[0])
        reference += unit * field
    np.testing.assert_allclose(b, reference, rtol=1e-12, atol=1e-20)
    d, residual = fit.fit(b)
    assert residual < 1e-3
    rebuilt = np.einsum("pla,lk,k->pa", fem.basis_fields(elsewhere, 8, fit.scale), fit.modes, d)
    truth, _ = fem.dipole_fields(elsewhere, source, phasor)
    assert np.linalg.norm(rebuilt - truth) < 5e-3 * np.linalg.norm(truth)


def test_dipole_field_gradient_matches_finite_differences():
    source = np.array([[0.05, -0.02, 0.03]])
    phasor = np.array([[1.0 + 0.5j, -2.0, 0.3j]])
    x = np.array([[0.001, 0.002, -0.003]])
    _, _, grad = fem.dipole_fields(x, source, phasor, gradient=True)
    h = 1e-6
    for j in range(3):
        step = np.zeros((1, 3))
        step[0, j] = h
        plus, _ = fem.dipole_fields(x + step, source, phasor)
        minus, _ = fem.dipole_fields(x - step, source, phasor)
        np.testing.assert_allclose(grad[0, :, j], (plus - minus)[0] / (2 * h), rtol=1e-6)
    # The basis gradients likewise.
    g = fem.basis_gradients(x, 5, 0.03)
    for j in range(3):
        step = np.zeros((1, 3))
        step[0, j] = h
        diff = (fem.basis_fields(x + step, 5, 0.03) - fem.basis_fields(x - step, 5, 0.03)) / (2 * h)
        np.testing.assert_allclose(g[0, :, :, j], diff[0], atol=1e-6 * np.abs(diff).max())


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    """A coarse copper sphere: the solver and its L = 3 response, also stored in a cache dir."""
    solver = fem.Solver({"kind": "sphere", "radius": RADIUS}, COPPER, 15.0, fem.COARSE_MESH)
    forms = solver.basis_forms(4)
    result = solver.response(3, forms=forms)
    cache = tmp_path_factory.mktemp("fem_cache")
    key = fem._cache_key(solver.shape, COPPER, 15.0, 3, fem.COARSE_MESH)
    fem.save_response(cache / f"{key}.npz", result)
    responses = {degree: solver.response(degree, forms=forms) for degree in (2, 3, 4)}
    return solver, fem.load_response(cache / f"{key}.npz"), cache, responses


def _source(rho_over_r):
    rho = np.array([rho_over_r * RADIUS, 0.0, 0.0])  # sphere at the origin, source at -rho
    omega_hat = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    return rho, omega_hat, -rho[None, :], fem.phasors_from_rotating(omega_hat, 40.0)


@pytest.mark.slow
def test_dipole_order_equals_the_analytic_polarizability(sphere):
    # Degree 2 (a uniform field and its gradient) is the induced-dipole model's field; the fit
    # averages the field over the sphere rather than taking it at the centre (a relative
    # (r / rho)^2 difference): far away (rho = 20 r) they agree.
    _, _, _, responses = sphere
    rho, omega_hat, sources, phasors = _source(20.0)
    ours = responses[2].wrench(np.zeros(3), np.eye(3), sources, phasors)
    analytic = physics_model.sphere_wrench(rho, omega_hat, 40.0, RADIUS, COPPER)
    scale = np.abs(analytic).max()
    np.testing.assert_allclose(ours[:3], analytic[:3], atol=0.02 * np.abs(analytic[:3]).max())
    np.testing.assert_allclose(ours[3:], analytic[3:], atol=0.02 * np.abs(analytic[3:]).max())
    assert scale > 0


@pytest.mark.slow  # the coarse sphere's solve and three responses (the module fixture)
def test_fit_converges_to_the_direct_solve(sphere):
    solver, _, _, responses = sphere
    _, _, sources, phasors = _source(3.0)
    direct = solver.direct_wrench(sources, phasors)
    errors, residuals = [], []
    for degree in (2, 3, 4):
        w, residual = responses[degree].body_wrench(sources, phasors)
        errors.append(np.linalg.norm(w[:3] - direct[:3]) / np.linalg.norm(direct[:3]))
        residuals.append(residual)
    assert errors[0] > 0.05  # the dipole order misses the near field at rho = 3 r
    assert errors[2] < 0.02
    assert errors[2] < errors[1] < errors[0]
    assert residuals[2] < residuals[1] < residuals[0]
    # The stored (float32) file gives the same wrench as the freshly computed response.
    _, stored, _, _ = sphere
    np.testing.assert_allclose(
        stored.body_wrench(sources, phasors)[0],
        responses[3].body_wrench(sources, phasors)[0],
        rtol=1e-5,
        atol=1e-5 * np.abs(direct).max(),
    )


@pytest.mark.slow
def test_two_piece_union_fits_where_a_single_centre_expansion_cannot():
    # Two 12 mm cubes 50 mm apart (isolated); the source sits between them, 31 mm from the body
    # origin, inside the bounding sphere (35 mm): a harmonic series about the origin diverges
    # there, the least-squares fit over the two pieces does not care.
    cube = {"kind": "box", "size": [0.012, 0.012, 0.012]}
    shape = {
        "kind": "union",
        "parts": [
            {"shape": cube, "offset": [-0.025, 0.0, 0.0]},
            {"shape": cube, "offset": [0.025, 0.0, 0.0]},
        ],
    }
    source = np.array([[0.008, 0.03, 0.0]])
    assert np.linalg.norm(source) < shapes.bounding_radius(shape)
    solver = fem.Solver(shape, COPPER, 15.0, fem.COARSE_MESH)
    forms = solver.basis_forms(6)
    coarse, result = solver.response(4, forms=forms), solver.response(6, forms=forms)
    for axis in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]):
        phasor = fem.phasors_from_rotating(axis, 40.0)
        direct = solver.direct_wrench(source, phasor)
        w, residual = result.body_wrench(source, phasor)
        w4, residual4 = coarse.body_wrench(source, phasor)
        assert residual < 0.05 < residual4
        assert np.linalg.norm(w[:3] - direct[:3]) < 0.03 * np.linalg.norm(direct[:3])
        assert np.linalg.norm(w[3:] - direct[3:]) < 0.03 * np.linalg.norm(direct[3:])
        assert np.linalg.norm(w - direct) < np.linalg.norm(w4 - direct)


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
def test_maxwell_stress_agrees_with_lorentz_force(sphere):
    solver, _, _, _ = sphere
    _, _, sources, phasors = _source(4.0)
    lorentz = solver.direct_wrench(sources, phasors, method="volume")
    stress = solver.direct_wrench(sources, phasors, method="stress")
    np.testing.assert_allclose(stress[:3], lorentz[:3], atol=0.01 * np.abs(lorentz[:3]).max())
    np.testing.assert_allclose(stress[3:], lorentz[3:], atol=0.01 * np.abs(lorentz[3:]).max())


@pytest.mark.slow
def test_energy_balance_in_a_rotating_uniform_field(sphere):
    # A uniform field rotating at w about z drags the body: Joule loss = tau_z w.
    _, result, _, _ = sphere
    c = result.uniform_field_coefficients(1e-3 * np.array([1.0, -1j, 0.0]))
    torque = result.wrench_from_coefficients(c)[3:]
    loss = result.joule_loss(c)
    omega = 2 * np.pi * 15.0
    assert torque[2] > 0
    assert loss == pytest.approx(torque[2] * omega, rel=0.01)
    np.testing.assert_allclose(
        result.wrench_from_coefficients(c)[:3], 0.0, atol=1e-3 * torque[2] / RADIUS
    )


def test_object_wrench_uses_the_cache_and_rotates(sphere, monkeypatch):
    _, result, cache, _ = sphere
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
    # A non-conducting permeable sphere (the insert) next to a tiny weak conductor: the Kelvin
    # force on the magnetisation (and, independently, the Maxwell stress on a shell in air) gives
    # F = alpha/(4 mu0) grad |B|^2, alpha = 4 pi a^3 (mu_r - 1)/(mu_r + 2).
    a, mu_r = 0.01, 50.0
    shape = {
        "kind": "union",
        "parts": [{"shape": {"kind": "sphere", "radius": 0.002}, "offset": [0.0, 0.0, 0.016]}],
        "inserts": [{"shape": {"kind": "sphere", "radius": a}, "mu_r": mu_r}],
    }
    mesh = fem.MeshParameters(
        order=2, body_h=0.3, feature_h=3.0, air_h=2.5, box=5.0, curve=2, stress_shell=True
    )
    solver = fem.Solver(shape, 1.0, 15.0, mesh)
    source = np.array([[-0.1, 0.0, 0.0]])  # rho = 10 a: higher multipoles ~ 2 %
    moment = np.array([[40.0, 0.0, 0.0]], dtype=complex)
    force = solver.direct_wrench(source, moment)[:3]
    stress = solver.direct_wrench(source, moment, method="stress")[:3]
    alpha = 4 * np.pi * a**3 * (mu_r - 1) / (mu_r + 2)

    def b2(x):
        b, _ = physics_model.dipole_field_and_gradient(moment[0].real, x - source[0])
        return b @ b

    h = 1e-4
    grad = np.array([(b2(h * e) - b2(-h * e)) / (2 * h) for e in np.eye(3)])
    expected = alpha / (4 * fem.MU0) * grad
    assert force[0] < 0  # attracted towards the source
    np.testing.assert_allclose(force, expected, atol=0.05 * np.abs(expected).max())
    np.testing.assert_allclose(stress, expected, atol=0.05 * np.abs(expected).max())
    # The fitted response (Kelvin force in its quadratic forms) agrees with the direct solve.
    fitted = solver.response(4).body_wrench(source, moment)[0][:3]
    np.testing.assert_allclose(fitted, force, atol=0.01 * np.abs(force).max())
