"""The frame study (analysis/sensitivity/frame_loop_study.py, quick): one Table 1 sphere explains a sphere's
wrench over the tank task but not the closed loop's (shipped FEM response, no FEM run)."""

import json

import pytest

from analysis.sensitivity import frame_loop_study


@pytest.mark.slow
def test_one_sphere_explains_a_sphere_but_not_the_loop(tmp_path):
    record = frame_loop_study.main(["--quick", "--out", str(tmp_path)])
    on_disk = json.loads((tmp_path / "frame_loop_study_quick.json").read_text())
    assert on_disk["samples"] == record["samples"] > 0
    sphere = record["cases"]["copper_sphere (exact)"]
    frame = record["cases"]["aluminum_structure (exact: FEM loop)"]
    assert sphere["planar_misfit"] < 0.05  # Table 1's experiment set against the exact sphere
    assert frame["planar_misfit"] > 0.2
    # The loop barely yaws: any sphere fitted to its wrench predicts several times its yaw torque.
    assert frame["yaw_torque_world_over_model_rms"] < 0.5
    assert 0.7 < sphere["yaw_torque_world_over_model_rms"] < 1.3
