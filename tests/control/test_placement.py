"""eddy_drake/control/placement.py and ``eddy-drake place``: the optimiser never returns a worse worst case
than the default start, its layouts respect the mount, a mirror-symmetric task scores a layout and
its mirror image alike (the exact sphere is mirror-symmetric; the axis fit is not, so this checks
it), and the CLI writes a YAML that loads and runs the scored layout."""

import dataclasses
import json

import numpy as np
import pytest

from eddy_drake.cli import main as cli
from eddy_drake.control import authority, placement
from eddy_drake.scenario import build as scenario_build
from eddy_drake.scenario import placement_problem
from eddy_drake.scenario.loading import load_scenario

FAST = {"path_count": 6}


def _tank_problem(**kwargs):
    return placement_problem.problem_from_scenario(
        load_scenario("square_copper_tank"), **FAST, **kwargs
    )


def test_path_points_follow_the_path_and_keep_its_corners():
    trajectory = scenario_build.reference_trajectory(load_scenario("square_copper_tank"))
    points, arc = placement.path_points(trajectory, 9)
    assert np.all(np.diff(arc) > 0)
    for corner in trajectory.positions:
        assert np.min(np.linalg.norm(points - corner, axis=1)) < 1e-9
    # consecutive points are as far apart as their arc lengths say (a polyline, in order)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert np.all(steps <= np.diff(arc) + 1e-12)


@pytest.mark.slow
def test_never_worse_than_the_default_and_within_the_mount():
    problem = _tank_problem(margin=-0.02)
    result = placement.optimise(problem, total_starts=3, max_iterations=4, seed=1)
    default = placement.score(problem, problem.default_positions)
    assert default == pytest.approx(1.0)
    assert result.score >= default
    assert placement.score(problem, result.positions) == pytest.approx(result.score, rel=1e-12)
    p = result.positions
    assert np.all(np.abs(p[:, :2]) <= 0.13 + 1e-6)
    np.testing.assert_allclose(p[:, 2], -0.08)
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(p) for b in p[i + 1 :]]
    assert min(gaps) >= placement.DEFAULT_MIN_SEPARATION - 1e-6
    for start in result.starts:
        if start["refined_within_limits"]:
            assert start["refined_score"] <= result.score


@pytest.mark.slow
def test_shell_layouts_stay_on_the_shell():
    scenario = load_scenario("regulate_6dof_4_sources")
    problem = placement_problem.problem_from_scenario(scenario, radii=(0.09, 0.12), **FAST)
    result = placement.optimise(problem, total_starts=2, max_iterations=3)
    radius = np.linalg.norm(result.positions, axis=1)
    assert np.all((radius >= 0.09 - 1e-6) & (radius <= 0.12 + 1e-6))
    assert result.score >= placement.score(problem, problem.default_positions)


def test_mounts_describe_themselves_in_metres():
    plane = placement.PlaneMount(depth=-0.1, half_x=0.2, half_y=0.3, center=(0.01, 0.02))
    assert plane.describe() == {
        "kind": "plane",
        "depth_m": -0.1,
        "half_x_m": 0.2,
        "half_y_m": 0.3,
        "center_m": [0.01, 0.02],
        "min_separation_m": placement.DEFAULT_MIN_SEPARATION,
    }
    shell = placement.ShellMount(r_min=0.09, r_max=0.12, min_separation=0.05)
    assert shell.describe() == {
        "kind": "shell",
        "r_min_m": 0.09,
        "r_max_m": 0.12,
        "center_m": [0.0, 0.0, 0.0],
        "min_separation_m": 0.05,
    }
    assert json.loads(json.dumps(shell.describe())) == shell.describe()


@pytest.mark.slow
def test_a_mirror_symmetric_task_scores_the_mirror_image_alike():
    """The square task with every path point's image under x <-> y added (the square maps onto
    itself, its approach runs along the diagonal); the 12 planar directions and +-tau_z map onto
    themselves (a reflection flips tau_z)."""
    base = _tank_problem()
    path = np.vstack([base.path, base.path[:, [1, 0, 2]]])
    problem = dataclasses.replace(base, path=path, arc=None)
    result = placement.optimise(problem, total_starts=2, max_iterations=4)
    mirror = result.positions[:, [1, 0, 2]]
    assert placement.score(problem, mirror) == pytest.approx(result.score, rel=1e-9)
    # point by point: the image layout at the image point has the mirrored directions' values
    k = len(base.path)
    swap = np.r_[np.arange(k, 2 * k), np.arange(k)]
    angles = 2 * np.pi * np.arange(12) / 12
    image = [
        int(np.argmin(np.abs(np.angle(np.exp(1j * (np.pi / 2 - a - angles)))))) for a in angles
    ]
    image += [13, 12]  # +tau_z <-> -tau_z
    table, mirrored = problem.table(result.positions), problem.table(mirror)
    np.testing.assert_allclose(mirrored[swap][:, image], table, rtol=1e-8, atol=1e-15)


