"""The grid of models of the object: its order, its summary against hand-made trials, a tiny run
that resumes and a ``--partial`` summary of it."""

import json

import pytest

from analysis.beyond import known_shape, model_grid
from analysis.findings import object_models
from eddy_drake.scenario.loading import load_scenario


def test_the_goals_trials_come_first_over_every_seed_and_the_baseline_has_the_papers_model_only():
    objects = ["copper_sphere", "copper_cuboid", "aluminum_structure"]
    models = ["sphere", "response"]
    order = model_grid.trial_order(objects, models, ["one_at_a_time", "superposition"], range(2))
    # 2 seeds x (the baseline's sphere + 2 objects x 2 models) x 2 actuations
    assert len(order) == 2 * (1 + 2 * 2) * 2
    assert not [k for k in order if k[0] == "copper_sphere" and k[1] != "sphere"]
    # The hard object and the baseline over both seeds first (seed 0 one at a time leading),
    # then the compact object.
    assert order[:3] == [
        ("aluminum_structure", "sphere", "one_at_a_time", 0),
        ("aluminum_structure", "response", "one_at_a_time", 0),
        ("copper_sphere", "sphere", "one_at_a_time", 0),
    ]
    goal_objects = 2 * (1 + 2) * 2  # 2 seeds x (the baseline + the hard object's 2 models) x 2
    assert all(k[0] != "copper_cuboid" for k in order[:goal_objects])
    assert all(k[0] == "copper_cuboid" for k in order[goal_objects:])
    assert [k[3] for k in order[:goal_objects]] == sorted(k[3] for k in order[:goal_objects])


def test_each_model_and_actuation_resolves_to_the_scenario_it_names():
    base = model_grid.fig14.BASE_SCENARIO

    def scenario(model, actuation):
        overrides = model_grid.fig14.merged(
            model_grid.fig14.object_overrides("aluminum_box"),
            model_grid.model_overrides(model, actuation),
        )
        return load_scenario(base, scenario_text=json.dumps(overrides))

    sphere = scenario("sphere", "one_at_a_time")
    assert sphere.controller.object_model == "sphere" and sphere.estimator.enabled
    assert sphere.estimator.initial_radius == 0.01 and sphere.estimator.seed == "none"
    assert scenario("seeded", "one_at_a_time").estimator.seed == "shape"
    tensor = scenario("tensor", "superposition")
    assert (tensor.estimator.model, tensor.controller.object_model) == ("tensor", "tensor")
    assert tensor.estimator.seed == "none" and tensor.controller.actuation == "superposition"
    assert scenario("tensor_seeded", "one_at_a_time").estimator.seed == "shape"
    response = scenario("response", "superposition")
    assert response.controller.object_model == "response"
    assert response.controller.actuation == "superposition" and not response.estimator.enabled
    # The blocks are copies: a grid's change never leaks into the scripts it borrows them from.
    assert "actuation" not in known_shape.model_overrides("response")["controller"]


def _trial(name, model, seed, error_mm, completed=True, actuation="one_at_a_time"):
    return {
        "object": name,
        "model": model,
        "actuation": actuation,
        "seed": seed,
        "mean_position_error_m": error_mm * 1e-3,
        "completed": completed,
        "end_time_s": 2400.0 if completed else 300.0,
        "saturation_fraction": 0.5,
    }


def test_the_summary_averages_the_seeds_and_judges_the_goals():
    results = [
        _trial("copper_sphere", "sphere", 0, 1.0),
        _trial("copper_sphere", "sphere", 1, 3.0),  # the baseline: 2 mm
        _trial("aluminum_structure", "response", 0, 3.0),
        _trial("aluminum_structure", "response", 1, 5.0),  # 4 mm: 2x, within the goal
        _trial("aluminum_box", "sphere", 0, 20.0),
        _trial("aluminum_box", "sphere", 1, 30.0, completed=False),
    ]
    summary = model_grid.summarise(results)
    assert summary["copper_sphere_error_m"] == pytest.approx(2e-3)
    cells = {(c["object"], c["model"]): c for c in summary["cells"]}
    frame = cells["aluminum_structure", "response"]
    assert frame["mean_position_error_m"] == pytest.approx(4e-3)
    assert frame["error_over_copper_sphere"] == pytest.approx(2.0)
    box = cells["aluminum_box", "sphere"]
    assert box["completed"] == 1 and box["earliest_wall_hit_s"] == 300.0
    assert box["max_seed_position_error_m"] == pytest.approx(30e-3)
    goals = {(g["object"], g["model"]): g for g in summary["goals"]}
    assert goals["aluminum_structure", "response"] == {
        "object": "aluminum_structure",
        "model": "response",
        "actuation": "one_at_a_time",
        "no_wall_hit": True,
        "within_ratio": True,
        "ratio": pytest.approx(2.0),
    }
    assert goals["aluminum_box", "sphere"]["no_wall_hit"] is False
    assert goals["aluminum_box", "sphere"]["within_ratio"] is False


