"""The hollow sphere (a conducting shell) of eddy_drake.physics.exact against independent numbers.

Independent of the module's ratio form (its Eqs. S5-S7): the cross-product form S4 in 60-digit
arithmetic (mpmath's Bessel functions of half-integer order); the thin-shell closed form
chi_1 = (1/2) j w tau / (1 + j w tau), tau = mu0 sigma b t / 3 (a uniform-field solution of its
own: a thin sheet's current is sigma t E_tangential); the solid sphere (a -> 0) and the perfect
diamagnet (t >> delta: a solid sphere of radius b; chi_l -> l / (l+1)); the degree-1 wrench's
linearity in chi_1.  ``inner_radius=0`` is today's solid sphere, the same code path, equal
bit for bit.
"""

import math

import numpy as np
import pytest

from eddy_drake.physics import exact
from eddy_drake.physics.sphere_dipole import MU0

ALUMINIUM = 3.5e7
COPPER = 5.8e7
RNG = np.random.default_rng(11)


def _skin_depth(conductivity, frequency_hz):
    return math.sqrt(2.0 / (MU0 * conductivity * 2.0 * math.pi * frequency_hz))


def _cross_product_factors(max_degree, outer, inner, conductivity, frequency_hz):
    """Eq. S4 as written, in 60 digits: chi_l = (l/(l+1)) [i_(l+1)(kb) k_(l+1)(ka) - ...] / [...]."""
    mpmath = pytest.importorskip("mpmath")
    with mpmath.workdps(60):
        kappa = (1 + 1j) / mpmath.sqrt(
            2 / (mpmath.mpf(MU0) * conductivity * 2 * mpmath.pi * frequency_hz)
        )
        za, zb = kappa * mpmath.mpf(inner), kappa * mpmath.mpf(outer)

        def i(n, z):
            return mpmath.sqrt(mpmath.pi / (2 * z)) * mpmath.besseli(n + 0.5, z)

        def k(n, z):
            return mpmath.sqrt(mpmath.pi / (2 * z)) * mpmath.besselk(n + 0.5, z)

        out = [0j]
        for l in range(1, max_degree + 1):
            numerator = i(l + 1, zb) * k(l + 1, za) - k(l + 1, zb) * i(l + 1, za)
            denominator = i(l - 1, zb) * k(l + 1, za) - k(l - 1, zb) * i(l + 1, za)
            out.append(complex(mpmath.mpf(l) / (l + 1) * numerator / denominator))
    return np.array(out)


@pytest.mark.parametrize("wall_over_skin", [1e-3, 1e-2, 0.1, 1.0, 10.0, 100.0])
def test_shell_factors_equal_the_cross_products_in_extended_precision(wall_over_skin):
    """No cancellation from t / delta = 1e-3 (the bracket's products agree to ~1e-5) to 1e2."""
    frequency_hz = 15.0 if wall_over_skin <= 1.0 else 1500.0
    delta = _skin_depth(ALUMINIUM, frequency_hz)
    wall = wall_over_skin * delta
    outer = max(0.025, 1.5 * wall)
    ours = exact.response_factors(12, outer, ALUMINIUM, frequency_hz, inner_radius=outer - wall)
    reference = _cross_product_factors(12, outer, outer - wall, ALUMINIUM, frequency_hz)
    np.testing.assert_allclose(ours[1:], reference[1:], rtol=1e-12)


def test_inner_radius_zero_is_the_solid_sphere_and_a_pinhole_cavity_is_invisible():
    solid = exact.response_factors(20, 0.02, COPPER, 15.0)
    assert np.array_equal(exact.response_factors(20, 0.02, COPPER, 15.0, inner_radius=0.0), solid)
    # a cavity of 1e-6 b: rho_l <= (a / b)^(2l+3), far below rounding
    np.testing.assert_allclose(
        exact.response_factors(20, 0.02, COPPER, 15.0, inner_radius=2e-8), solid, rtol=1e-14
    )
    rho = RNG.normal(size=(4, 3)) * 0.05 + [0.0, 0.0, 0.08]
    axis = [0.2, 0.3, 0.9]
    np.testing.assert_array_equal(
        exact.sphere_wrench(rho, axis, 20.0, 0.02, COPPER, inner_radius=0.0),
        exact.sphere_wrench(rho, axis, 20.0, 0.02, COPPER),
    )


