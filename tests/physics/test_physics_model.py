"""First-principles far-field model: polarizability limits, signs, time averages, and Eq. 1.

Independent references used here:

* Low-frequency limit.  cot z = 1/z - z/3 - z^3/45 - 2 z^5/945 - ..., so
  g(z) = 1 - 3/z^2 + (3/z) cot z = -z^2/15 - 2 z^4/315 - ...  With k = (1 + i)/delta,
  (ka)^2 = 2 i a^2 / delta^2 = i mu0 sigma w a^2 (w = 2 pi f), hence
  alpha = -2 pi a^3 g ~ i (2 pi / 15) mu0 sigma w a^5, and the next term gives
  Re alpha ~ -(4 pi / 315) (mu0 sigma w)^2 a^7.
* Perfect conductor.  For Im z -> +inf, cot z -> -i, so g -> 1 - 3 i / z and alpha -> -2 pi a^3.
* The wrench recomputed by brute force: the rotating dipole field sampled over one period with a
  dipole-field formula written here, the induced moment as a causal linear response
  M(t) = [Re(alpha) B(t) + Im(alpha) B(t - T/4)] / mu0 (the lossy part lags by a quarter period, which
  is Re[alpha B_c e^{-iwt}] / mu0 written in the time domain), torque <M x B>, force
  <grad(M . B)> with M frozen, by central differences.
* Energy balance: the power the sphere absorbs, -<M . dB/dt> = w Im(alpha) (|B1|^2 + |B2|^2) / (2 mu0),
  is the power w omega_hat . (tau + rho x f) that the rotating field pattern delivers.
"""

import math

import numpy as np
import pytest

from eddy_drake.physics import physics_model, wrench_model
from eddy_drake.physics.physics_model import (
    canonical_magnitudes,
    polarizability,
    screening_function,
    sphere_wrench,
)

MU0 = 4e-7 * math.pi
COPPER = 5.8e7
# The paper's FEA setup (§2.2): 200 A m^2, 10 Hz, r = 50 mm, rho = 500 mm, copper.
FEA_M, FEA_FREQ, FEA_RADIUS, FEA_DISTANCE = 200.0, 10.0, 0.05, 0.5


def dipole_field(moment, x):
    """B = mu0/(4 pi) (3 (m.x) x / |x|^5 - m / |x|^3), written independently of the module."""
    moment = np.asarray(moment, dtype=float)
    x = np.asarray(x, dtype=float)
    r = np.linalg.norm(x)
    return MU0 / (4 * math.pi) * (3 * np.dot(moment, x) * x / r**5 - moment / r**3)


def right_handed_pair(omega_hat):
    """(u, v) with u x v = omega_hat, built differently from the module (Gram-Schmidt on e_z/e_x)."""
    omega_hat = np.asarray(omega_hat, dtype=float) / np.linalg.norm(omega_hat)
    helper = np.array([0.0, 0.0, 1.0]) if abs(omega_hat[2]) < 0.8 else np.array([1.0, 0.0, 0.0])
    u = helper - np.dot(helper, omega_hat) * omega_hat
    u /= np.linalg.norm(u)
    return u, np.cross(omega_hat, u)


def brute_force_wrench(rho, omega_hat, m, alpha, samples=64, step=1e-6):
    """Time-averaged torque and force from sampling one period (see module docstring)."""
    u, v = right_handed_pair(omega_hat)
    phases = 2 * math.pi * np.arange(samples) / samples

    def field(x, phase):
        return dipole_field(m * (math.cos(phase) * u + math.sin(phase) * v), x)

    torque = np.zeros(3)
    force = np.zeros(3)
    for phase in phases:
        b_now = field(rho, phase)
        moment = (alpha.real * b_now + alpha.imag * field(rho, phase - math.pi / 2)) / MU0
        torque += np.cross(moment, b_now)
        for k in range(3):
            dx = np.zeros(3)
            dx[k] = step
            force[k] += moment @ (field(rho + dx, phase) - field(rho - dx, phase)) / (2 * step)
    return force / samples, torque / samples


def mean_square_field(x, omega_hat, m, samples=64):
    u, v = right_handed_pair(omega_hat)
    total = 0.0
    for phase in 2 * math.pi * np.arange(samples) / samples:
        b = dipole_field(m * (math.cos(phase) * u + math.sin(phase) * v), x)
        total += b @ b
    return total / samples


