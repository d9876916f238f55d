"""The sensitivity studies' measurements (analysis/sensitivity/reexam_objects.py) against independent numbers."""

import math

import numpy as np
import pytest

from analysis.beyond import detumble
from analysis.sensitivity import reexam_objects


def test_centred_mean_of_a_ramp_is_the_ramp_inside_and_the_half_window_mean_at_the_edge():
    t = np.arange(0.0, 101.0, 1.0)
    smooth = reexam_objects.centred_mean(t, t.copy(), 10.0)
    np.testing.assert_allclose(smooth[5:-5], t[5:-5])
    assert smooth[0] == pytest.approx(np.mean(np.arange(0.0, 6.0)))


def test_recovery_time_of_a_step_excursion():
    """Error 1 before the burst (band 1), 5 during it and until 358 s, 1 again from 360 s: the
    first centred 10 s window without a 5 is at 364 s (samples 2 s apart), and None when the
    series ends inside the hold."""
    t = np.arange(0.0, 600.0, 2.0)
    error = np.ones_like(t)
    error[(t >= 300.0) & (t < 360.0)] = 5.0  # burst 300-320 s, excursion until 360 s
    value, band, peak = reexam_objects.recovery_time(t, error, 300.0, 320.0, 10.0, 60.0)
    assert band == pytest.approx(1.0)
    assert peak == pytest.approx(5.0)
    assert value == pytest.approx(364.0 - 320.0)
    assert reexam_objects.recovery_time(t, error, 300.0, 320.0, 10.0, 300.0)[0] is None


@pytest.mark.slow
def test_world_equal_to_the_controllers_model_gives_torque_ratio_one():
    """With the world on the controller's own Table-1 set, every command's torque ratio is 1, and
    the spin then decays at the commanded rate (90 % near ln 10 / K_w)."""
    from eddy_drake.scenario.loading import load_scenario

    spin = detumble.sample_spins(1, 7)[0]
    text = detumble.scenario_text("6_sources", spin, 16.0, 0)
    text += "object: {truth_model: experiment}\ncontroller: {coefficients: experiment}\n"
    scenario = load_scenario(detumble.SCENARIO, scenario_text=text)
    result = reexam_objects.detumble_trial(scenario)
    ratios = result["ratios"]
    assert ratios["decay_steps"] > 10
    for key in ("torque", "force"):
        assert ratios[key]["q1"] == pytest.approx(1.0, abs=1e-9)
        assert ratios[key]["q3"] == pytest.approx(1.0, abs=1e-9)
    gain = scenario.controller.orientation_damping
    assert result["time_to_90_percent_s"] == pytest.approx(math.log(10.0) / gain, rel=0.15)


# ------------------------------------------------------------------------------------------
# The "choices" study: raft mass, sensing noise, PD gains.


def _leaves(tree, prefix=""):
    """Every leaf of a nested dict/list as {dotted path: value}."""
    if isinstance(tree, dict):
        out = {}
        for key, value in tree.items():
            out.update(_leaves(value, f"{prefix}.{key}" if prefix else str(key)))
        return out
    if isinstance(tree, (list, tuple)):
        out = {}
        for k, value in enumerate(tree):
            out.update(_leaves(value, f"{prefix}[{k}]"))
        return out
    if tree is None or isinstance(tree, (bool, int, float, str)):
        return {prefix: tree}
    return {prefix: repr(tree)}  # e.g. Drake's SimulatorConfig: compared by its fields' repr


def _resolved_choice_trials():
    import dataclasses

    resolved = {}
    for trial in reexam_objects.choice_trials(False):
        scenario = trial.resolve()[0]
        resolved[(trial.labels["case"], trial.labels["level"])] = (
            scenario,
            _leaves(dataclasses.asdict(scenario)),
        )
    return resolved


#: What each level must change, in the paper's / the scenarios' own numbers (typed in here, not
#: read from the study): raft 0.15 kg, noise 0.5 mm / 5 mrad, gains 0.01 s^-2 / 0.2 s^-1.
EXPECTED_CHANGES = {
    "raft mass x0.5": {"object.raft_mass_scale": 0.5},
    "raft mass x2": {"object.raft_mass_scale": 2.0},
    "sensing noise x0.1": {
        "sensing.sensor.position_noise_m": 5e-5,
        "sensing.sensor.orientation_noise_rad": 5e-4,
    },
    "sensing noise x3": {
        "sensing.sensor.position_noise_m": 1.5e-3,
        "sensing.sensor.orientation_noise_rad": 1.5e-2,
    },
    "gains soft (k/4, d/2)": {
        f"controller.{axis}_{kind}": value
        for axis in ("position", "orientation")
        for kind, value in (("stiffness", 0.0025), ("damping", 0.1))
    },
    "gains stiff (4k, 2d)": {
        f"controller.{axis}_{kind}": value
        for axis in ("position", "orientation")
        for kind, value in (("stiffness", 0.04), ("damping", 0.4))
    },
}