def test_the_objective_is_the_min_over_path_and_directions():
    """J of a layout against brute force: the 2000-axis grid of ``one_at_a_time`` per point."""
    problem = _tank_problem()
    layout = problem.default_positions * [0.7, 0.7, 1.0]
    grid = authority.one_at_a_time(
        layout,
        problem.path,
        problem.directions,
        radius=problem.radius,
        conductivity=problem.conductivity,
        max_dipole=problem.max_dipole,
        model=problem.model,
    )
    worst = [np.maximum(grid[:, g], 0).min() for g in problem.groups]
    np.testing.assert_allclose(problem.worst_cases(layout), worst, rtol=5e-3)


@pytest.mark.slow
def test_the_cli_writes_a_yaml_that_loads(tmp_path, capsys):
    out = tmp_path / "place"
    argv = ["place", "square_copper_tank", "--out", str(out), "--starts", "1"]
    assert cli.main(argv + ["--iterations", "3", "--path-points", "6"]) == 0
    summary = json.loads((out / "placement.json").read_text())
    placed = np.array(summary["placed"]["positions_m"])
    merged = load_scenario("square_copper_tank", scenario_text=(out / "placement.yaml").read_text())
    whole = load_scenario(out / "scenario.yaml")
    assert merged == whole
    np.testing.assert_allclose(scenario_build.source_layout(merged).positions, placed, atol=1e-12)
    assert summary["model"] == "exact" and summary["actuation"] == "one_at_a_time"
    assert summary["score"] >= 1.0
    assert (out / "placement.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--starts", "0"], "--starts"),
        (["--margin", "-0.2"], "--margin"),
        (["--depth", "0.0"], "--depth"),
        (["--scenario-text", "object: {shape: !Box {}}"], "object.shape"),
    ],
)
def test_clear_errors_name_the_flag_or_field(tmp_path, capsys, extra, field):
    argv = ["place", "square_copper_tank", "--out", str(tmp_path / "o")] + extra
    assert cli.main(argv) == 2
    assert field in capsys.readouterr().err


@pytest.mark.parametrize(
    "scenario, extra, flag",
    [
        ("regulate_6dof_4_sources", ["--radii", "0.02", "0.1"], "--radii"),  # inside the path
        ("regulate_6dof_4_sources", ["--margin", "0.01"], "--margin"),  # a tank flag
        ("square_copper_tank", ["--radii", "0.1", "0.2"], "--radii"),  # a 6-DOF flag
    ],
)
def test_a_mount_flag_that_does_not_fit_is_refused(tmp_path, capsys, scenario, extra, flag):
    assert cli.main(["place", scenario, "--out", str(tmp_path)] + extra) == 2
    assert flag in capsys.readouterr().err


def test_superposition_actuation_never_has_less_authority():
    """Every one-source command is a superposition command (the others at zero)."""
    scenario = load_scenario("regulate_6dof_4_sources")
    one = placement_problem.problem_from_scenario(scenario, path_count=3)
    both = placement_problem.problem_from_scenario(
        scenario, path_count=3, actuation="superposition"
    )
    assert both.actuation == "superposition" and one.actuation == "one_at_a_time"
    a, b = one.table(one.default_positions), both.table(both.default_positions)
    assert np.all(b >= a) and np.any(b > 1.5 * a)


@pytest.mark.slow
def test_another_count_and_the_controllers_model():
    """--count 3 under the tank (no default start: rings and random ones) and --model controller
    (the scenario's Table 1 set): the result has 3 sources within the mount."""
    scenario = load_scenario("square_copper_tank")
    problem = placement_problem.problem_from_scenario(scenario, count=3, model="controller", **FAST)
    assert problem.model == scenario.controller.coefficients == "experiment"
    result = placement.optimise(problem, total_starts=2, max_iterations=3)
    assert result.positions.shape == (3, 3)
    assert problem.mount.violation(result.positions) <= placement.FEASIBILITY_TOLERANCE
    assert result.score == pytest.approx(placement.score(problem, result.positions))
    assert all(s["start"] != "default" for s in result.starts)