# ---------------------------------------------------------------------------------------------
# Polarizability.
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "radius, sigma, f", [(0.001, 2e6, 1.0), (0.01, 5.8e7, 0.01), (0.05, 2.5e7, 1e-4)]
)
def test_low_frequency_limit(radius, sigma, f):
    omega = 2 * math.pi * f
    alpha = complex(polarizability(radius, sigma, f))
    leading_imag = (2 * math.pi / 15) * MU0 * sigma * omega * radius**5
    leading_real = -(4 * math.pi / 315) * (MU0 * sigma * omega) ** 2 * radius**7
    small = MU0 * sigma * omega * radius**2  # |ka|^2
    assert small < 0.01
    assert abs(alpha.imag / leading_imag - 1) < small
    assert abs(alpha.real / leading_real - 1) < small


def test_perfect_conductor_limit_without_overflow():
    radius = 0.02
    frequencies = np.array([1e4, 1e7, 1e9, 1e12])
    alpha = polarizability(radius, COPPER, frequencies)
    assert np.all(np.isfinite(alpha))
    s = radius / np.sqrt(2 / (MU0 * COPPER * 2 * math.pi * frequencies))  # a / delta
    assert np.max(s) > 710  # Im(ka) > 710: cos(ka) / sin(ka) would be inf / inf there
    perfect = -2 * math.pi * radius**3
    # With z = (1 + i) s and cot z = -i up to e^{-2s}: g = 1 - 3/z^2 - 3i/z
    # = 1 - 1.5/s + 1.5 i (1/s^2 - 1/s), so Re alpha / (-2 pi a^3) = 1 - 1.5/s and
    # Im alpha = 3 pi a^3 (1/s - 1/s^2).
    np.testing.assert_allclose(alpha.real / perfect, 1 - 1.5 / s, rtol=1e-12)
    np.testing.assert_allclose(alpha.imag, 3 * math.pi * radius**3 * (1 / s - 1 / s**2), rtol=1e-9)


def test_screening_function_against_plain_formula_and_series():
    # Where neither cancellation nor overflow bites, numpy's cos/sin is an independent reference.
    z = (1 + 1j) * np.array([0.8, 1.0, 1.5, 3.0, 10.0, 50.0])
    plain = 1 - 3 / z**2 + 3 * np.cos(z) / (z * np.sin(z))
    np.testing.assert_allclose(screening_function(z), plain, rtol=1e-12)
    # The first series terms, for small |z| and right at the switch-over radius.
    for magnitude in (1e-3, 0.05, 0.3):
        zz = magnitude * (1 + 1j) / math.sqrt(2)
        series = -(zz**2) / 15 - 2 * zz**4 / 315 - zz**6 / 1575
        assert abs(screening_function(zz) - series) < 1e-3 * abs(zz) ** 8 + 1e-18
    # Either side of the switch from series to closed form, against the plain formula.
    for magnitude in (1 - 1e-12, 1 + 1e-12):
        zz = magnitude * (1 + 1j) / math.sqrt(2)
        plain = 1 - 3 / zz**2 + 3 * np.cos(zz) / (zz * np.sin(zz))
        assert abs(screening_function(zz) - plain) < 1e-14 / abs(zz) ** 4 * 50


def test_polarizability_signs_and_vectorisation():
    radius = np.array([0.001, 0.01, 0.1])[:, None]
    sigma = np.array([2e6, 8e7])
    alpha = polarizability(radius, sigma, 15.0)
    assert alpha.shape == (3, 2)
    assert np.all(alpha.real < 0) and np.all(alpha.imag > 0)
    assert np.all(np.abs(alpha) < 2 * math.pi * radius**3)
    for bad, name in ((0.0, "radius"), (-1.0, "conductivity"), (np.nan, "frequency_hz")):
        args = {"radius": 0.01, "conductivity": COPPER, "frequency_hz": 15.0, name: bad}
        with pytest.raises(ValueError, match=rf"^{name}"):
            polarizability(**args)


# ---------------------------------------------------------------------------------------------
# Wrench: directions, hand values, brute-force time averages.
# ---------------------------------------------------------------------------------------------

RHO_HAT = np.array([1.0, 2.0, -2.0]) / 3.0
RHO = 0.3 * RHO_HAT
M, RADIUS, FREQ = 30.0, 0.02, 15.0