@pytest.mark.slow
def test_choice_levels_change_exactly_the_field_they_claim():
    """Every case's level differs from the same case's default in the claimed fields only, to the
    claimed values; the default is the shipped scenario's (0.5 mm, 5 mrad, k 0.01, d 0.2, raft 1)."""
    resolved = _resolved_choice_trials()
    cases = {case for case, _ in resolved}
    slow_cases = {
        f"{name}/{group}"
        for name in ("copper_cuboid", "aluminum_structure")
        for group in ("square", "slow")
    }
    assert (
        cases
        == {
            "copper_sphere",
            "copper_scrap",
            "aluminum_structure",
            "aluminum_box_iron_12g",
            "titanium_sphere",
            "6dof_2_sources",
            "6dof_6_sources",
        }
        | slow_cases
    )
    for case in cases:
        default = resolved[(case, "default")][1]
        assert default["sensing.sensor.position_noise_m"] == pytest.approx(5e-4)
        assert default["sensing.sensor.orientation_noise_rad"] == pytest.approx(5e-3)
        assert default["controller.position_stiffness"] == pytest.approx(0.01)
        assert default["controller.orientation_damping"] == pytest.approx(0.2)
        assert default["object.raft_mass_scale"] == 1.0
        levels = [level for c, level in resolved if c == case and level != "default"]
        if case in slow_cases:
            assert set(levels) == {"raft mass x2", "sensing noise x0.1", "gains stiff (4k, 2d)"}
        else:
            raft = case not in ("aluminum_box_iron_12g", "6dof_2_sources", "6dof_6_sources")
            assert any("raft" in level for level in levels) == raft
            assert len(levels) == (6 if raft else 4)
        for level in levels:
            leaves = resolved[(case, level)][1]
            changed = {k: v for k, v in leaves.items() if default.get(k) != v}
            assert set(changed) == set(EXPECTED_CHANGES[level]), (case, level)
            for key, value in EXPECTED_CHANGES[level].items():
                assert changed[key] == pytest.approx(value), (case, level, key)
    # §5.8's pair: the slower square skips the approach and doubles every segment's time, so it
    # lasts (1 - 360 / 2400) x 2400 x 2 = 4080 s against the §5.7 square's 2400 s.
    for name in ("copper_cuboid", "aluminum_structure"):
        square = resolved[(f"{name}/square", "default")][1]
        slow = resolved[(f"{name}/slow", "default")][1]
        assert square["simulation.duration_s"] == 2400.0
        assert slow["simulation.duration_s"] == pytest.approx(4080.0)
        changed = {k for k, v in slow.items() if square.get(k) != v}
        assert changed == {
            "simulation.duration_s",
            "trajectory.skip_approach",
            "trajectory.time_scale",
        }
        assert slow["trajectory.time_scale"] == 2.0 and slow["trajectory.skip_approach"] is True
    # The soft and stiff gains stay critically damped (d^2 = 4 k), as the shipped ones.
    for level in ("gains soft (k/4, d/2)", "gains stiff (4k, 2d)"):
        k = EXPECTED_CHANGES[level]["controller.position_stiffness"]
        d = EXPECTED_CHANGES[level]["controller.position_damping"]
        assert d**2 == pytest.approx(4.0 * k)


@pytest.mark.slow
def test_raft_mass_level_scales_the_worlds_and_the_controllers_raft():
    """At raft mass x2 the world's body is the object plus twice §5.1's raft
    diag(0.15, 0.15, 0.15 kg, 3.7e-4, 3.7e-4, 6.7e-4 kg m^2), and the controller adds the same."""
    from eddy_drake.scenario import build as scenario_build

    resolved = _resolved_choice_trials()
    paper_raft = np.array([0.15, 0.15, 0.15, 3.7e-4, 3.7e-4, 6.7e-4])
    for case in ("copper_sphere", "copper_scrap", "titanium_sphere"):
        base = scenario_build.rigid_object(resolved[(case, "default")][0]).mass_matrix_diagonal
        for level, scale in (("raft mass x0.5", 0.5), ("raft mass x2", 2.0)):
            scenario = resolved[(case, level)][0]
            body = scenario_build.rigid_object(scenario).mass_matrix_diagonal
            np.testing.assert_allclose(body - base, (scale - 1.0) * paper_raft, rtol=1e-9)
            np.testing.assert_allclose(
                scenario_build.added_mass_for_controller(scenario), scale * paper_raft
            )
    # The titanium sphere (r 20 mm, 4506 kg/m^3) plus the raft, independently.
    titanium = scenario_build.rigid_object(resolved[("titanium_sphere", "default")][0])
    mass = 4.0 / 3.0 * np.pi * 0.02**3 * 4506.0
    assert titanium.mass_matrix_diagonal[0] == pytest.approx(mass + 0.15, rel=1e-3)


