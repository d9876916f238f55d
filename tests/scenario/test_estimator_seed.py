"""``estimator.seed`` and ``eddy-drake seed``: the default leaves the estimator as configured; the
shape seed sets its start, the prior's centre and weight from ``estimation.shape_seed``."""

import numpy as np
import pytest

from eddy_drake.cli import main as cli
from eddy_drake.estimation import shape_seed
from eddy_drake.scenario import build
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError


@pytest.fixture(autouse=True)
def seed_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EDDY_DRAKE_SEED_CACHE", str(tmp_path / "seeds"))
    return tmp_path / "seeds"


def test_seed_none_is_the_configured_start():
    scenario = load_scenario(
        scenario_text="estimator: {initial_radius: 0.03, prior_radius: 0.04, prior_weight: 7.0}"
    )
    assert scenario.estimator.seed == "none"
    initial, center, weight = build.estimator_start(scenario)
    assert initial == (0.03, scenario.estimator.initial_conductivity)
    assert center == (0.04, scenario.estimator.prior_conductivity)
    assert weight == 7.0


def test_an_unknown_seed_is_refused():
    with pytest.raises(ScenarioError, match="estimator.seed"):
        load_scenario(scenario_text="estimator: {seed: camera}")


def test_seed_shape_starts_and_centres_the_estimator_on_the_seed(seed_cache):
    scenario = load_scenario(
        scenario_text="estimator: {seed: shape, seed_shape: !Library {name: copper_cuboid}}"
    )
    initial, center, weight = build.estimator_start(scenario)
    seed = build.estimator_seed(scenario)
    assert initial == center == (seed.radius, seed.conductivity)
    assert weight == pytest.approx(shape_seed.prior_weight(seed))
    assert len(list(seed_cache.glob("*.npz"))) == 1
    # The workspace: the tank's sources and the square's box grown in the plane.
    workspace = build.seed_workspace(scenario)
    assert workspace.planar
    np.testing.assert_array_equal(workspace.lower[2], workspace.upper[2])
    np.testing.assert_array_equal(
        workspace.source_positions, build.source_layout(scenario).positions
    )


def test_a_shape_tag_seeds_like_the_library_object_of_that_shape():
    # The library's copper cuboid is a copper 40 x 40 x 20 mm box: the two routes to the same
    # geometry and material give the same seed.
    by_tag = load_scenario(
        scenario_text="estimator: {seed: shape, seed_shape: !Box {size: [0.04, 0.04, 0.02]}}"
    )
    by_name = load_scenario(
        scenario_text="estimator: {seed: shape, seed_shape: !Library {name: copper_cuboid}}"
    )
    assert build.estimator_start(by_tag) == build.estimator_start(by_name)


def test_cli_prints_the_table(capsys):
    assert cli.main(["seed", "copper_cuboid", "--coefficients", "fea"]) == 0
    out = capsys.readouterr().out
    assert "coefficients fea" in out
    assert "seed (fit)" in out and "equivalent volume" in out and "residual" in out
    # The equivalent-volume sphere of the 40 x 40 x 20 mm cuboid: (3 V / 4 pi)^(1/3) = 19.69 mm.
    assert "19.69" in out


def test_cli_reads_a_shape_file(tmp_path, capsys):
    path = tmp_path / "box.yaml"
    path.write_text("!Box\nsize: [0.04, 0.04, 0.02]\n")
    assert cli.main(["seed", str(path)]) == 0
    assert "19.69" in capsys.readouterr().out


@pytest.mark.parametrize("argument", ["no_such_object", "missing.yaml"])
def test_cli_refuses_bad_input_in_one_line(capsys, argument):
    assert cli.main(["seed", argument]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("eddy-drake: ") and "\n" not in err
