"""Empirical wrench model (Eq. 1, Table 1, Eqs. 2-16, Jacobians, Pham restriction).

The reference numbers are computed here by hand from Table 1 with plain ``math``; the symmetries are
checked in the paper's spherical basis (Eqs. 10, 13, 14) built in this file; derivatives against
central finite differences.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eddy_drake.physics.wrench_model import (
    discrete_omega_hat,
    sphere_wrench,
    sphere_wrench_control_jacobian,
    sphere_wrench_discrete,
    sphere_wrench_parameter_jacobian,
)

MU0 = 4e-7 * math.pi

# Table 1, typed in from the paper: (c0, c1, c2, c3, c4, c5) per row.
TABLE_1 = {
    "fea": {
        "f_rho_0": (430.0, 2.95, -0.101, -9.26, 7, 4),
        "tau_rho_0": (6840.0, 3.00, -0.0986, -13.2, 6, 3),
        "f_rho_90": (266.0, 2.60, -0.101, -7.65, 7, 4),
        "f_phi_90": (6040.0, 3.45, -0.102, -14.3, 7, 4),
        "tau_theta_90": (8100.0, 3.60, -0.0985, -15.7, 6, 3),
    },
    "experiment": {
        "f_rho_0": (467.0, 2.81, -0.0969, -9.75, 7, 4),
        "tau_rho_0": (6900.0, 3.35, -0.0990, -14.9, 6, 3),
        "f_rho_90": (282.0, 3.20, -0.0980, -9.41, 7, 4),
        "f_phi_90": (5870.0, 3.49, -0.0973, -14.6, 7, 4),
        "tau_theta_90": (8000.0, 3.40, -0.0928, -15.0, 6, 3),
    },
}

# A tank-like operating point: 30 A m^2 at 15 Hz, 2 cm copper sphere 20 cm away.
M, DISTANCE, RADIUS, SIGMA, FREQ = 30.0, 0.2, 0.02, 5.8e7, 15.0
RHO_HAT = np.array([2.0, -1.0, 2.0]) / 3.0
RHO = DISTANCE * RHO_HAT


def eq1_by_hand(row, m, distance, radius, sigma, frequency_hz):
    """Eq. 1: (c0 X)^(c1 X^c2) 10^c3 mu0 m^2 / ((rho/r)^c4 r^c5), X = sigma mu0 omega r^2."""
    c0, c1, c2, c3, c4, c5 = row
    x = sigma * MU0 * frequency_hz * radius * radius
    exponent = c1 * math.pow(x, c2)
    return (
        math.pow(c0 * x, exponent)
        * math.pow(10.0, c3)
        * MU0
        * m
        * m
        / (math.pow(distance / radius, c4) * math.pow(radius, c5))
    )


def hand_magnitudes(coefficients, m=M, distance=DISTANCE, radius=RADIUS, sigma=SIGMA, f=FREQ):
    return {
        name: eq1_by_hand(row, m, distance, radius, sigma, f)
        for name, row in TABLE_1[coefficients].items()
    }


def spherical_basis(rho, omega_hat):
    """Eqs. 10, 13, 14: (i_rho, i_theta, i_phi); valid off the axis."""
    rho = np.asarray(rho, dtype=float)
    omega_hat = np.asarray(omega_hat, dtype=float)
    i_rho = rho / np.linalg.norm(rho, axis=-1, keepdims=True)
    cross = np.cross(omega_hat, rho)
    i_phi = cross / np.linalg.norm(cross, axis=-1, keepdims=True)
    i_theta = np.cross(i_phi, i_rho)
    return i_rho, i_theta, i_phi


def project(wrench, basis):
    """(f_rho, f_theta, f_phi, tau_rho, tau_theta, tau_phi)."""
    force, torque = wrench[..., :3], wrench[..., 3:]
    return np.stack(
        [np.sum(force * e, axis=-1) for e in basis] + [np.sum(torque * e, axis=-1) for e in basis],
        axis=-1,
    )


def unit_perpendicular(v):
    """A unit vector orthogonal to v (test's own construction)."""
    v = np.asarray(v, dtype=float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(v[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    n = np.cross(v, helper)
    return n / np.linalg.norm(n)


def omega_at_polar_angle(rho_hat, theta, spin=0.3):
    """A rotation axis at polar angle theta from rho_hat (so that Eq. 9 gives theta)."""
    n = unit_perpendicular(rho_hat)
    n = math.cos(spin) * n + math.sin(spin) * np.cross(rho_hat, n)
    return math.cos(theta) * rho_hat + math.sin(theta) * n


def eq8_by_hand(psi, xi):
    return np.array([math.sin(psi) * math.cos(xi), math.sin(psi) * math.sin(xi), math.cos(psi)])


# ---------------------------------------------------------------------------------------------
# Canonical positions against Table 1 by hand.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
def test_canonical_positions_match_table_1_by_hand(coefficients):
    hand = hand_magnitudes(coefficients)
    kw = dict(frequency_hz=FREQ, coefficients=coefficients)

    on_axis = sphere_wrench(RHO, RHO_HAT, M, RADIUS, SIGMA, **kw)
    np.testing.assert_allclose(on_axis[:3], hand["f_rho_0"] * RHO_HAT, rtol=1e-10)
    np.testing.assert_allclose(on_axis[3:], hand["tau_rho_0"] * RHO_HAT, rtol=1e-10)

    anti_axis = sphere_wrench(RHO, -RHO_HAT, M, RADIUS, SIGMA, **kw)
    np.testing.assert_allclose(anti_axis[:3], hand["f_rho_0"] * RHO_HAT, rtol=1e-10)
    np.testing.assert_allclose(anti_axis[3:], -hand["tau_rho_0"] * RHO_HAT, rtol=1e-10)

    omega = unit_perpendicular(RHO_HAT)
    equator = sphere_wrench(RHO, omega, M, RADIUS, SIGMA, **kw)
    expected_force = hand["f_rho_90"] * RHO_HAT + hand["f_phi_90"] * np.cross(omega, RHO_HAT)
    np.testing.assert_allclose(equator[:3], expected_force, rtol=1e-10, atol=1e-22)
    np.testing.assert_allclose(equator[3:], -hand["tau_theta_90"] * omega, rtol=1e-10, atol=1e-22)


def test_hand_magnitudes_are_in_a_plausible_range():
    # Guards the hand computation itself: micro-newtons for a 2 cm sphere at 20 cm with 30 A m^2.
    for coefficients in TABLE_1:
        for value in hand_magnitudes(coefficients).values():
            assert 1e-9 < value < 1e-3


# ---------------------------------------------------------------------------------------------
# Symmetries in the spherical basis and the Fig. 2 directions.
# ---------------------------------------------------------------------------------------------

THETAS_OPEN = np.radians(np.arange(5.0, 180.0, 5.0))  # excludes 0 and 180 where Eq. 13 is 0/0


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
def test_symmetries_in_the_spherical_basis(coefficients):
    omegas = np.array([omega_at_polar_angle(RHO_HAT, t) for t in THETAS_OPEN])
    wrench = sphere_wrench(
        RHO, omegas, M, RADIUS, SIGMA, frequency_hz=FREQ, coefficients=coefficients
    )
    comp = project(wrench, spherical_basis(RHO, omegas))
    f_rho, f_theta, f_phi, tau_rho, tau_theta, tau_phi = comp.T
    scale_f, scale_t = np.max(np.abs(comp[:, :3])), np.max(np.abs(comp[:, 3:]))

    mirrored = comp[::-1]  # theta -> 180 deg - theta
    np.testing.assert_allclose(f_rho, mirrored[:, 0], rtol=1e-12)  # even about 90 deg
    np.testing.assert_allclose(tau_rho, -mirrored[:, 3], rtol=1e-9, atol=1e-14 * scale_t)  # odd
    np.testing.assert_allclose(f_theta, 0.0, atol=1e-12 * scale_f)
    np.testing.assert_allclose(tau_phi, 0.0, atol=1e-12 * scale_t)

    hand = hand_magnitudes(coefficients)
    np.testing.assert_allclose(f_phi / np.sin(THETAS_OPEN), hand["f_phi_90"], rtol=1e-10)
    np.testing.assert_allclose(tau_theta / np.sin(THETAS_OPEN), hand["tau_theta_90"], rtol=1e-10)
    # Eq. 2 and Eq. 5 by hand.
    f0, f90 = hand["f_rho_0"], hand["f_rho_90"]
    np.testing.assert_allclose(
        f_rho, -0.5 * (f90 - f0) * np.cos(2 * THETAS_OPEN) + 0.5 * (f90 + f0), rtol=1e-10
    )
    np.testing.assert_allclose(
        tau_rho, hand["tau_rho_0"] * np.cos(THETAS_OPEN), rtol=1e-9, atol=1e-14 * scale_t
    )


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
def test_fig2_directions(coefficients):
    kw = dict(frequency_hz=FREQ, coefficients=coefficients)
    omega = unit_perpendicular(RHO_HAT)
    on_axis = sphere_wrench(RHO, RHO_HAT, M, RADIUS, SIGMA, **kw)
    assert on_axis[:3] @ RHO_HAT > 0.0  # repelled
    assert on_axis[3:] @ RHO_HAT > 0.0  # twisted with the dipole (omega_hat = rho_hat)
    equator = sphere_wrench(RHO, omega, M, RADIUS, SIGMA, **kw)
    assert equator[:3] @ RHO_HAT > 0.0  # repelled
    assert equator[:3] @ np.cross(omega, RHO_HAT) > 0.0  # swept along +i_phi
    assert equator[3:] @ omega < 0.0  # twisted against the dipole
    anti_axis = sphere_wrench(RHO, -RHO_HAT, M, RADIUS, SIGMA, **kw)
    assert anti_axis[:3] @ RHO_HAT > 0.0
    assert anti_axis[3:] @ -RHO_HAT > 0.0  # still with the dipole's own sense of rotation


# ---------------------------------------------------------------------------------------------
# Robustness.
# ---------------------------------------------------------------------------------------------


def test_finite_at_axis_near_field_and_parameter_bounds():
    cases = []
    for radius in (0.001, 0.1):
        for sigma in (2e6, 8e7):
            for theta_direction in (RHO_HAT, -RHO_HAT, unit_perpendicular(RHO_HAT)):
                for distance in (1.5 * radius, 1.0000001 * radius, 10.0 * radius):
                    cases.append((distance * RHO_HAT, theta_direction, radius, sigma))
    for rho, omega, radius, sigma in cases:
        for coefficients in TABLE_1:
            w = sphere_wrench(rho, omega, 40.0, radius, sigma, coefficients=coefficients)
            assert np.all(np.isfinite(w)), (rho, omega, radius, sigma)
            assert np.linalg.norm(w) > 0.0


def test_exactly_axis_aligned_omega_gives_exactly_radial_wrench():
    w = sphere_wrench(RHO, RHO_HAT, M, RADIUS, SIGMA)
    tangential = w[:3] - (w[:3] @ RHO_HAT) * RHO_HAT
    assert np.all(np.isfinite(w))
    assert np.linalg.norm(tangential) <= 1e-15 * np.linalg.norm(w[:3])


def test_zero_dipole_gives_exactly_zero():
    w = sphere_wrench(RHO, [0.3, 0.1, -0.5], 0.0, RADIUS, SIGMA)
    assert np.all(w == 0.0)
    w, jac = sphere_wrench_control_jacobian(RHO, 0.0, 0.7, 0.2, RADIUS, SIGMA)
    assert np.all(w == 0.0) and np.all(jac == 0.0)


def test_tiny_skin_parameter_is_finite():
    # X = sigma mu0 f r^2 ~ 2.5e-12 and ~2.5e-300: the fit underflows towards 0 but never NaN.
    for frequency_hz in (1e-6, 1e-294):
        w = sphere_wrench(RHO, [0.0, 0.0, 1.0], 40.0, 0.001, 2e6, frequency_hz=frequency_hz)
        assert np.all(np.isfinite(w))
        assert np.all(np.abs(w) < 1e-20)
        _, jac = sphere_wrench_parameter_jacobian(
            RHO, [0.0, 0.0, 1.0], 40.0, 0.001, 2e6, frequency_hz=frequency_hz
        )
        assert np.all(np.isfinite(jac))


def test_batch_equals_scalar_loop():
    rng = np.random.default_rng(3)
    n = 7
    rho = rng.normal(size=(n, 3)) * 0.2
    rho[0] = 0.3 * RHO_HAT  # one exactly on the axis
    omega = rng.normal(size=(n, 3))
    omega[0] = RHO_HAT
    m = rng.uniform(1, 40, size=n)
    radius = rng.uniform(0.005, 0.03, size=n)
    sigma = rng.uniform(2e6, 8e7, size=n)
    for coefficients in TABLE_1:
        batch = sphere_wrench(rho, omega, m, radius, sigma, coefficients=coefficients)
        loop = np.array(
            [
                sphere_wrench(
                    rho[i], omega[i], m[i], radius[i], sigma[i], coefficients=coefficients
                )
                for i in range(n)
            ]
        )
        assert batch.shape == (n, 6)
        np.testing.assert_allclose(batch, loop, rtol=1e-13, atol=0.0)
    # Broadcasting one sphere against many axes.
    grid = sphere_wrench(RHO, omega, M, RADIUS, SIGMA)
    assert grid.shape == (n, 6)
    np.testing.assert_allclose(grid[3], sphere_wrench(RHO, omega[3], M, RADIUS, SIGMA), rtol=1e-13)


# ---------------------------------------------------------------------------------------------
# Derivatives against central finite differences.
# ---------------------------------------------------------------------------------------------

JACOBIAN_POINTS = [
    # rho, m, psi, xi, radius, sigma
    (np.array([0.12, -0.07, 0.05]), 25.0, 1.1, -0.4, 0.02, 5.8e7),
    (np.array([-0.05, 0.15, -0.1]), 7.0, 2.6, 2.9, 0.01, 2.5e7),
    (np.array([0.0, 0.0, 0.2]), 40.0, 0.3, 1.0, 0.03, 3e6),
]


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
@pytest.mark.parametrize("point", JACOBIAN_POINTS)
def test_control_jacobian_matches_finite_differences(point, coefficients):
    rho, m, psi, xi, radius, sigma = point
    kw = dict(frequency_hz=FREQ, coefficients=coefficients)
    wrench, jac = sphere_wrench_control_jacobian(rho, m, psi, xi, radius, sigma, **kw)

    def at(m_, psi_, xi_):
        return sphere_wrench(rho, eq8_by_hand(psi_, xi_), m_, radius, sigma, **kw)

    np.testing.assert_allclose(wrench, at(m, psi, xi), rtol=1e-13)
    h_m, h_a = 1e-4 * m, 1e-6
    fd = np.stack(
        [
            (at(m + h_m, psi, xi) - at(m - h_m, psi, xi)) / (2 * h_m),
            (at(m, psi + h_a, xi) - at(m, psi - h_a, xi)) / (2 * h_a),
            (at(m, psi, xi + h_a) - at(m, psi, xi - h_a)) / (2 * h_a),
        ],
        axis=-1,
    )
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-7 * np.max(np.abs(fd)))


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
@pytest.mark.parametrize("point", JACOBIAN_POINTS)
def test_parameter_jacobian_matches_finite_differences(point, coefficients):
    rho, m, psi, xi, radius, sigma = point
    omega = eq8_by_hand(psi, xi)
    kw = dict(frequency_hz=FREQ, coefficients=coefficients)
    wrench, jac = sphere_wrench_parameter_jacobian(rho, omega, m, radius, sigma, **kw)
    np.testing.assert_allclose(
        wrench, sphere_wrench(rho, omega, m, radius, sigma, **kw), rtol=1e-13
    )
    h_r, h_s = 1e-6 * radius, 1e-6 * sigma
    fd = np.stack(
        [
            (
                sphere_wrench(rho, omega, m, radius + h_r, sigma, **kw)
                - sphere_wrench(rho, omega, m, radius - h_r, sigma, **kw)
            )
            / (2 * h_r),
            (
                sphere_wrench(rho, omega, m, radius, sigma + h_s, **kw)
                - sphere_wrench(rho, omega, m, radius, sigma - h_s, **kw)
            )
            / (2 * h_s),
        ],
        axis=-1,
    )
    for column in range(2):
        np.testing.assert_allclose(
            jac[:, column], fd[:, column], rtol=1e-6, atol=1e-7 * np.max(np.abs(fd[:, column]))
        )


def test_jacobians_broadcast_over_a_batch():
    rho = np.array([p[0] for p in JACOBIAN_POINTS])
    m, psi, xi, radius, sigma = (np.array([p[k] for p in JACOBIAN_POINTS]) for k in range(1, 6))
    w, jac = sphere_wrench_control_jacobian(rho, m, psi, xi, radius, sigma)
    assert w.shape == (3, 6) and jac.shape == (3, 6, 3)
    for i in range(3):
        wi, ji = sphere_wrench_control_jacobian(rho[i], m[i], psi[i], xi[i], radius[i], sigma[i])
        np.testing.assert_allclose(w[i], wi, rtol=1e-13)
        np.testing.assert_allclose(jac[i], ji, rtol=1e-12, atol=1e-300)


# ---------------------------------------------------------------------------------------------
# Invariances.
# ---------------------------------------------------------------------------------------------


def test_rotating_rho_and_omega_together_rotates_the_wrench():
    rotations = Rotation.random(5, random_state=11).as_matrix()
    omega = np.array([0.3, -0.8, 0.5])
    base = sphere_wrench(RHO, omega, M, RADIUS, SIGMA)
    for rotation in rotations:
        turned = sphere_wrench(rotation @ RHO, rotation @ omega, M, RADIUS, SIGMA)
        np.testing.assert_allclose(turned[:3], rotation @ base[:3], rtol=1e-10, atol=1e-18)
        np.testing.assert_allclose(turned[3:], rotation @ base[3:], rtol=1e-10, atol=1e-18)


def test_wrench_is_dipole_squared_times_a_function_of_direction():
    omega = np.array([0.3, -0.8, 0.5])
    unit = sphere_wrench(RHO, omega, 1.0, RADIUS, SIGMA)
    for m in (0.5, 3.0, 40.0):
        np.testing.assert_allclose(
            sphere_wrench(RHO, omega, m, RADIUS, SIGMA), m * m * unit, rtol=1e-13
        )
    # Only the direction of the axis matters.
    np.testing.assert_allclose(
        sphere_wrench(RHO, 7.5 * omega, 1.0, RADIUS, SIGMA), unit, rtol=1e-13
    )


# ---------------------------------------------------------------------------------------------
# Pham-2021 restriction.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
def test_discrete_model_reproduces_continuous_model_at_canonical_angles(coefficients):
    kw = dict(frequency_hz=FREQ, coefficients=coefficients)
    hand = hand_magnitudes(coefficients)
    for mode, expected_axis in ((0, RHO_HAT), (2, -RHO_HAT)):
        discrete = sphere_wrench_discrete(RHO, mode, 0.0, M, RADIUS, SIGMA, **kw)
        np.testing.assert_allclose(
            discrete, sphere_wrench(RHO, expected_axis, M, RADIUS, SIGMA, **kw), rtol=1e-13
        )
        sign = 1.0 if mode == 0 else -1.0
        np.testing.assert_allclose(discrete[3:], sign * hand["tau_rho_0"] * RHO_HAT, rtol=1e-10)
    for azimuth in np.linspace(-np.pi, np.pi, 9):
        omega = discrete_omega_hat(RHO, 1, azimuth)
        assert abs(omega @ RHO_HAT) < 1e-14 and abs(np.linalg.norm(omega) - 1.0) < 1e-14
        discrete = sphere_wrench_discrete(RHO, 1, azimuth, M, RADIUS, SIGMA, **kw)
        np.testing.assert_allclose(
            discrete, sphere_wrench(RHO, omega, M, RADIUS, SIGMA, **kw), rtol=1e-13, atol=1e-22
        )
        np.testing.assert_allclose(discrete[:3] @ RHO_HAT, hand["f_rho_90"], rtol=1e-10)
        np.testing.assert_allclose(np.linalg.norm(discrete[3:]), hand["tau_theta_90"], rtol=1e-10)
    # Batched modes.
    modes = np.array([0, 1, 2])
    batch = sphere_wrench_discrete(np.stack([RHO] * 3), modes, 0.4, M, RADIUS, SIGMA, **kw)
    for i, mode in enumerate(modes):
        np.testing.assert_allclose(
            batch[i], sphere_wrench_discrete(RHO, mode, 0.4, M, RADIUS, SIGMA, **kw), rtol=1e-13
        )


# ---------------------------------------------------------------------------------------------
# Validation.
# ---------------------------------------------------------------------------------------------

GOOD = dict(
    rho=RHO, omega_hat=[0.0, 0.0, 1.0], dipole_strength=M, radius=RADIUS, conductivity=SIGMA
)


@pytest.mark.parametrize(
    "argument, value",
    [
        ("radius", 0.0),
        ("radius", -0.01),
        ("radius", np.nan),
        ("conductivity", 0.0),
        ("conductivity", -1.0),
        ("conductivity", np.inf),
        ("dipole_strength", -1.0),
        ("dipole_strength", np.nan),
        ("rho", [0.0, 0.0, 0.0]),
        ("rho", 0.5 * RADIUS * RHO_HAT),
        ("rho", RADIUS * np.array([1.0, 0.0, 0.0])),
        ("rho", [np.nan, 0.0, 0.1]),
        ("rho", [0.1, 0.2]),
        ("omega_hat", [0.0, 0.0, 0.0]),
        ("omega_hat", [np.inf, 0.0, 1.0]),
    ],
)
def test_bad_inputs_raise_value_error_naming_the_argument(argument, value):
    kwargs = dict(GOOD, **{argument: value})
    with pytest.raises(ValueError, match=rf"^{argument}"):
        sphere_wrench(**kwargs)


@pytest.mark.parametrize("frequency_hz", [0.0, -15.0, np.nan, np.inf])
def test_bad_frequency_raises(frequency_hz):
    with pytest.raises(ValueError, match=r"^frequency_hz"):
        sphere_wrench(**GOOD, frequency_hz=frequency_hz)


@pytest.mark.parametrize("coefficients", ["FEA!", "", None, 3])
def test_unknown_coefficient_set_raises(coefficients):
    with pytest.raises(ValueError, match=r"^coefficients"):
        sphere_wrench(**GOOD, coefficients=coefficients)


def test_jacobian_and_discrete_entry_points_validate():
    with pytest.raises(ValueError, match=r"^psi"):
        sphere_wrench_control_jacobian(RHO, M, np.nan, 0.0, RADIUS, SIGMA)
    with pytest.raises(ValueError, match=r"^xi"):
        sphere_wrench_control_jacobian(RHO, M, 0.0, np.inf, RADIUS, SIGMA)
    with pytest.raises(ValueError, match=r"^radius"):
        sphere_wrench_control_jacobian(RHO, M, 0.3, 0.0, -RADIUS, SIGMA)
    with pytest.raises(ValueError, match=r"^conductivity"):
        sphere_wrench_parameter_jacobian(RHO, [0, 0, 1], M, RADIUS, 0.0)
    with pytest.raises(ValueError, match=r"^rho"):
        sphere_wrench_parameter_jacobian([0, 0, 0.001], [0, 0, 1], M, RADIUS, SIGMA)
    with pytest.raises(ValueError, match=r"^mode"):
        sphere_wrench_discrete(RHO, 3, 0.0, M, RADIUS, SIGMA)
    with pytest.raises(ValueError, match=r"^azimuth"):
        sphere_wrench_discrete(RHO, 1, np.nan, M, RADIUS, SIGMA)
    with pytest.raises(ValueError, match=r"^coefficients"):
        sphere_wrench_discrete(RHO, 1, 0.0, M, RADIUS, SIGMA, coefficients="pham")
