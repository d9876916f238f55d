"""Benchmark: the adaptive estimator's discrete update (Eq. 23 per control period), and a replay
that proves a faster tree computes the same steps.

Two measurements of ``AdaptiveEstimator._update`` in the adaptive tank trial
(``square_copper_tank`` with ``estimator: {enabled: true, initial_radius: 0.01}``):

* timing: the closed loop is advanced ``--warmup`` simulated seconds, then ``_update`` is called
  ``--calls`` times on that live context (its input ports evaluated through the diagram, as in a
  trial) and the CPU time per call is reported (best of ``--repeats`` rounds);
* replay: the inputs of ``--steps`` consecutive estimator steps of a real trial (its input ports and
  its four discrete-state groups before each step) are recorded once, in this tree, then every step
  is recomputed from its recorded inputs, here and (``--baseline TREE``) in TREE, each tree in its
  own process; the table gives the largest relative difference of each output group (parameters,
  optimiser, sample buffer, information) over all steps, and the CPU time per replayed step (a
  second pass, after numba's compilation; it includes the warm-up steps before the estimator's
  start time, which only record their sample).

    python -m analysis.benchmarks.bench_estimator [--baseline OTHER_TREE] [--steps 1200] [--quick] [--out DIR]

Writes ``bench_estimator.json`` to OUT (the recorded steps live in a temporary directory).
The worker half of this file imports only APIs both trees have (``load_scenario``,
``make_simulation``, the estimator's ``_update`` and its ports), so any earlier commit can be the
baseline.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.common.results import ROOT
from analysis.common.runner import experiment_parser

SCENARIO = "square_copper_tank"
OVERRIDE = "estimator: {enabled: true, initial_radius: 0.01}"
GROUPS = ("parameters", "optimizer", "buffer", "information")


def _simulation(seed: int = 0):
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from eddy_drake.diagrams.simulation import make_simulation, set_initial_conditions
    from eddy_drake.scenario.loading import load_scenario

    scenario = load_scenario(SCENARIO, scenario_text=OVERRIDE)
    scenario.simulation.seed = seed
    sim = make_simulation(scenario)
    simulator = Simulator(sim.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(seed))
    set_initial_conditions(sim, context, scenario)
    simulator.Initialize()
    return sim, simulator


def _estimator(sim):
    return sim.diagram.GetSubsystemByName("adaptive_estimator")


def time_update(warmup_s: float, calls: int, repeats: int) -> dict:
    """CPU microseconds per ``_update`` call on a live context after ``warmup_s`` of the trial."""
    sim, simulator = _simulation()
    simulator.AdvanceTo(warmup_s)
    estimator = _estimator(sim)
    context = estimator.GetMyContextFromRoot(simulator.get_context())
    rounds = []
    for _ in range(repeats):
        discrete = context.get_discrete_state().Clone()
        start = time.process_time()
        for _ in range(calls):
            estimator._update(context, discrete)
        rounds.append((time.process_time() - start) / calls * 1e6)
    return {"best_us": min(rounds), "rounds_us": rounds, "calls": calls, "warmup_s": warmup_s}


def record(steps: int, path: Path) -> None:
    """Runs the trial and stores the inputs of its first ``steps`` estimator updates."""
    from eddy_drake.systems.adaptive_estimator import AdaptiveEstimator

    rows: dict[str, list] = {name: [] for name in ("time", "state", "command", *GROUPS)}
    original = AdaptiveEstimator._update

    def recording(self, context, discrete_state):
        if len(rows["time"]) < steps:
            rows["time"].append(context.get_time())
            rows["state"].append(self.get_input_port(0).Eval(context).copy())
            rows["command"].append(self.get_input_port(1).Eval(context).copy())
            for index, name in enumerate(GROUPS):
                rows[name].append(context.get_discrete_state(index).get_value().copy())
        return original(self, context, discrete_state)

    AdaptiveEstimator._update = recording
    try:
        sim, simulator = _simulation()
        period = _estimator(sim)._period
        simulator.AdvanceTo(period * (steps + 0.5))
    finally:
        AdaptiveEstimator._update = original
    np.savez(path, **{name: np.array(values) for name, values in rows.items()})


def replay(path: Path) -> dict[str, np.ndarray]:
    """Every recorded step recomputed from its inputs: the four output groups, stacked."""
    sim, _ = _simulation()
    estimator = _estimator(sim)
    data = np.load(path)
    context = estimator.CreateDefaultContext()
    state_port, command_port = estimator.get_input_port(0), estimator.get_input_port(1)
    outputs: dict[str, list] = {name: [] for name in GROUPS}
    elapsed = 0.0
    # Twice: the first pass compiles (numba) and gives the outputs, the second is timed.
    for timed in (False, True):
        for k in range(len(data["time"])):
            context.SetTime(float(data["time"][k]))
            state_port.FixValue(context, data["state"][k])
            command_port.FixValue(context, data["command"][k])
            for index, name in enumerate(GROUPS):
                context.get_mutable_discrete_state(index).SetFromVector(data[name][k])
            discrete = context.get_discrete_state().Clone()
            start = time.process_time()
            estimator._update(context, discrete)
            elapsed += (time.process_time() - start) if timed else 0.0
            if not timed:
                for index, name in enumerate(GROUPS):
                    outputs[name].append(discrete.get_vector(index).CopyToVector())
    result = {name: np.array(values) for name, values in outputs.items()}
    result["replay_us_per_step"] = np.array(elapsed / len(data["time"]) * 1e6)
    return result


def _worker(args) -> None:
    path, out = Path(args.worker[0]), Path(args.worker[1])
    result = replay(path)
    result.update(
        {f"timing_{k}": np.array(v) for k, v in time_update(args.warmup, args.calls, 3).items()}
    )
    np.savez(out, **result)


def _run_tree(tree: str, inputs: Path, out: Path, args) -> dict[str, np.ndarray]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    command = [sys.executable, str(Path(__file__).resolve()), "--worker", str(inputs), str(out)]
    command += ["--warmup", str(args.warmup), "--calls", str(args.calls)]
    subprocess.run(command, env=env, check=True, cwd=tree)
    with np.load(out) as data:
        return {name: data[name] for name in data.files}


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max(|a|, |b|) over entries, NaNs equal to NaNs (0 where both are 0)."""
    both_nan = np.isnan(a) & np.isnan(b)
    scale = np.maximum(np.abs(a), np.abs(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(both_nan | (scale == 0.0), 0.0, np.abs(a - b) / scale)
    return float(np.nanmax(np.where(np.isnan(ratio), np.inf, ratio)))


def main(argv=None) -> None:
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--baseline", help="another tree (e.g. a git worktree) to compare with")
    parser.add_argument("--steps", type=int, default=1200, help="recorded estimator steps")
    parser.add_argument("--warmup", type=float, default=60.0, help="s simulated before timing")
    parser.add_argument("--calls", type=int, default=400, help="_update calls per timing round")
    parser.add_argument("--quick", action="store_true", help="200 steps, 100 calls")
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        _worker(args)
        return
    from eddy_drake.common.atomic_io import atomic_write_json

    if args.quick:
        args.steps, args.calls = 200, 100
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    here = str(ROOT)
    trees = {"this": here} if args.baseline is None else {"baseline": args.baseline, "this": here}
    with tempfile.TemporaryDirectory() as work:  # the recorded steps: MBs, not kept
        inputs = Path(work) / "replay_inputs.npz"
        record(args.steps, inputs)
        results = {
            label: _run_tree(tree, inputs, Path(work) / f"replay_{label}.npz", args)
            for label, tree in trees.items()
        }
    report = {
        "scenario": SCENARIO,
        "override": OVERRIDE,
        "steps": args.steps,
        "trees": trees,
        "timing_best_us": {k: float(v["timing_best_us"]) for k, v in results.items()},
        "timing_rounds_us": {k: v["timing_rounds_us"].tolist() for k, v in results.items()},
        "replay_us_per_step": {k: float(v["replay_us_per_step"]) for k, v in results.items()},
        "load_average": os.getloadavg()[0],
    }
    print(f"{'tree':10s} {'_update, live (us)':>20s} {'replay (us/step)':>18s}")
    for label in results:
        print(
            f"{label:10s} {report['timing_best_us'][label]:20.1f} "
            f"{report['replay_us_per_step'][label]:18.1f}"
        )
    if args.baseline is not None:
        differences = {
            name: relative_difference(results["baseline"][name], results["this"][name])
            for name in GROUPS
        }
        # The momentum is the last move, a difference of nearly equal numbers: compare it with
        # the parameters it moved (scaled units: r, sigma * 1e-9[, gamma * 1e-5]).
        before, after = results["baseline"], results["this"]
        scale = (
            np.abs(before["parameters"])
            * np.array([1.0, 1e-9, 1e-5])[: before["parameters"].shape[1]]
        )
        count = scale.shape[1]
        momentum = np.abs(before["optimizer"][:, :count] - after["optimizer"][:, :count]) / scale
        differences["momentum_relative_to_parameters"] = float(momentum.max())
        report["max_relative_difference"] = differences
        for name, value in differences.items():
            print(f"max relative difference, {name}: {value:.2e}")
    atomic_write_json(out / "bench_estimator.json", report)


if __name__ == "__main__":
    main()