@pytest.mark.parametrize("frequency_hz", [1.0, 15.0, 200.0])
def test_thin_shell_dipole_response_is_the_sheet_time_constant_closed_form(frequency_hz):
    """chi_1 -> (1/2) j w tau / (1 + j w tau), tau = mu0 sigma b t / 3, with a first-order error
    in t / b (the sheet model puts the wall's current on r = b): the relative mismatch divided by
    t / b stays below 2.5 and its change between t / b = 4e-4 and 4e-5 is the first-order
    coefficient settling (converges, not merely small)."""
    outer = 0.025
    w = 2.0 * math.pi * frequency_hz
    scaled = []
    for wall in (1e-4, 1e-5, 1e-6):
        assert wall < 0.02 * _skin_depth(ALUMINIUM, frequency_hz)
        chi = exact.response_factors(1, outer, ALUMINIUM, frequency_hz, inner_radius=outer - wall)
        tau = MU0 * ALUMINIUM * outer * wall / 3.0
        sheet = 0.5j * w * tau / (1.0 + 1j * w * tau)
        scaled.append(abs(chi[1] - sheet) / abs(sheet) / (wall / outer))
    assert max(scaled) < 2.5
    assert abs(scaled[2] - scaled[1]) < 0.1 * abs(scaled[1] - scaled[0]) + 1e-3


def test_a_wall_many_skin_depths_thick_is_the_solid_sphere_of_its_outer_radius():
    outer = 0.025
    frequency_hz = 5e4  # delta ~ 0.4 mm
    wall = 40.0 * _skin_depth(ALUMINIUM, frequency_hz)
    shell = exact.response_factors(10, outer, ALUMINIUM, frequency_hz, inner_radius=outer - wall)
    solid = exact.response_factors(10, outer, ALUMINIUM, frequency_hz)
    np.testing.assert_allclose(shell, solid, rtol=1e-13, atol=1e-300)
    perfect = exact.response_factors(6, outer, ALUMINIUM, 1e12, inner_radius=0.5 * outer)
    l = np.arange(1, 7)
    np.testing.assert_allclose(perfect[1:], l / (l + 1.0), rtol=1e-4)


def test_a_shell_dissipates_and_responds_less_than_the_solid_sphere_at_low_frequency():
    """Im chi_l > 0 (Joule loss); at w tau << 1 the response is the induced current's, which the
    shell carries only in its wall: |chi_l(shell)| < |chi_l(solid)|."""
    chi_shell = exact.response_factors(8, 0.025, ALUMINIUM, 1.0, inner_radius=0.02)
    chi_solid = exact.response_factors(8, 0.025, ALUMINIUM, 1.0)
    assert np.all(chi_shell[1:].imag > 0.0)
    assert np.all(np.abs(chi_shell[1:]) < np.abs(chi_solid[1:]))


def test_degree_one_wrench_is_linear_in_chi_one():
    """At degree 1 the axial torque of an on-axis rotating dipole is ~ Im chi_1 b^3 (and the
    repulsion ~ Re chi_1): shell / solid ratios are the chi_1 ratios."""
    outer, inner, frequency_hz = 0.025, 0.023, 15.0
    rho = [0.0, 0.0, 0.1]
    kwargs = dict(frequency_hz=frequency_hz, degree=1)
    shell = exact.sphere_wrench(
        rho, [0, 0, 1], 10.0, outer, ALUMINIUM, inner_radius=inner, **kwargs
    )
    solid = exact.sphere_wrench(rho, [0, 0, 1], 10.0, outer, ALUMINIUM, **kwargs)
    chi_shell = exact.response_factors(1, outer, ALUMINIUM, frequency_hz, inner_radius=inner)[1]
    chi_solid = exact.response_factors(1, outer, ALUMINIUM, frequency_hz)[1]
    assert shell[5] / solid[5] == pytest.approx(chi_shell.imag / chi_solid.imag, rel=1e-12)
    assert shell[2] / solid[2] == pytest.approx(chi_shell.real / chi_solid.real, rel=1e-12)


