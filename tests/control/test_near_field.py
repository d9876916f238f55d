"""The near field (the paper's §6): the exact controller model, and what the scenario checks allow.

Independent numbers: the exact sphere's wrench (``exact.sphere_wrench``) at the commands the
inverse returns; the checks against hand-placed geometry.
"""

from __future__ import annotations

import numpy as np
import pytest

from eddy_drake.control import inverse
from eddy_drake.physics import exact, wrench_model
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

RADIUS, COPPER = 0.02, 5.8e7


@pytest.mark.parametrize("ratio", [1.1, 1.3, 2.5])
def test_exact_magnitudes_reproduce_the_exact_wrench_along_and_across_rho(ratio):
    magnitudes = exact.canonical_magnitudes_per_dipole_squared(ratio * RADIUS, RADIUS, COPPER)
    rng = np.random.default_rng(3)
    rho_hat = rng.normal(size=3)
    rho_hat /= np.linalg.norm(rho_hat)
    across = np.cross(rho_hat, rng.normal(size=3))
    across /= np.linalg.norm(across)
    for axis in (rho_hat, -rho_hat, across):
        expected = exact.sphere_wrench(ratio * RADIUS * rho_hat, axis, 7.0, RADIUS, COPPER)
        ours = 49.0 * wrench_model.wrench_from_magnitudes(rho_hat, axis, magnitudes)
        np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_paper_model_underpredicts_the_near_field():
    near = exact.canonical_magnitudes_per_dipole_squared(1.2 * RADIUS, RADIUS, COPPER)
    paper = wrench_model.canonical_magnitudes_per_dipole_squared(
        1.2 * RADIUS, RADIUS, COPPER, 15.0, wrench_model.coefficient_set("fea")
    )
    assert np.all(paper < near)  # the paper's §3: Eq. 1 underpredicts closer than 1.5 r


def test_inverse_on_the_exact_model_reaches_an_exact_wrench_in_the_near_field():
    sources = np.array([[0.0, 0.0, -1.3 * RADIUS], [0.1, 0.1, -0.08]])
    model = inverse.InverseModel(sources, np.ones(6), policy="wrench", coefficients="exact")
    # a reachable target: the exact wrench of source 0 at 25 A m^2 about an axis across rho
    target = exact.sphere_wrench(-sources[0], [1.0, 0.0, 0.0], 25.0, RADIUS, COPPER)
    result = inverse.solve(model, np.zeros(3), target, RADIUS, COPPER)
    assert result.source_index == 0
    axis = result.omega_hat
    achieved = exact.sphere_wrench(-sources[0], axis, result.dipole_strength, RADIUS, COPPER)
    assert result.cost < 1e-6 * result.target_cost
    # the returned axis can sit off 90 degrees by the solver's tolerance, where Eqs. 2-16 with the
    # exact magnitudes are no longer exact: a small residual of the exact wrench
    assert np.linalg.norm(achieved - target) < 1e-2 * np.linalg.norm(target)
    on_paper = inverse.solve(
        inverse.InverseModel(sources, np.ones(6), policy="wrench", coefficients="fea"),
        np.zeros(3),
        target,
        RADIUS,
        COPPER,
    )
    assert on_paper.dipole_strength > result.dipole_strength  # the paper's model asks for more


def _near(extra: str = "") -> str:
    return "trajectory: {duration_s: 600}\nsimulation: {duration_s: 600}\n" + extra


def test_near_layout_loads_with_the_exact_world():
    scenario = load_scenario("square_copper_tank_near", scenario_text=_near())
    assert scenario.sources.housing_radius > 0.0


def test_the_table_1_truths_refuse_the_near_field():
    with pytest.raises(ScenarioError, match="object.truth_model"):
        load_scenario(
            "square_copper_tank_near", scenario_text=_near("object: {truth_model: fea}\n")
        )


def test_the_object_must_not_touch_a_source_housing():
    with pytest.raises(ScenarioError, match="housing_radius"):
        load_scenario(
            "square_copper_tank_near", scenario_text=_near("sources: {housing_radius: 0.01}\n")
        )


def test_the_exact_controller_model_needs_the_estimator_off():
    scenario = load_scenario(
        "square_copper_tank_near", scenario_text=_near("controller: {coefficients: exact}\n")
    )
    assert scenario.controller.coefficients == "exact"
    with pytest.raises(ScenarioError, match="controller.coefficients"):
        load_scenario(
            "square_copper_tank_near",
            scenario_text=_near("controller: {coefficients: exact}\nestimator: {enabled: true}\n"),
        )
