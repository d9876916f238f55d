"""The identification re-examination: the physics_fit coefficient set against the
independent physics model, the study's scenario options, the Fig. 8 mechanism (at fixed X force and
mass both scale as r^3), and the findings module's rows against its JSON."""

import copy
import json
import shutil

import numpy as np
import pytest

from analysis.common.results import ANALYSIS, ROOT, committed_path
from analysis.findings import identification as findings_identification
from analysis.sensitivity import reexamine_identification
from eddy_drake.estimation.data import IdentificationData, ModelSpec
from eddy_drake.estimation.losses import prepare_batch
from eddy_drake.physics import physics_model, wrench_model
from eddy_drake.physics.objects import RAFT_MASS_MATRIX_DIAGONAL
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

FREQUENCY = 15.0


def _ratio_to_physics(coefficients, skin, radius=0.02, ratio=5.0):
    conductivity = skin / (wrench_model.MU0 * FREQUENCY * radius**2)
    physics = physics_model.canonical_magnitudes(
        1.0, ratio * radius, radius, conductivity, frequency_hz=FREQUENCY
    )
    fitted = wrench_model.canonical_magnitudes_per_dipole_squared(
        np.array(ratio * radius),
        np.array(radius),
        np.array(conductivity),
        FREQUENCY,
        wrench_model.coefficient_set(coefficients),
    )
    return fitted / physics


@pytest.mark.parametrize("skin", [0.018, 0.19, 0.44])  # titanium, aluminium, copper at 2 cm, 15 Hz
@pytest.mark.slow
@pytest.mark.parametrize("ratio", [3.0, 10.0])
def test_physics_fit_follows_the_physics_model_at_the_tanks_spheres(skin, ratio):
    fitted = _ratio_to_physics("physics_fit", skin, ratio=ratio)
    assert np.all((fitted > 0.8) & (fitted < 1.25)), fitted
    # Table 1's experiment set is far off there (f_rho(0) 2-4x below physics, collapse at low X).
    experiment = _ratio_to_physics("experiment", skin, ratio=ratio)
    assert np.max(np.abs(np.log(fitted))) < np.max(np.abs(np.log(experiment)))


@pytest.mark.slow
def test_physics_fit_is_a_controller_and_estimator_choice_and_bad_names_name_the_field():
    scenario = load_scenario(
        "square_copper_tank", scenario_text="controller: {coefficients: physics_fit}"
    )
    assert scenario.controller.coefficients == "physics_fit"
    assert ModelSpec(coefficients="physics_fit").table.name == "physics_fit"
    with pytest.raises(ScenarioError, match="controller.coefficients"):
        load_scenario("square_copper_tank", scenario_text="controller: {coefficients: physic}")


def test_study_scenario_options_change_the_world_raft_noise_and_gains():
    text = reexamine_identification.tank_text(
        duration_s=100.0,
        world="physics",
        in_raft=False,
        position_noise_m=0.0015,
        gains=reexamine_identification.GAINS["stiff"],
        material_name="titanium",
    )
    scenario = load_scenario("square_copper_tank", scenario_text=text)
    assert scenario.object.truth_model == "physics"
    assert not scenario.object.in_raft
    assert scenario.object.shape.material == "titanium"
    assert scenario.sensing.sensor.position_noise_m == 0.0015
    assert scenario.controller.position_stiffness == 0.04
    # Without the raft the wrench PD's nominal mass is the titanium sphere's, 4/3 pi r^3 gamma.
    assert scenario.controller.nominal_mass == pytest.approx(4.0 / 3.0 * np.pi * 0.02**3 * 4506.0)
    default = load_scenario(
        "square_copper_tank", scenario_text=reexamine_identification.tank_text(duration_s=100.0)
    )
    assert default.object.truth_model == "exact" and default.object.in_raft
    assert default.controller.policy == "wrench"


def _tank_spec():
    weights = np.array([1.0, 1.0, 0.0, 0.0, 0.0, 1e-3]) / 1e-8
    return ModelSpec(
        coefficients="experiment", added_mass_diagonal=RAFT_MASS_MATRIX_DIAGONAL, weights=weights
    )