def test_every_entry_point_agrees_for_a_shell_at_rest_and_spinning():
    """sphere_wrench, the phasor quadratic form and the world's evaluator (its table, its fused
    path and, with spin, its slow-spin expansion) give one wrench for a shell."""
    outer, inner, frequency_hz = 0.025, 0.0235, 15.0
    rho = np.array([[0.01, -0.02, 0.07]])
    axis = np.array([0.3, -0.2, 0.9])
    axis = axis / np.linalg.norm(axis)
    direct = exact.sphere_wrench(
        rho, axis, 40.0, outer, ALUMINIUM, frequency_hz=frequency_hz, inner_radius=inner
    )
    phasor = exact.rotating_phasor(40.0, axis)
    shell = dict(frequency_hz=frequency_hz, inner_radius=inner)
    quadratic = exact.sphere_wrench_from_phasors(
        [0, 0, 0], -rho, phasor[None], outer, ALUMINIUM, **shell
    )
    np.testing.assert_allclose(quadratic, direct[0], rtol=1e-9, atol=1e-12 * abs(direct).max())
    evaluator = exact.RotatingSourceEvaluator([outer], [ALUMINIUM], inner_radii=[inner])
    np.testing.assert_allclose(
        evaluator.wrenches(rho, axis, 40.0, frequency_hz), direct, rtol=1e-9, atol=1e-15
    )
    fused = np.empty(6)
    assert evaluator.object_wrench(
        np.zeros(3), np.eye(3), np.zeros((1, 3)), -rho[0], axis, 40.0, frequency_hz, fused
    )
    np.testing.assert_allclose(fused, direct[0], rtol=1e-9, atol=1e-15)
    spin = np.array([0.0, 0.0, 0.05])  # slow: L Omega << w
    spinning = exact.sphere_wrench_from_phasors(
        [0, 0, 0], -rho, phasor[None], outer, ALUMINIUM, angular_velocity=spin, **shell
    )
    assert not np.allclose(spinning, direct[0], rtol=1e-6)  # the spin is seen
    np.testing.assert_allclose(
        evaluator.wrenches(rho, axis, 40.0, frequency_hz, spin)[0],
        spinning,
        rtol=1e-6,
        atol=1e-9 * abs(spinning).max(),
    )


def test_an_inner_radius_not_below_the_radius_is_an_error_naming_it():
    with pytest.raises(ValueError, match="inner_radius"):
        exact.response_factors(3, 0.02, COPPER, 15.0, inner_radius=0.02)
    with pytest.raises(ValueError, match="inner_radius"):
        exact.sphere_wrench([0, 0, 0.1], [0, 0, 1], 1.0, 0.02, COPPER, inner_radius=-0.001)
    with pytest.raises(ValueError, match="inner_radius"):
        exact.RotatingSourceEvaluator([0.02], [COPPER], inner_radii=[0.03])


# ---------------------------------------------------------------------------------------------
# The hollow sphere as a shape, a body and a scenario object.
# ---------------------------------------------------------------------------------------------


