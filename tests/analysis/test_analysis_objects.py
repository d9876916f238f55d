"""Smoke tests of the §5.7/§5.8 and fault scripts on tiny cases, and the §5.8 trajectory knobs."""

import json

import numpy as np
import pytest

from analysis.beyond import faults
from analysis.paper import fig14_nonspherical, fig21_slower
from eddy_drake.scenario.build import initial_pose, reference_trajectory
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError


def test_slower_trajectory_skips_the_approach_and_doubles_every_segment():
    plain = reference_trajectory(load_scenario("square_copper_tank"))
    slow = reference_trajectory(
        load_scenario(
            "square_copper_tank", scenario_text="trajectory: {skip_approach: true, time_scale: 2}"
        )
    )
    # 360 s approach, then 4 x (60 s turn + 450 s edge) (scenario_build's shares of 2400 s)
    np.testing.assert_allclose(np.diff(plain.times), [360] + [60, 450] * 4)
    np.testing.assert_allclose(np.diff(slow.times), [120, 900] * 4)
    assert slow.times[0] == 0.0 and slow.end_time == pytest.approx(2 * (2400 - 360))
    np.testing.assert_allclose(slow.positions[0], [-0.05, -0.05, 0.0])
    np.testing.assert_allclose(slow.positions, plain.positions[1:])
    scenario = load_scenario(
        "square_copper_tank", scenario_text="trajectory: {skip_approach: true}"
    )
    np.testing.assert_allclose(initial_pose(scenario)[:3], [-0.05, -0.05, 0.0])
    with pytest.raises(ScenarioError, match="time_scale"):
        load_scenario("square_copper_tank", scenario_text="trajectory: {time_scale: 0}")


@pytest.mark.slow
def test_fig14_quick_structure(tmp_path):
    report = fig14_nonspherical.main(
        [
            "--quick",
            "--objects",
            "aluminum_extrusions",
            "--duration",
            "30",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    saved = json.loads((tmp_path / "fig14_nonspherical.json").read_text())
    assert saved["objects"].keys() == report["objects"].keys() == {"aluminum_extrusions"}
    for suffix in ("", "_errors", "_sources"):
        assert (tmp_path / f"fig14_nonspherical{suffix}.png").stat().st_size > 10_000
    (trial,) = saved["trials"]
    assert trial["completed"] and 0.0 <= trial["saturation_fraction"] <= 1.0
    assert 0.0 < trial["mean_position_error_m"] < 0.05
    assert abs(sum(trial["source_use_fraction"]) - 1.0) < 1e-9
    # Starts at the paper's initialisation and adapts inside the estimator's box.
    assert trial["path"]["radius"][0] == pytest.approx(0.01)
    assert 0.001 <= trial["median_parameters"]["radius"] <= 0.1
    # Calibration: every object is actuated more strongly than its plain lattice of spheres.
    for row in saved["authority_relative_to_copper_sphere"].values():
        assert row["calibrated"]["per_kg_ratio"] >= row["plain_lattice"]["per_kg_ratio"]


@pytest.mark.slow
def test_fig21_quick_structure(tmp_path):
    report = fig21_slower.main(
        ["--quick", "--duration", "15", "--workers", "1", "--out", str(tmp_path)]
    )
    assert (tmp_path / "fig21_slower.png").exists() and (
        tmp_path / "fig21_slower_paths.png"
    ).exists()
    assert set(report["cases"]) == {
        "slow/copper_scrap",
        "block_u_strong/aluminum_box",
        "block_u_weak/aluminum_box",
    }
    trials = {(t["group"], t["object"]): t for t in report["trials"]}
    slow = trials[("slow", "copper_scrap")]
    # The slower square starts at the first corner, not at the centre.
    np.testing.assert_allclose(
        [slow["path"]["x"][0], slow["path"]["y"][0]], [-0.05, -0.05], atol=1e-3
    )
    strong = report["settings"]["strong_initialisation"]
    assert trials[("block_u_strong", "aluminum_box")]["path"]["radius"][0] == pytest.approx(
        strong["initial_radius"]
    )
    assert trials[("block_u_weak", "aluminum_box")]["path"]["radius"][0] == pytest.approx(0.01)


@pytest.mark.slow
def test_faults_quick_structure(tmp_path):
    report = faults.main(
        [
            "--quick",
            "--duration",
            "45",
            "--burst-start",
            "10",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    assert (tmp_path / "faults.png").exists()
    summary = report["summary"]
    assert set(summary) == {
        "no fault",
        "source 0 failed, controller knows",
        "source 0 failed, controller unaware",
        "camera: 30 s blind",
    }
    burst = summary["camera: 30 s blind"]
    # Blind from 10 to 40 s: the field is off from the stale timeout (1 s) on, not before.
    assert 27.0 <= burst["field_off_in_burst_s"] <= 29.5
    assert summary["no fault"]["field_off_s"] < 1.0
    knows = [t for t in report["trials"] if t["case"].get("knows") is True]
    assert knows[0]["failed_source_command_fraction"] == 0.0


def test_fig21_slows_the_papers_objects_then_the_worst_others():
    """The paper's §5.8 objects (scrap, structure) and the cuboid always; then the two worst of
    the rest by wall hits, then saturation; never the sphere or the box (it gets the block U)."""

    def summary(failures, saturation):
        return {"failures": failures, "saturation_fraction": {"mean": saturation}}

    original = {
        "settings": {"seeds": 1},
        "objects": {
            "copper_sphere": summary(3, 1.0),
            "aluminum_box": summary(3, 1.0),
            "copper_scrap": summary(0, 0.1),
            "aluminum_structure": summary(0, 0.35),
            "copper_cuboid": summary(0, 0.05),
            "aluminum_cylinder": summary(0, 0.06),
            "aluminum_extrusions": summary(0, 0.07),
            "aluminum_box_iron_12g": summary(1, 0.9),
            "aluminum_box_iron_40g": summary(1, 1.0),
        },
        "trials": [{"seed": 0}],
    }
    chosen = fig21_slower.select_objects(original, 2, fig21_slower.FIXED_OBJECTS)
    assert chosen == [
        "copper_scrap",
        "aluminum_structure",
        "copper_cuboid",
        "aluminum_box_iron_40g",
        "aluminum_box_iron_12g",
    ]
    assert fig21_slower.select_objects(original, 1) == ["aluminum_box_iron_40g"]
    assert fig21_slower.original_seeds(original) == 1
    assert fig21_slower.original_seeds({"trials": [{"seed": 0}, {"seed": 2}]}) == 3