def test_fig2_directions():
    alpha = complex(polarizability(RADIUS, COPPER, FREQ))
    assert alpha.real < 0 < alpha.imag
    u, _ = right_handed_pair(RHO_HAT)
    on_axis = sphere_wrench(RHO, RHO_HAT, M, RADIUS, COPPER, frequency_hz=FREQ)
    assert on_axis[:3] @ RHO_HAT > 0 and on_axis[3:] @ RHO_HAT > 0
    equator = sphere_wrench(RHO, u, M, RADIUS, COPPER, frequency_hz=FREQ)
    assert equator[:3] @ RHO_HAT > 0
    assert equator[:3] @ np.cross(u, RHO_HAT) > 0
    assert equator[3:] @ u < 0
    anti_axis = sphere_wrench(RHO, -RHO_HAT, M, RADIUS, COPPER, frequency_hz=FREQ)
    assert anti_axis[:3] @ RHO_HAT > 0 and anti_axis[3:] @ RHO_HAT < 0


def test_on_axis_torque_is_im_alpha_field_squared_over_mu0():
    alpha = complex(polarizability(RADIUS, COPPER, FREQ))
    distance = 0.3
    # On the axis the dipole is perpendicular to rho: |B| = mu0 m / (4 pi rho^3), rotating with it.
    field = MU0 * M / (4 * math.pi * distance**3)
    expected = alpha.imag * field**2 / MU0
    w = sphere_wrench(RHO, RHO_HAT, M, RADIUS, COPPER, frequency_hz=FREQ)
    np.testing.assert_allclose(w[3:], expected * RHO_HAT, rtol=1e-12)
    # The on-axis force is -3 Re(alpha) |B|^2 / (mu0 rho): grad <|B|^2> ~ -6/rho, times Re(alpha)/(2 mu0).
    np.testing.assert_allclose(
        w[:3], -3 * alpha.real * field**2 / (MU0 * distance) * RHO_HAT, rtol=1e-12
    )


@pytest.mark.parametrize(
    "omega_hat", [RHO_HAT, -RHO_HAT, [0.3, -0.1, 0.9], [-0.7, 0.2, 0.1], [2.0, -2.0, -1.0]]
)
def test_wrench_matches_brute_force_time_average(omega_hat):
    alpha = complex(polarizability(RADIUS, COPPER, FREQ))
    force, torque = brute_force_wrench(RHO, omega_hat, M, alpha)
    w = sphere_wrench(RHO, omega_hat, M, RADIUS, COPPER, frequency_hz=FREQ)
    scale = np.linalg.norm(w[:3])
    np.testing.assert_allclose(w[3:], torque, rtol=1e-10, atol=1e-12 * np.linalg.norm(w[3:]))
    np.testing.assert_allclose(w[:3], force, rtol=1e-7, atol=1e-7 * scale)


@pytest.mark.parametrize("omega_hat", [[0.3, -0.1, 0.9], [-0.7, 0.2, 0.1], [1.0, 2.0, -2.0]])
def test_in_phase_force_is_gradient_of_mean_square_field(omega_hat):
    # The Re(alpha) part of the force alone: (Re alpha / (2 mu0)) grad <|B|^2>.  With Im(alpha)
    # switched off (a hypothetical lossless sphere) the module's force must be this gradient.
    alpha = complex(polarizability(RADIUS, COPPER, FREQ))
    lossless = complex(alpha.real, 0.0)
    step = 1e-6
    gradient = np.array(
        [
            (
                mean_square_field(RHO + step * e, omega_hat, M)
                - mean_square_field(RHO - step * e, omega_hat, M)
            )
            / (2 * step)
            for e in np.eye(3)
        ]
    )
    fields = physics_model.rotating_dipole_field(
        RHO, np.array(omega_hat) / np.linalg.norm(omega_hat), M
    )
    force = physics_model.wrench_from_fields(lossless, *fields)[:3]
    np.testing.assert_allclose(force, lossless.real / (2 * MU0) * gradient, rtol=1e-7)