def _batch(spec, rows=12):
    rng = np.random.default_rng(3)
    positions = np.column_stack([rng.uniform(-0.05, 0.05, (rows, 2)), np.zeros(rows)])
    sources = np.array([[0.1, 0.1, -0.08], [-0.1, 0.1, -0.08]])[rng.integers(0, 2, rows)]
    axes = rng.normal(size=(rows, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    data = IdentificationData(
        positions=positions,
        velocities=np.zeros((rows, 6)),
        source_positions=sources,
        omega_hats=axes,
        dipole_strengths=np.full(rows, 30.0),
        valid=np.ones(rows, bool),
        dt=0.5,
        command_valid=np.ones(rows, bool),
    )
    return prepare_batch(data, spec)


@pytest.mark.slow
def test_fig8_mechanism_at_fixed_x_linear_acceleration_is_r_free_only_without_the_raft():
    from analysis.paper.fig7_loss_landscape import predicted_accelerations

    variants = {v.key: v for v in reexamine_identification.BASIN_VARIANTS}
    base = _tank_spec()
    no_raft = reexamine_identification._basin_spec(
        base, variants["no_raft_in_model"], RAFT_MASS_MATRIX_DIAGONAL
    )
    assert np.all(no_raft.added_mass_diagonal == 0.0)
    angular_0 = reexamine_identification._basin_spec(
        base, variants["angular_weight_0"], RAFT_MASS_MATRIX_DIAGONAL
    )
    assert angular_0.weights[5] == 0.0 and angular_0.weights[0] == base.weights[0]
    # Same X = sigma mu0 f r^2: r doubled, sigma quartered.
    a, b = (0.02, 5.8e7), (0.04, 5.8e7 / 4.0)
    linear = slice(0, 2)
    free = [predicted_accelerations(p, _batch(no_raft), no_raft)[:, linear] for p in (a, b)]
    np.testing.assert_allclose(free[0], free[1], rtol=1e-9)
    raft = [predicted_accelerations(p, _batch(base), base)[:, linear] for p in (a, b)]
    # With the raft's fixed mass M: a_b / a_a = 8 (m_a + M) / (8 m_a + M), m = 4/3 pi r^3 gamma.
    m_a, raft_mass = 4.0 / 3.0 * np.pi * 0.02**3 * 8940.0, RAFT_MASS_MATRIX_DIAGONAL[0]
    expected = 8.0 * (m_a + raft_mass) / (8.0 * m_a + raft_mass)
    np.testing.assert_allclose(raft[1] / raft[0], expected, rtol=1e-9)
    # The yaw acceleration tells r apart even without the raft (inertia ~ r^5, torque ~ r^3).
    yaw = [predicted_accelerations(p, _batch(no_raft), no_raft)[:, 5] for p in (a, b)]
    np.testing.assert_allclose(yaw[1], yaw[0] / 4.0, rtol=1e-9)


NEEDED = (
    "fig7_loss_landscape.json",
    "fig8_sysid_robustness.json",
    "fig9_adaptive_spheres.json",
    *(f"reexam_{s}.json" for s in reexamine_identification.STUDIES),
)


def _committed():
    folder = ANALYSIS  # the committed results, in analysis/*/results/
    missing = [n for n in NEEDED if not committed_path(n).is_file()]
    assert not missing, f"committed study JSON missing from {folder}: {missing}"
    return folder


def test_findings_rows_are_well_formed_and_follow_the_json(tmp_path):
    folder = _committed()
    rows = findings_identification.findings(folder)
    assert len(rows) == 6
    for row in rows:
        assert set(row) == {"section", "paper", "ours", "verdict", "why", "sources"}
        assert row["verdict"] in ("agrees", "partly", "differs")
        assert all((ROOT / p).is_file() for p in row["sources"])
    for name in NEEDED:
        shutil.copy(committed_path(name), tmp_path / name)
    # A number changed in the JSON changes the row's text (nothing is typed in).
    prior = json.loads(committed_path("reexam_prior.json").read_text())
    changed = copy.deepcopy(prior)
    changed["cases"]["wrench"]["0"]["mean_position_error_mm"] = 77.7
    changed["cases"]["wrench"]["0"]["completed"] = False
    (tmp_path / "reexam_prior.json").write_text(json.dumps(changed))
    fig8 = json.loads(committed_path("fig8_sysid_robustness.json").read_text())
    fig8["cases"]["estimator"]["panels"]["full"]["fraction_in_global_minimum_region"] = 1.0
    (tmp_path / "fig8_sysid_robustness.json").write_text(json.dumps(fig8))
    rows = {r["section"]: r for r in findings_identification.findings(tmp_path)}
    assert "none 77.7 (wall)" in rows["5.5 / prior weight (Eq. 25)"]["ours"]
    assert "100 % reach" in rows["5.4 / Fig. 8"]["ours"]
    assert rows["5.4 / Fig. 8"]["verdict"] == "agrees"
    (tmp_path / "reexam_low_x.json").unlink()
    assert "5.4–5.5 / low-X object (titanium)" not in {
        r["section"] for r in findings_identification.findings(tmp_path)
    }


def test_fig7_and_fig8_scenarios_take_the_world_and_default_to_the_exact_sphere():
    from analysis.paper import fig7_loss_landscape, fig8_sysid_robustness

    assert fig7_loss_landscape.landscape_scenario(10.0).object.truth_model == "exact"
    assert fig7_loss_landscape.landscape_scenario(10.0, "fea").object.truth_model == "fea"
    assert (
        fig8_sysid_robustness.robustness_scenario(10.0, "physics").object.truth_model == "physics"
    )
    # The "ideal" identification of a physical world uses Eq. 1 fitted to physics.
    assert fig7_loss_landscape.WORLD_MODEL_SET["exact"] == "physics_fit"
    assert fig7_loss_landscape.WORLD_MODEL_SET["fea"] == "fea"


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_quick_study_writes_json_and_png_and_replot_needs_only_the_json(tmp_path):
    records = reexamine_identification.main(
        ["--quick", "--only", "low_x", "--workers", "1", "--out", str(tmp_path)]
    )
    saved = json.loads((tmp_path / "reexam_low_x.json").read_text())
    assert saved["settings"]["quick"] and saved["settings"]["trials"] == 1
    default = saved["cases"]["default"]
    assert default["completed"] and 0.0 <= default["saturation_fraction"] <= 1.0
    assert default["final_parameters"] == pytest.approx([0.02, 2.38e6])  # known titanium
    assert records["low_x"]["cases"]["default"] == default
    png = tmp_path / "reexam_low_x.png"
    png.unlink()
    shutil.rmtree(tmp_path / "sweeps")  # --replot runs nothing
    reexamine_identification.main(["--replot", "--only", "low_x", "--out", str(tmp_path)])
    assert png.stat().st_size > 0
    with pytest.raises(SystemExit, match="reexam_prior.json"):
        reexamine_identification.main(["--replot", "--only", "prior", "--out", str(tmp_path)])