@pytest.mark.slow
def test_a_tiny_grid_runs_resumes_and_summarises_its_finished_trials(tmp_path, capsys):
    argv = ["--objects", "copper_sphere", "aluminum_structure", "--models", "sphere", "response"]
    argv += ["--actuations", "one_at_a_time", "--duration", "3", "--seeds", "1"]
    argv += ["--workers", "1", "--out", str(tmp_path)]
    payload = model_grid.main(argv)
    assert payload["trials_done"] == payload["planned_trials"] == 3
    assert (tmp_path / "model_grid.png").stat().st_size > 0
    capsys.readouterr()
    again = model_grid.main(argv)  # resumes: every trial reused, none run
    assert "0 trials run, 3 reused" in capsys.readouterr().err
    assert again["trials"] == payload["trials"]
    partial = model_grid.main([*argv, "--partial"])
    assert partial["partial"] and partial["trials_done"] == 3
    assert partial["summary"] == payload["summary"]
    rows = object_models.findings(tmp_path)
    (row,) = rows
    assert row["section"].startswith("§6 (beyond)") and "3 of 3 planned trials" in row["ours"]


def test_a_partial_summary_of_a_folder_without_the_grid_is_one_line(tmp_path):
    with pytest.raises(SystemExit, match=r"^model_grid --partial: .*no sweep\.json here") as stop:
        model_grid.main(["--partial", "--out", str(tmp_path)])
    assert "\n" not in str(stop.value)


def test_the_order_2_runs_are_the_grids_superposed_seeded_tensor_at_order_2():
    from analysis.beyond import superposed_tensor_order as order_runs

    jobs = order_runs.jobs_for(["aluminum_box_iron_40g"], range(2), 2400.0)
    grid = model_grid.jobs_for(
        ["aluminum_box_iron_40g"], ["tensor_seeded"], ["superposition"], range(2), 2400.0
    )
    assert [j["seed"] for j in jobs] == [g["seed"] for g in grid] == [0, 1]
    for job, twin in zip(jobs, grid, strict=True):
        changed = json.loads(json.dumps(job["overrides"]))
        assert changed["estimator"].pop("tensor_order") == 2
        assert changed == json.loads(json.dumps(twin["overrides"]))  # nothing else differs
        scenario = load_scenario(
            model_grid.fig14.BASE_SCENARIO, scenario_text=json.dumps(job["overrides"])
        )
        assert scenario.estimator.tensor_order == 2 and scenario.estimator.seed == "shape"
        assert scenario.controller.actuation == "superposition"


def test_the_figure_names_every_model_even_when_the_first_object_has_only_one(
    monkeypatch, tmp_path
):
    results = [
        _trial("copper_sphere", "sphere", 0, 2.0),
        _trial("aluminum_box", "sphere", 0, 20.0),
        _trial("aluminum_box", "response", 0, 2.0),
        _trial("aluminum_box", "response", 0, 2.0, actuation="superposition"),
    ]
    figures = []
    monkeypatch.setattr(model_grid, "save_figure", lambda figure, path: figures.append(figure))
    model_grid.plot(model_grid.summarise(results), tmp_path / "grid.png")
    labels = [text.get_text() for text in figures[0].axes[0].get_legend().get_texts()]
    assert {"sphere, one at a time", "response, one at a time", "response, superposition"} <= set(
        labels
    )


def test_the_order_2_runs_read_the_grid_beside_them_before_the_committed_one(tmp_path):
    from analysis.beyond import superposed_tensor_order as order_runs
    from analysis.common.results import committed_path

    assert order_runs.grid_file(tmp_path) == committed_path("model_grid.json")
    cell = {"object": "aluminum_box_iron_40g", "model": "tensor_seeded"}
    cells = [
        dict(cell, actuation="superposition", mean_position_error_m=0.004),
        dict(cell, actuation="one_at_a_time", mean_position_error_m=0.002),
        {"object": model_grid.BASELINE, "model": "sphere", "actuation": "one_at_a_time"},
    ]
    settings = {"duration_s": 60.0, "seeds": 1, "quick": True}
    (tmp_path / "model_grid.json").write_text(
        json.dumps({"settings": settings, "summary": {"cells": cells}})
    )
    path = order_runs.grid_file(tmp_path)
    assert path == tmp_path / "model_grid.json"
    found, found_settings = order_runs.grid_cells(path)
    assert found_settings == settings
    assert found["aluminum_box_iron_40g"]["mean_position_error_m"] == 0.004  # superposed only
    assert set(found) == {"aluminum_box_iron_40g", model_grid.BASELINE}
    assert order_runs.grid_cells(tmp_path / "missing.json") == ({}, {})
