"""Sweeps: spec expansion, content keys, resuming after SIGKILL without orphans, Dask and Ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from eddy_drake.cli import main as cli
from eddy_drake.runs.sweep import load_records, run_sweep, trial_path
from eddy_drake.runs.sweep_spec import Trial, aggregate, expand, merge_texts
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
#: Tiny trials: 8 s of the tank task, so a sweep of several runs quickly.
TINY = "simulation: {duration_s: 8.0, log_period_s: 0.5}"


def _spec(**extra) -> dict:
    spec = {
        "name": "tiny",
        "scenario": "square_copper_tank",
        "scenario_text": TINY,
        "seeds": 2,
        "grid": {"controller.model": ["continuous", "discrete"]},
    }
    spec.update(extra)
    return spec


def _results(out: Path) -> dict:
    """{key: result} of a sweep folder (the timing, which varies, is not part of a result)."""
    return {r["key"]: r["result"] for r in load_records(out)}


def test_expansion_is_grid_times_draws_times_seeds_and_seeded():
    spec = _spec(
        random={
            "draws": 3,
            "seed": 5,
            "fields": {
                "object.shape.radius": {"uniform": [0.015, 0.025]},
                "trajectory.half_size": {"log_uniform": [0.03, 0.06]},
                "controller.coefficients": {"choice": ["fea", "experiment"]},
            },
        }
    )
    trials = expand(spec)
    assert len(trials) == 2 * 3 * 2
    radii = [t.labels["object.shape.radius"] for t in trials]
    assert all(0.015 <= r <= 0.025 for r in radii)
    assert len(set(radii)) == 3  # one value per draw, shared by its seeds and grid points
    assert [t.labels for t in expand(spec)] == [t.labels for t in trials]
    scenario = trials[0].resolve()[0]
    assert scenario.object.shape.radius == radii[0]
    assert scenario.simulation.duration_s == 8.0  # the spec's scenario_text under the axes
    assert [t.seed for t in trials[:2]] == [0, 1]


def test_rotation_draws_are_uniform_on_so3():
    spec = _spec(
        grid={},
        seeds=1,
        random={
            "draws": 400,
            "fields": {"trajectory.initial_rotation_vector": {"rotation": "uniform"}},
        },
    )
    angles = np.array(
        [np.linalg.norm(t.labels["trajectory.initial_rotation_vector"]) for t in expand(spec)]
    )
    # Haar measure on SO(3): the angle's density is (1 - cos a) / pi, whose mean is pi/2 + 2/pi.
    assert abs(angles.mean() - (np.pi / 2 + 2 / np.pi)) < 0.08
    assert angles.max() <= np.pi + 1e-9


@pytest.mark.parametrize(
    "change, field",
    [
        ({"grid": {"controller.modle": ["wrench"]}}, "controller.modle"),
        ({"seeds": 0}, "seeds"),
        (
            {"random": {"draws": 2, "fields": {"object.shape.radius": {"gauss": [0, 1]}}}},
            "object.shape.radius",
        ),
        ({"scenario_text": "controller: {policy: telepathy}"}, "controller.policy"),
        ({"trial": "no_colon"}, "trial"),
        ({"sed": 1}, "sed"),
    ],
)
def test_bad_specs_name_the_field(change, field, tmp_path):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        trials = expand(_spec(**change))
        run_sweep(trials, tmp_path, progress=False)


def test_overrides_merge_deeply_and_keep_tags():
    text = merge_texts(
        "controller: {policy: wrench, model: discrete}", {"controller": {"model": "continuous"}}
    )
    assert "policy: wrench" in text and "model: continuous" in text
    tagged = merge_texts("a: !Sphere {radius: 1}", {"a": {"radius": 2}}, {"b": [1]})
    assert "!Sphere" in tagged and "radius: 2" in tagged


def test_key_follows_the_resolved_scenario_not_its_spelling():
    a = Trial("square_copper_tank", "controller: {model: discrete}", seed=3)
    b = Trial("square_copper_tank", "controller:\n  model: discrete\nsimulation: {seed: 3}", seed=3)
    c = Trial("square_copper_tank", "controller: {model: discrete}", seed=4)
    default = Trial("square_copper_tank", "controller: {model: continuous}", seed=3)
    assert a.key() == b.key()
    assert a.key() != c.key()
    assert default.key() == Trial("square_copper_tank", "", seed=3).key()  # continuous is default


@pytest.mark.slow
def test_rerun_skips_finished_trials_and_the_report_is_rebuilt_from_files(tmp_path):
    trials = expand(_spec(seeds=1))
    first = run_sweep(trials, tmp_path, workers=1, progress=False)
    assert first["ran"] == 2 and first["done"] == 2 and first["failed"] == 0
    again = run_sweep(trials, tmp_path, workers=1, progress=False)
    assert again["ran"] == 0 and again["done"] == 2
    rows = aggregate(load_records(tmp_path), by=["controller.model"])
    assert sorted(r["controller.model"] for r in rows) == ["continuous", "discrete"]
    assert all(r["trials"] == 1 and r["failed"] == 0 for r in rows)
    # The table and plots from the files alone, through the CLI.
    assert cli.main(["sweep", str(tmp_path), "--report"]) == 0
    for name in ("report.md", "report.csv", "trials.csv", "report.png", "trajectories.png"):
        assert (tmp_path / name).stat().st_size > 0
    record = json.loads(trial_path(tmp_path, load_records(tmp_path)[0]["key"]).read_text())
    assert record["timing"]["peak_rss_mb"] > 0 and "controller:" in record["scenario_yaml"]


@pytest.mark.slow
def test_a_rerun_reuses_the_plan_keys_unless_a_base_scenario_changed(tmp_path, monkeypatch):
    base = tmp_path / "base.yaml"
    base.write_text((ROOT / "eddy_drake/scenario/scenarios/square_copper_tank.yaml").read_text())
    trials = [Trial(str(base), TINY, seed) for seed in (0, 1)]
    out = tmp_path / "out"
    run_sweep(trials, out, workers=1, progress=False)

    def no_resolving(self):
        raise AssertionError("resolved again")

    with monkeypatch.context() as patch:
        patch.setattr(Trial, "resolve", no_resolving)
        assert run_sweep(trials, out, workers=1, progress=False)["ran"] == 0
    # The base file edited: keys recomputed; a comment leaves the scenarios (and keys) as they were,
    # a longer square is another scenario.
    base.write_text(base.read_text() + "\n# a comment\n")
    assert run_sweep(trials, out, workers=1, progress=False)["ran"] == 0
    text = base.read_text()
    base.write_text(text.replace("duration_s: 2400.0         # the paper", "duration_s: 2000.0  #"))
    assert run_sweep(trials, out, workers=1, progress=False)["ran"] == 2


def test_a_failing_trial_is_recorded_and_retried(tmp_path):
    trials = [Trial("square_copper_tank", TINY, 0, function=f"{__name__}:_raises")]
    stats = run_sweep(trials, tmp_path, workers=1, progress=False)
    assert stats["failed"] == 1 and stats["done"] == 0
    (failed,) = (tmp_path / "failed").glob("*.json")
    assert "deliberately" in json.loads(failed.read_text())["error"]
    assert run_sweep(trials, tmp_path, workers=1, progress=False)["ran"] == 1  # retried


def _raises(scenario):
    raise RuntimeError("deliberately")


def _dies(scenario):
    os._exit(3)  # as a worker killed by the OOM killer would


@pytest.mark.slow
def test_a_dead_worker_fails_its_trials_without_stopping_the_sweep(tmp_path):
    trials = [Trial("square_copper_tank", TINY, s, function=f"{__name__}:_dies") for s in (0, 1)]
    stats = run_sweep(trials, tmp_path, workers=2, progress=False)
    assert stats["failed"] == 2 and stats["done"] == 0
    errors = [json.loads(p.read_text())["error"] for p in (tmp_path / "failed").glob("*.json")]
    assert len(errors) == 2 and all("lost this trial" in e for e in errors)


def test_cli_user_errors_exit_2_with_one_line_naming_the_field(tmp_path, capsys):
    spec = tmp_path / "bad.yaml"
    spec.write_text("scenario: square_copper_tank\ngrid: {controller.polcy: [wrench]}\n")
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "controller.polcy" in error
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err


def _children(pid: int) -> list[int]:
    children = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        children += [int(c) for c in (task / "children").read_text().split()]
    return children


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in status


def _interrupt_midway(command, out, env, sig, at_least: int):
    """Starts the sweep, sends ``sig`` once ``at_least`` trials are on disk; returns (return code,
    the pool's worker pids, trials on disk)."""
    process = subprocess.Popen(
        [*command, "--out", str(out)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and len(list(out.glob("trials/*.json"))) < at_least:
            time.sleep(0.05)
        workers = _children(process.pid)
        process.send_signal(sig)
        code = process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    # The workers poll their parent every 0.2 s; the margin is for a heavily loaded machine.
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), f"orphaned workers after signal {sig}"
    return code, workers, len(list(out.glob("trials/*.json")))


@pytest.mark.slow
def test_sigterm_and_sigkill_midway_leave_no_orphans_and_resume_gives_identical_results(tmp_path):
    spec = _spec(seeds=4)  # 8 trials
    spec_path = tmp_path / "spec.yaml"
    spec_path.write_text(json.dumps(spec))
    killed = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    command = [
        sys.executable,
        "-m",
        "eddy_drake.cli.main",
        "sweep",
        str(spec_path),
        "--workers",
        "2",
    ]
    # SIGTERM: a clean stop (exit 130), the pool's workers stopped.
    code, workers, first = _interrupt_midway(command, killed, env, signal.SIGTERM, 1)
    assert code == 130 and workers and 1 <= first < 8, (code, workers, first)
    # SIGKILL of the resumed run: the workers notice their parent is gone and exit.
    code, workers, second = _interrupt_midway(command, killed, env, signal.SIGKILL, first + 1)
    assert code == -signal.SIGKILL and second >= first
    resumed = subprocess.run([*command, "--out", str(killed)], env=env, capture_output=True)
    assert resumed.returncode == 0, resumed.stderr.decode()[-2000:]
    # An uninterrupted run in this process, for comparison.
    stats = run_sweep(expand(spec), tmp_path / "whole", workers=1, progress=False)
    assert stats["done"] == 8
    assert _results(killed) == _results(tmp_path / "whole")


def _check_engine_gives_the_local_results(tmp_path, trials, executor, workers, done):
    run_sweep(trials, tmp_path / "local", workers=1, progress=False)
    stats = run_sweep(
        trials, tmp_path / executor, executor=executor, workers=workers, progress=False
    )
    assert stats["done"] == done and stats["failed"] == 0
    assert _results(tmp_path / executor) == _results(tmp_path / "local")


@pytest.mark.slow
def test_dask_local_cluster_gives_the_local_results(tmp_path):
    pytest.importorskip("distributed")
    trials = expand(_spec(seeds=1))
    _check_engine_gives_the_local_results(tmp_path, trials, "dask", workers=2, done=2)


@pytest.mark.slow
def test_ray_local_gives_the_local_results(tmp_path):
    pytest.importorskip("ray")
    trials = expand(_spec(seeds=1, grid={"controller.model": ["discrete"]}))
    _check_engine_gives_the_local_results(tmp_path, trials, "ray", workers=1, done=1)


@pytest.mark.slow
def test_bench_sweep_smoke(tmp_path):
    from analysis.benchmarks import bench_sweep

    result = bench_sweep.main(
        ["--engines", "local", "--trials", "2", "--duration", "5", "--paper-trials", "1"]
        + ["--out", str(tmp_path)]
    )
    assert [r["workers"] for r in result["rows"]] == [1, 2]
    assert all(r["failed"] == 0 and r["trials"] == 2 for r in result["rows"])
    assert 50.0 < result["rows"][0]["peak_rss_mb_max"] < 4000.0
    assert (tmp_path / "bench_sweep.json").exists()


@pytest.mark.slow
def test_fig6_partial_summary_is_rebuilt_from_the_finished_trials(tmp_path):
    from analysis.paper import fig6_model_comparison as fig6

    argv = ["--trials", "2", "--duration", "20", "--workers", "1", "--out", str(tmp_path)]
    trials = fig6.make_trials(2, 20.0, 2024, 20.0 / 3)
    run_sweep(trials[:6], fig6_folder := tmp_path / "sweeps" / fig6.NAME, workers=1, progress=False)
    # The plan lists all 8 trials (as a run stopped midway would): pose 0 complete, pose 1 not.
    from eddy_drake.runs.sweep import prepare

    prepare(trials, fig6_folder)
    fig6.main([*argv[:-2], "--partial", "--out", str(tmp_path)])
    payload = json.loads((tmp_path / f"{fig6.NAME}_partial.json").read_text())
    assert payload["complete_poses"] == 1 and payload["planned_poses"] == 2
    assert payload["trials_done"] == 6 and len(payload["trials"]) == 4
    assert {t["pose_index"] for t in payload["trials"]} == {0}
    assert (tmp_path / f"{fig6.NAME}_partial.png").stat().st_size > 0
    assert payload["settings"] == {"truth_model": "exact", "controller_coefficients": "experiment"}
    # Every record names the commit that computed it (this test runs from a git checkout).
    assert sum(payload["trials_per_commit"].values()) == 6
    commit = next(iter(payload["trials_per_commit"]))
    assert len(commit) == 40 and int(commit, 16) >= 0


def test_fig6_world_option_sets_the_truth_and_the_controllers_table_1_set():
    from analysis.paper import fig6_model_comparison as fig6

    worlds = {
        world: fig6.world_settings(fig6.make_trials(1, 20.0, 2024, 5.0, world)[0])
        for world in ("exact", "fea")
    }
    # exact: the physical world, the controller on the shipped scenario's own set (model error).
    base = load_scenario("regulate_6dof_4_sources")
    assert worlds["exact"] == {
        "truth_model": "exact",
        "controller_coefficients": base.controller.coefficients,
    }
    assert worlds["fea"] == {"truth_model": "fea", "controller_coefficients": "fea"}
    with pytest.raises(SystemExit):  # argparse names the bad choice
        fig6.main(["--world", "nonsense", "--quick"])


def test_script_trials_name_their_module_also_under_python_m(monkeypatch):
    import types

    from analysis.common.runner import trial_function

    main = types.ModuleType("__main__")
    main.__spec__ = types.SimpleNamespace(name="analysis.paper.fig6_model_comparison")
    monkeypatch.setitem(sys.modules, "__main__", main)
    assert trial_function("__main__", "trial") == "analysis.paper.fig6_model_comparison:trial"
    assert (
        trial_function("analysis.beyond.faults", "run_trial") == "analysis.beyond.faults:run_trial"
    )


@pytest.mark.slow
def test_local_pool_replaces_its_workers_after_a_block_of_trials(tmp_path):
    """pydrake keeps each trial's diagram alive in its worker: the pool is renewed after each
    block of workers * trials_per_worker trials, and every trial still completes. Within a block
    one worker may take more than its share (the pool spawns its processes on demand), so the
    check is that no process serves two blocks."""
    from eddy_drake.runs.sweep import LocalExecutor, prepare

    trials = [
        Trial("square_copper_tank", "simulation: {duration_s: 1.0}", seed=s) for s in range(4)
    ]
    entries = prepare(trials, tmp_path)
    executor = LocalExecutor(2, trials_per_worker=1)
    try:
        records = list(executor.run(entries))
    finally:
        executor.close()
    assert all(r["error"] is None for r in records) and len(records) == 4
    pids = [r["timing"]["pid"] for r in records]  # blocks run one after the other
    assert set(pids[:2]).isdisjoint(pids[2:])


def test_a_sweep_copies_the_trials_another_sweep_already_ran_instead_of_running_them(tmp_path):
    """Two scripts of one output folder with a trial in common: the second copies its record
    (same key, so the same result), keeps its own labels, and runs only the other trial."""
    shared = Trial("square_copper_tank", TINY, seed=0, labels={"script": "a"})
    first = run_sweep([shared], tmp_path / "a", workers=1, progress=False)
    assert first["ran"] == 1
    mine = [
        Trial("square_copper_tank", TINY, seed=0, labels={"script": "b"}),
        Trial("square_copper_tank", TINY, seed=1, labels={"script": "b"}),
    ]
    second = run_sweep(
        mine, tmp_path / "b", workers=1, progress=False, reuse_from=[tmp_path / "a", tmp_path / "x"]
    )
    assert second["ran"] == 1 and second["reused"] == 1 and second["done"] == 2
    (key,) = first["keys"]
    copied = json.loads(trial_path(tmp_path / "b", key).read_text())
    original = json.loads(trial_path(tmp_path / "a", key).read_text())
    assert copied["result"] == original["result"] and copied["reused_from"] == str(tmp_path / "a")
    assert {r["labels"]["script"] for r in load_records(tmp_path / "b")} == {"b"}
    again = run_sweep(mine, tmp_path / "b", workers=1, progress=False, reuse_from=[tmp_path / "a"])
    assert again["ran"] == 0 and again["reused"] == 0 and again["done_before"] == 2


@pytest.mark.slow
def test_sweeps_in_a_shared_local_pool_reuse_its_workers_renew_them_and_leave_none(tmp_path):
    """Inside ``shared_local_pool`` (``eddy-drake reproduce``) a second sweep runs on the first
    one's workers until they have taken their trials_per_worker, then on fresh ones; none is left
    when the block ends."""
    from eddy_drake.runs.sweep import LocalExecutor, prepare, shared_local_pool, shared_pool_pids

    def run(seeds, folder):
        trials = [Trial("square_copper_tank", "simulation: {duration_s: 1.0}", s) for s in seeds]
        executor = LocalExecutor(2, trials_per_worker=2)  # a pool takes 4 trials
        try:
            records = list(executor.run(prepare(trials, tmp_path / folder)))
        finally:
            executor.close()
        assert all(r["error"] is None for r in records)
        return [r["timing"]["pid"] for r in records]

    with shared_local_pool():
        first = run([0, 1], "a")
        workers = set(shared_pool_pids())
        assert set(first) <= workers and len(workers) == 2  # the pool outlives its sweep
        second = run([2, 3, 4], "b")  # 2 more on the same pool, then a fresh one
        assert len(set(second) & workers) >= 1 and set(second) - workers
        assert not set(shared_pool_pids()) & workers
        last = set(shared_pool_pids())
    assert shared_pool_pids() == []
    for pid in workers | last:
        assert not _alive(pid)
