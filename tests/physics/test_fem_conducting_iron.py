"""Conducting iron inserts (sigma and mu_r together) against the closed form of a conducting
permeable sphere in a uniform field.

The closed form (a TE mode inside, a potential field outside, B_r and H_t continuous at r = a;
the magnetic polarisability of Landau and Lifshitz, Electrodynamics of Continuous Media, §59):
in the e^{+j w t} convention, k = (1 - j) / delta, delta = sqrt(2 / (w mu0 mu_r sigma)), x = k a,

    P_l = l (l + 1) j_l(x) / x,   Q_l = (j_l(x) + x j_l'(x)) / x,
    chi_l = (l Q_l - mu_r P_l) / (mu_r P_l + (l + 1) Q_l),

the induced potential of the degree-l term A r^l Y_lm being chi_l A a^(2l+1) r^-(l+1) Y_lm
(as in ``exact.response_factors``: chi_l > 0 diamagnetic); so a uniform field B0 induces
m = alpha B0 / mu0 with alpha = -4 pi a^3 chi_1.  Limits, checked first: sigma -> 0 gives the
magnetisable sphere's (mu_r - 1) / (mu_r + 2); mu_r = 1 gives ``exact``'s chi_l.

In a uniform field rotating about z, B = B0 (x - j y), the time-averaged torque is
tau_z = -Im(alpha) B0^2 / mu0, and it equals the Joule loss over w (no other loss: mu_r is real).
"""

import numpy as np
import pytest
from scipy.special import spherical_jn

from eddy_drake.physics import exact, fem, shapes

MU0 = 4e-7 * np.pi
FREQUENCY = 15.0


def chi(degree, radius, conductivity, mu_r, frequency_hz=FREQUENCY):
    """chi_l of a conducting permeable sphere (module docstring)."""
    delta = np.sqrt(2.0 / (2 * np.pi * frequency_hz * MU0 * mu_r * conductivity))
    x = (1 - 1j) * radius / delta
    j, jp = spherical_jn(degree, x), spherical_jn(degree, x, derivative=True)
    p = degree * (degree + 1) * j / x
    q = (j + x * jp) / x
    return (degree * q - mu_r * p) / (mu_r * p + (degree + 1) * q)


def test_the_closed_form_has_the_known_limits():
    for mu_r in (2.0, 50.0, 1000.0):
        assert chi(1, 0.01, 1e-9, mu_r) == pytest.approx(-(mu_r - 1) / (mu_r + 2), rel=1e-9)
    expected = exact.response_factors(3, 0.01, 5.8e7, FREQUENCY)
    for degree in (1, 2, 3):
        assert chi(degree, 0.01, 5.8e7, 1.0) == pytest.approx(expected[degree], rel=1e-9)


def _iron_sphere(radius, mu_r, sigma):
    # The FEM object needs a conductor: a tiny, nearly insulating sphere far from the insert.
    return {
        "kind": "union",
        "parts": [{"shape": {"kind": "sphere", "radius": 0.001}, "offset": [0.0, 0.0, 0.024]}],
        "inserts": [
            {"shape": {"kind": "sphere", "radius": radius}, "mu_r": mu_r, "conductivity": sigma}
        ],
    }


def test_an_insert_whose_skin_the_mesh_cannot_resolve_is_one_error_naming_it():
    pytest.importorskip("ngsolve")
    shape = {
        "kind": "box",
        "size": [0.08, 0.08, 0.08],
        "inserts": [{"shape": {"kind": "box", "size": [0.06] * 3}, "conductivity": 1e7}],
    }
    with pytest.raises(ValueError, match=r"^shape\.inserts\[0\]: .*skin depth") as info:
        fem.Solver(shape, 3.5e7, FREQUENCY, fem.COARSE_MESH)
    assert "\n" not in str(info.value) and "mm" in str(info.value)


