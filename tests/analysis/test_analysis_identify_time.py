"""Smoke tests of the §6 identifiability and time-scaling studies on tiny cases: files, JSON
structure and the properties the studies rest on (the time-scaled clock never runs ahead of the
nominal one, the dither runs in the excitation records, the density is a third parameter)."""

import json

import pytest

from analysis.sensitivity import identifiability, time_scaling

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::RuntimeWarning")]


def test_time_scaling_quick(tmp_path):
    time_scaling.main(["--quick", "--square", "60", "--workers", "1", "--out", str(tmp_path)])
    saved = json.loads((tmp_path / "time_scaling.json").read_text())
    assert (tmp_path / "time_scaling.png").stat().st_size > 0
    rows = saved["summary"]["aluminum_box"]
    assert set(rows) == {"fixed", "time_scaled", "hand_slowed"}
    assert rows["hand_slowed"]["nominal_duration_s"] == pytest.approx(
        2 * rows["fixed"]["nominal_duration_s"]
    )
    for trial in saved["trials"]:
        assert 0.0 <= trial["object_progress"] <= 1.0
        if trial["timing"] == "time_scaled":
            assert 0.1 - 1e-9 <= trial["min_rate"] <= trial["mean_rate"] <= 1.0
            done = trial["completion_time_s"]
            assert done is None or done >= trial["nominal_duration_s"] - 1e-9  # never ahead
        else:
            assert trial["mean_rate"] == 1.0


def test_identifiability_quick(tmp_path):
    identifiability.main(
        [
            "--quick",
            "--record",
            "60",
            "--duration",
            "40",
            "--starts",
            "3",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    saved = json.loads((tmp_path / "identifiability.json").read_text())
    assert (tmp_path / "identifiability.png").stat().st_size > 0
    dithered = [b for b in saved["basins"] if b["dither"]][0]
    nominal = [b for b in saved["basins"] if not b["dither"]][0]
    assert 0.0 < dithered["max_dither_offset_m"] <= 0.006 + 1e-9
    assert nominal["max_dither_offset_m"] is None
    for basin in saved["basins"]:
        assert len(basin["models"]["fixed"]["full_batch_optimum"]) == 2
        assert len(basin["models"]["density"]["full_batch_optimum"]) == 3
        for model in basin["models"].values():
            for panel in model["panels"].values():
                assert 0.0 <= panel["fraction_in_global_minimum_region"] <= 1.0
    configs = {r["config"]: r for r in saved["adaptive"]}
    assert set(configs) == {"fixed", "fixed+excitation", "density", "density+excitation"}
    assert configs["fixed"]["median_parameters"]["density"] == 8940.0
    assert configs["fixed+excitation"]["excitation_share"] > 0.0
    assert configs["fixed"]["excitation_share"] == 0.0
