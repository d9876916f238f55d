"""Scenario loading: shipped files load, overrides merge, bad fields are named."""

import pytest

from eddy_drake.config import SCENARIO_DIR, Scenario, ScenarioError, load_scenario

SHIPPED = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def test_the_issue_s_scenarios_are_shipped():
    for name in [
        "square_copper_tank",
        "square_aluminum_tank",
        "block_u_cuboid_tank",
        "regulate_6dof_2_sources",
        "regulate_6dof_3_sources",
        "regulate_6dof_4_sources",
        "regulate_6dof_6_sources",
    ]:
        assert name in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads(name):
    scenario = load_scenario(name)
    assert scenario.name == name
    assert scenario.dof in (3, 6)


def test_default_is_the_copper_square_and_matches_the_embedded_defaults():
    loaded = load_scenario()
    assert loaded.name == "square_copper_tank"
    assert loaded.object.material == "copper" and loaded.object.radius == 0.02
    assert loaded.sources.max_dipole == 40.0 and loaded.sources.frequency_hz == 15.0
    # The YAML file and the dataclass defaults describe the same scenario.
    assert loaded == Scenario()


def test_scenario_text_overrides_the_file():
    scenario = load_scenario(
        "square_copper_tank", scenario_text="controller: {policy: wrench}\nsimulation: {seed: 7}"
    )
    assert scenario.controller.policy == "wrench"
    assert scenario.simulation.seed == 7
    assert scenario.object.material == "copper"  # untouched fields keep the file's values


@pytest.mark.parametrize(
    "text, field",
    [
        ("controller: {policy: magic}", "controller.policy"),
        ("controller: {perod_s: 0.1}", "controller.perod_s"),
        ("controller: {period_s: fast}", "controller.period_s"),
        ("object: {radius: -0.02}", "object.radius"),
        ("sources: {layout: equidistant, count: 9}", "sources.count"),
        ("estimator: {initial_radius: 0.5}", "estimator.initial_radius"),
        ("dof: 4", "dof"),
        ("sensing: {kind: lidar}", "sensing.kind"),
        ("tank: {drag: maybe}", "tank.drag"),
    ],
)
def test_bad_field_is_named(text, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.").replace("[", r"\[")):
        load_scenario("square_copper_tank", scenario_text=text)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match="square_copper_tank"):
        load_scenario("no_such_scenario")