@pytest.mark.parametrize("seed", range(4))
def test_energy_balance(seed):
    rng = np.random.default_rng(seed)
    rho = rng.normal(size=3)
    rho *= rng.uniform(0.1, 0.5) / np.linalg.norm(rho)
    omega_hat = rng.normal(size=3)
    omega_hat /= np.linalg.norm(omega_hat)
    alpha = complex(polarizability(RADIUS, COPPER, FREQ))
    w = sphere_wrench(rho, omega_hat, M, RADIUS, COPPER, frequency_hz=FREQ)
    delivered = omega_hat @ (w[3:] + np.cross(rho, w[:3]))
    absorbed = alpha.imag * 2 * mean_square_field(rho, omega_hat, M) / (2 * MU0)
    np.testing.assert_allclose(delivered, absorbed, rtol=1e-10)


def test_closed_form_canonical_magnitudes_match_the_vector_model():
    magnitudes = canonical_magnitudes(M, 0.3, RADIUS, COPPER, frequency_hz=FREQ)
    hand = {}
    u, _ = right_handed_pair(RHO_HAT)
    on_axis = sphere_wrench(RHO, RHO_HAT, M, RADIUS, COPPER, frequency_hz=FREQ)
    equator = sphere_wrench(RHO, u, M, RADIUS, COPPER, frequency_hz=FREQ)
    hand["f_rho_0"] = on_axis[:3] @ RHO_HAT
    hand["tau_rho_0"] = on_axis[3:] @ RHO_HAT
    hand["f_rho_90"] = equator[:3] @ RHO_HAT
    hand["f_phi_90"] = equator[:3] @ np.cross(u, RHO_HAT)
    hand["tau_theta_90"] = -equator[3:] @ u
    expected = [hand[name] for name in wrench_model.COMPONENTS]
    np.testing.assert_allclose(magnitudes, expected, rtol=1e-12)


def test_theta_dependence_is_that_of_eqs_2_and_4_to_7_plus_f_theta():
    # omega = e_z, rho in the x-z plane: i_rho, i_theta = (cos, 0, -sin), i_phi = e_y for every theta.
    thetas = np.radians(np.arange(0.0, 181.0, 15.0))
    i_rho = np.stack([np.sin(thetas), 0 * thetas, np.cos(thetas)], axis=-1)
    i_theta = np.stack([np.cos(thetas), 0 * thetas, -np.sin(thetas)], axis=-1)
    i_phi = np.tile([0.0, 1.0, 0.0], (len(thetas), 1))
    w = sphere_wrench(0.3 * i_rho, [0.0, 0.0, 1.0], M, RADIUS, COPPER, frequency_hz=FREQ)
    f0, t0, f90, fphi, ttheta = canonical_magnitudes(M, 0.3, RADIUS, COPPER, frequency_hz=FREQ)

    def along(vectors, basis):
        return np.sum(vectors * basis, axis=-1)

    np.testing.assert_allclose(
        along(w[:, :3], i_rho), f0 + (f90 - f0) * np.sin(thetas) ** 2, rtol=1e-12
    )
    np.testing.assert_allclose(
        along(w[:, :3], i_theta), -f90 * np.sin(2 * thetas) / 10, atol=1e-12 * f90
    )
    np.testing.assert_allclose(along(w[:, :3], i_phi), fphi * np.sin(thetas), atol=1e-12 * fphi)
    np.testing.assert_allclose(along(w[:, 3:], i_rho), t0 * np.cos(thetas), atol=1e-12 * t0)
    np.testing.assert_allclose(along(w[:, 3:], i_theta), ttheta * np.sin(thetas), atol=1e-12 * t0)
    np.testing.assert_allclose(along(w[:, 3:], i_phi), 0.0, atol=1e-12 * t0)