def test_insert_conductivity_enters_the_key_and_the_shape():
    plain = _iron_sphere(0.01, 50.0, 0.0)
    conducting = _iron_sphere(0.01, 50.0, 1e7)
    assert shapes.normalize_shape(conducting)["inserts"][0]["conductivity"] == 1e7
    assert fem._cache_key(plain, 1.0, FREQUENCY, 1, fem.DEFAULT_MESH) != fem._cache_key(
        conducting, 1.0, FREQUENCY, 1, fem.DEFAULT_MESH
    )


@pytest.mark.slow  # a mesh that resolves the skin, and its factorisation
def test_a_conducting_permeable_sphere_matches_the_closed_form():
    pytest.importorskip("ngsolve")
    radius, mu_r, sigma = 0.01, 50.0, 1e7  # skin depth 5.8 mm: a/delta = 1.7
    alpha = -4 * np.pi * radius**3 * chi(1, radius, sigma, mu_r)
    mesh = fem.MeshParameters(order=2, body_h=0.3, feature_h=3.0, air_h=2.0, box=5.0, curve=3)
    solver = fem.Solver(_iron_sphere(radius, mu_r, sigma), 1.0, FREQUENCY, mesh)
    # A uniform field B0 along x: the induced moment, m = int M dV + 1/2 int x x J dV.
    b0 = np.array([1e-3, 0.0, 0.0])
    ng = solver._ng
    a_ext = ng.CF((0.0, -0.5 * b0[0] * ng.z, 0.5 * b0[0] * ng.y))  # 1/2 B0 x x: curl = B0
    reaction = solver._solve(a_ext, ng.CF(tuple(b0)))
    quadrature = solver._quadrature
    _, x, w = quadrature["body"]
    potential = solver._fields_at(reaction, "body", slice(None)) + 0.5 * np.cross(b0, x)
    current = -1j * solver.omega * quadrature["sigma"][:, None] * potential
    moment = 0.5 * np.einsum("p,pi->i", w, np.cross(x, current))
    _, _, w = quadrature["iron"]
    field = solver._fields_at(reaction, "iron", slice(None)) + b0
    magnetisation = (1.0 / MU0 - quadrature["nu_iron"])[:, None] * field
    moment = moment + np.einsum("p,pi->i", w, magnetisation)
    measured = MU0 * moment[0] / b0[0]
    assert abs(measured - alpha) < 0.01 * abs(alpha), (measured, alpha)
    np.testing.assert_allclose(np.abs(moment[1:]), 0.0, atol=1e-3 * abs(moment[0]))
    # The torque of a rotating uniform field from the response's quadratic forms: Im(alpha) alone
    # (a small part of alpha), and the Joule loss in the iron that pays for it.
    response = solver.response(1)
    c = response.uniform_field_coefficients(b0[0] * np.array([1.0, -1j, 0.0]))
    torque = response.wrench_from_coefficients(c)[3:]
    expected_torque = -alpha.imag * b0[0] ** 2 / MU0
    assert torque[2] == pytest.approx(expected_torque, rel=0.01)
    np.testing.assert_allclose(torque[:2], 0.0, atol=0.01 * expected_torque)
    omega = 2 * np.pi * FREQUENCY
    assert response.joule_loss(c) == pytest.approx(expected_torque * omega, rel=0.01)


def test_the_magnetisation_contraction_is_the_sum_over_points_and_components():
    """``_contract_points`` (one matrix product) against the explicit sum it stands for."""
    from eddy_drake.physics.fem import _contract_points

    rng = np.random.default_rng(2)
    mw = rng.normal(size=(4, 7, 3)) + 1j * rng.normal(size=(4, 7, 3))
    g = rng.normal(size=(7, 5, 3, 3)) + 1j * rng.normal(size=(7, 5, 3, 3))
    expected = np.zeros((3, 4, 5), dtype=complex)
    for i in range(3):
        for k in range(4):
            for m in range(5):
                expected[i, k, m] = sum(
                    mw[k, p, j] * g[p, m, i, j] for p in range(7) for j in range(3)
                )
    np.testing.assert_allclose(_contract_points(mw, g), expected, rtol=1e-13, atol=1e-13)