def test_raft_mass_scale_out_of_range_names_the_field():
    from eddy_drake.scenario.loading import load_scenario
    from eddy_drake.scenario.schema import ScenarioError

    with pytest.raises(ScenarioError, match="object.raft_mass_scale"):
        load_scenario("square_copper_tank", scenario_text="object: {raft_mass_scale: 0.0}")


def _tank(completed=True, error=2.0, saturation=0.1, end=900.0):
    return {
        "completed": completed,
        "end_time_s": end,
        "mean_position_error_m": error * 1e-3,
        "mean_orientation_error_rad": 0.01,
        "saturation_fraction": saturation,
    }


def test_choice_findings_are_judged_per_level():
    """Synthetic trials: the summary applies each finding's stated test at every level."""
    rows = [
        ("copper_sphere", "default", _tank(error=1.0)),
        ("copper_sphere", "gains stiff (4k, 2d)", _tank(error=2.0)),
        ("copper_scrap", "default", _tank(error=2.5, saturation=0.1)),  # tracks
        ("copper_scrap", "gains stiff (4k, 2d)", _tank(error=2.5, saturation=0.96)),  # saturates
        ("aluminum_structure", "default", _tank(error=25.0)),  # 25x the sphere
        ("aluminum_structure", "gains stiff (4k, 2d)", _tank(error=3.0)),  # 1.5x: as the paper
        ("aluminum_box_iron_12g", "default", _tank(completed=False, end=12.0)),
        ("aluminum_box_iron_12g", "gains stiff (4k, 2d)", _tank()),
        ("titanium_sphere", "default", _tank(error=1.5, saturation=0.99)),
        ("titanium_sphere", "gains stiff (4k, 2d)", _tank(error=1.5, saturation=0.5)),
    ]
    results = [
        {"case": case, "level": level, "choice": level.split(" ")[0], **row}
        for case, level, row in rows
    ]
    t = np.linspace(0.0, 600.0, 601)
    for count, level, error in ((2, "default", 3e-3), (6, "default", 2e-3), (6, "x", 1e-4)):
        results.append(
            {
                "case": f"6dof_{count}_sources",
                "level": level,
                "choice": "noise",
                "time": t,
                "trajectory_position_error_m": np.full_like(t, error),
                "trajectory_orientation_error_rad": np.zeros_like(t),
            }
        )
    # §5.8: slower square 20 % better than the square (improved: the finding fails), 10 % better
    # (it survives), or into the wall (survives).
    for level, square, slow in (
        ("default", _tank(error=10.0), _tank(error=9.0)),
        ("gains stiff (4k, 2d)", _tank(error=10.0), _tank(error=8.0)),
        ("raft mass x2", _tank(error=10.0), _tank(completed=False, error=1.0)),
    ):
        for group, row in (("square", square), ("slow", slow)):
            results.append({"case": f"copper_cuboid/{group}", "level": level, "choice": "x", **row})
    study = reexam_objects.summarize_choices(results, 900.0)
    assert study["findings"]["slower_copper_cuboid"]["survives_at"] == {
        "default": True,
        "gains stiff (4k, 2d)": False,
        "raft mass x2": True,
    }
    assert "slower_aluminum_structure" not in study["findings"]  # did not run
    findings = study["findings"]
    for name in ("scrap", "structure", "iron_12g", "titanium"):
        assert findings[name]["survives_at"] == {
            "default": True,
            "gains stiff (4k, 2d)": False,
        }, name
        assert findings[name]["fails_at"] == ["gains stiff (4k, 2d)"]
        assert not findings[name]["survives_everywhere"]
    # "x" has no 2-source reference: not judged.
    assert findings["six_sources"]["survives_at"] == {"default": True}
    assert findings["two_sources"]["survives_at"] == {"default": True}  # 3 mm <= 3 x 2 mm
    assert study["cases"]["6dof_6_sources"]["default"]["trajectory_position_error_mm"] == (
        pytest.approx(2.0)
    )


@pytest.mark.slow
def test_choices_quick_run_writes_the_study_and_its_figure(tmp_path):
    study = reexam_objects.main(
        ["--quick", "--only", "choices", "--workers", "1", "--out", str(tmp_path)]
    )
    choices = study["choices"]
    assert (tmp_path / "reexam_objects_choices.png").exists()
    assert set(choices["findings"]) == {"scrap", "titanium", "six_sources", "two_sources"}
    assert set(choices["findings"]["scrap"]["survives_at"]) == {"default", "raft mass x0.5"}
    for name in ("titanium", "six_sources", "two_sources"):
        assert set(choices["findings"][name]["survives_at"]) == {"default"}
    sphere = choices["cases"]["copper_sphere"]
    assert sphere["default"]["end_time_s"] == pytest.approx(30.0)