def test_scaling_batching_zero_and_validation():
    omega = np.array([0.3, -0.1, 0.9])
    unit = sphere_wrench(RHO, omega, 1.0, RADIUS, COPPER)
    np.testing.assert_allclose(
        sphere_wrench(RHO, omega, 7.0, RADIUS, COPPER), 49.0 * unit, rtol=1e-13
    )
    assert np.all(sphere_wrench(RHO, omega, 0.0, RADIUS, COPPER) == 0.0)
    rho = np.stack([RHO, -2 * RHO, [0.0, 0.0, 0.1]])
    radius = np.array([0.01, 0.02, 0.05])
    batch = sphere_wrench(rho, omega, M, radius, COPPER)
    for i in range(3):
        np.testing.assert_allclose(
            batch[i], sphere_wrench(rho[i], omega, M, radius[i], COPPER), rtol=1e-13
        )
    # Finite at the model's edges: exactly on the axis, rho = 1.5 r, tiny and huge skin parameter.
    for f in (1e-9, 15.0, 1e9):
        for axis in (RHO_HAT, -RHO_HAT):
            w = sphere_wrench(1.5 * 0.1 * RHO_HAT, axis, 40.0, 0.1, 8e7, frequency_hz=f)
            assert np.all(np.isfinite(w))
    for name, value in (("radius", -1.0), ("conductivity", 0.0), ("rho", [0.0, 0.0, 0.0])):
        args = {
            "rho": RHO,
            "omega_hat": omega,
            "dipole_strength": M,
            "radius": RADIUS,
            "conductivity": COPPER,
        }
        args[name] = value
        with pytest.raises(ValueError, match=rf"^{name}"):
            sphere_wrench(**args)
    with pytest.raises(ValueError, match=r"^rho"):
        sphere_wrench(0.5 * RADIUS * RHO_HAT, omega, M, RADIUS, COPPER)
    with pytest.raises(ValueError, match=r"^frequency_hz"):
        sphere_wrench(RHO, omega, M, RADIUS, COPPER, frequency_hz=0.0)


# ---------------------------------------------------------------------------------------------
# The paper's FEA setup: physics against Eq. 1.
# ---------------------------------------------------------------------------------------------

# physics / empirical ratio bounds at the canonical positions.  Measured (FEA set): f_rho(0) 0.72,
# tau_rho(0) 0.59, f_rho(90) 1.29, f_phi(90) 0.97, tau_theta(90) 1.01.  Experiment set: 4.14, 1.29,
# 1.84, 1.38, 1.15 -- its f_rho(0) is 5.7 times smaller than the FEA set's at this X = 1.82, so the
# honest bound for that one component is a factor of five (see analysis/notes/physics.md).
RATIO_BOUNDS = {
    "fea": {name: (0.5, 2.0) for name in wrench_model.COMPONENTS},
    "experiment": {name: (0.5, 2.0) for name in wrench_model.COMPONENTS} | {"f_rho_0": (0.2, 5.0)},
}


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
def test_fea_setup_agrees_with_eq1(coefficients):
    physics = canonical_magnitudes(FEA_M, FEA_DISTANCE, FEA_RADIUS, COPPER, frequency_hz=FEA_FREQ)
    empirical = wrench_model.canonical_magnitudes(
        FEA_M, FEA_DISTANCE, FEA_RADIUS, COPPER, frequency_hz=FEA_FREQ, coefficients=coefficients
    )
    assert np.all(physics > 0) and np.all(empirical > 0)  # same sign for every canonical component
    for k, name in enumerate(wrench_model.COMPONENTS):
        low, high = RATIO_BOUNDS[coefficients][name]
        assert low <= physics[k] / empirical[k] <= high, (name, physics[k] / empirical[k])


@pytest.mark.parametrize("coefficients", ["fea", "experiment"])
def test_fea_setup_signs_agree_over_theta(coefficients):
    thetas = np.radians(np.arange(0.0, 181.0, 15.0))
    rho = FEA_DISTANCE * np.stack([np.sin(thetas), 0 * thetas, np.cos(thetas)], axis=-1)
    kw = dict(frequency_hz=FEA_FREQ)
    physics = sphere_wrench(rho, [0, 0, 1], FEA_M, FEA_RADIUS, COPPER, **kw)
    empirical = wrench_model.sphere_wrench(
        rho, [0, 0, 1], FEA_M, FEA_RADIUS, COPPER, coefficients=coefficients, **kw
    )
    # Dominant components: f_rho, f_phi, tau_rho, tau_theta.  f_phi (= f_y), tau_theta vanish on the
    # axis, tau_rho at 90 deg; compare signs where the empirical one is not negligible.
    i_rho = rho / FEA_DISTANCE
    i_theta = np.stack([np.cos(thetas), 0 * thetas, -np.sin(thetas)], axis=-1)
    for vectors, basis in (
        (slice(0, 3), i_rho),
        (slice(0, 3), np.array([0.0, 1.0, 0.0])),
        (slice(3, 6), i_rho),
        (slice(3, 6), i_theta),
    ):
        p = np.sum(physics[:, vectors] * basis, axis=-1)
        e = np.sum(empirical[:, vectors] * basis, axis=-1)
        significant = np.abs(e) > 1e-6 * np.max(np.abs(e))
        assert np.all(np.sign(p[significant]) == np.sign(e[significant]))