def test_shape_spec_of_a_hollow_sphere_keeps_solid_spheres_keys_and_has_the_shell_mass():
    from eddy_drake.physics import shapes

    assert shapes.normalize_shape({"kind": "sphere", "radius": 0.02}) == {
        "kind": "sphere",
        "radius": 0.02,
    }
    assert "inner_radius" not in shapes.normalize_shape(
        {"kind": "sphere", "radius": 0.02, "inner_radius": 0.0}
    )
    spec = {"kind": "sphere", "radius": 0.025, "inner_radius": 0.023}
    volume = 4.0 / 3.0 * np.pi * (0.025**3 - 0.023**3)
    assert shapes.volume(spec) == pytest.approx(volume, rel=1e-12)
    properties = shapes.mass_properties(spec, 2700.0)
    # a thin shell's moment of inertia -> (2/3) m b^2; exactly (2/5) m (b^5 - a^5) / (b^3 - a^3)
    inertia = 0.4 * 2700.0 * volume * (0.025**5 - 0.023**5) / (0.025**3 - 0.023**3)
    np.testing.assert_allclose(properties["inertia"], inertia * np.eye(3), rtol=1e-12)
    inside = shapes.contains(spec, [[0.0, 0.0, 0.0], [0.024, 0.0, 0.0], [0.0, 0.026, 0.0]])
    assert inside.tolist() == [False, True, False]
    assert len(shapes.visual_primitives(spec)) == 1
    for bad in (0.025, 0.03, -0.01):
        with pytest.raises(ValueError, match=r"shape\.inner_radius"):
            shapes.normalize_shape({"kind": "sphere", "radius": 0.025, "inner_radius": bad})


def test_the_exact_world_simulates_a_hollow_sphere_by_its_closed_form():
    from eddy_drake.physics.objects import RigidObject, Sphere
    from eddy_drake.physics.world import ObjectWrenchModel

    shell = Sphere(0.025, ALUMINIUM, 2700.0, (0.01, 0.0, 0.0), inner_radius=0.0235)
    body = RigidObject("shell", (shell,))
    mass = 4.0 / 3.0 * np.pi * 2700.0 * (0.025**3 - 0.0235**3)
    assert body.mass_matrix_diagonal[0] == pytest.approx(mass, rel=1e-12)
    sources = np.array([[0.0, 0.0, -0.08]])
    model = ObjectWrenchModel(body, sources, "exact")
    axis = np.array([1.0, 0.0, 0.0])
    ours = model.wrench(np.zeros(3), np.eye(3), np.array([30.0, *axis, 15.0]))
    w = exact.sphere_wrench(
        np.array([0.01, 0.0, 0.0]) - sources[0], axis, 30.0, 0.025, ALUMINIUM, inner_radius=0.0235
    )
    expected = np.concatenate([w[:3], w[3:] + np.cross([0.01, 0.0, 0.0], w[:3])])
    np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-15)
    solid = ObjectWrenchModel(RigidObject("solid", (Sphere.of("aluminum", 0.025),)), sources)
    assert not np.allclose(solid.wrench(np.zeros(3), np.eye(3), [30.0, *axis, 15.0]), ours)
    with pytest.raises(ValueError, match="truth_model"):
        ObjectWrenchModel(body, sources, "physics")


def test_a_scenario_sphere_with_an_inner_radius_is_hollow_and_a_bad_one_is_one_line():
    from eddy_drake.scenario import build
    from eddy_drake.scenario.loading import load_scenario
    from eddy_drake.scenario.schema import ScenarioError

    scenario = load_scenario(
        scenario_text="object: {shape: !Sphere {radius: 0.025, inner_radius: 0.023, "
        "material: aluminium}}"
    )
    assert scenario.object.to_shape_spec() == {
        "kind": "sphere",
        "radius": 0.025,
        "inner_radius": 0.023,
    }
    (sphere,) = build.rigid_object(scenario).spheres
    assert sphere.inner_radius == 0.023
    for text, field in (
        ("{shape: !Sphere {radius: 0.025, inner_radius: 0.025}}", "object.shape.inner_radius"),
        (
            "{shape: !Sphere {radius: 0.025, inner_radius: 0.02}, truth_model: physics}",
            "object.truth_model",
        ),
    ):
        with pytest.raises(ScenarioError, match=field) as error:
            load_scenario(scenario_text=f"object: {text}")
        assert "\n" not in str(error.value)
