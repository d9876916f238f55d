"""Benchmark: the controller's discrete update (``WrenchInverseController._update``) per call.

Micro-benchmark in a live context: the scenario's diagram (``eddy_drake.diagrams.simulation.make_simulation``)
is advanced ``--warm-up`` simulated seconds in a Simulator, then ``_update`` is called repeatedly on
a copy of the controller's discrete state (the inputs are those of that instant).  Prints a table
of microseconds per call (best of a few repeats, the least disturbed by other load) and writes
``bench_controller_update.json``.

    python -m analysis.benchmarks.bench_controller_update [--quick] [--out DIR]

Replay (a speed-up must not change the commands): ``--record FILE`` runs each case's trial and
stores the controller's inputs (estimated state, desired state, object parameters, density, time)
at every one of its updates, and the command and cost it wrote; ``--replay FILE --baseline TREE``
feeds those inputs to the controller of this tree and of ``TREE`` (each in its own process with
``PYTHONPATH`` = that tree), reports whether their commands and costs are identical (and the
largest difference), and the mean time of one ``_update`` on those states in either tree; writes
``bench_controller_replay.json``.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from analysis.common.results import ROOT, write_json
from analysis.common.runner import experiment_parser, run_in_tree
from analysis.paper import fig6_model_comparison as fig6
from eddy_drake.common.atomic_io import atomic_save_npz

#: (label, scenario, override text, trial duration s for --record).
CASES = [
    ("tank, inverse dynamics (default)", "square_copper_tank", "", 600.0),
    ("tank, wrench policy", "square_copper_tank", "controller: {policy: wrench}", 600.0),
    (
        "tank, discrete Pham-2021 model",
        "square_copper_tank",
        "controller: {model: discrete}",
        600.0,
    ),
    (
        "tank, inverse dynamics + adaptive estimator",
        "square_copper_tank",
        "estimator: {enabled: true, initial_radius: 0.01}",
        600.0,
    ),
    (
        "6-DOF §5.2 trial, continuous (wrench policy)",
        "regulate_6dof_4_sources",
        fig6.scenario_text(4, "continuous", [0.02, -0.015, 0.01], [0.3, -0.2, 0.4], 600.0),
        600.0,
    ),
    (
        "6-DOF §5.2 trial, discrete (wrench policy)",
        "regulate_6dof_4_sources",
        fig6.scenario_text(4, "discrete", [0.02, -0.015, 0.01], [0.3, -0.2, 0.4], 600.0),
        600.0,
    ),
    ("6-DOF regulation, inverse dynamics, adaptive", "regulate_6dof_4_sources", "", 600.0),
    ("6-DOF detumble, motion-induced", "detumble_6dof_6_sources", "", 120.0),
]


def _load(index: int):
    from eddy_drake.scenario.loading import load_scenario

    _, name, text, _ = CASES[index]
    return load_scenario(name, scenario_text=text or None)


def time_update(index: int, warm_up_s: float, calls: int, repeats: int) -> dict:
    """Microseconds per ``_update`` call in a live context of case ``index`` (best of repeats)."""
    from pydrake.common import RandomGenerator
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    from eddy_drake.diagrams.simulation import make_simulation, set_initial_conditions

    scenario = _load(index)
    sim = make_simulation(scenario)
    simulator = Simulator(sim.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    sim.diagram.SetRandomContext(context, RandomGenerator(scenario.simulation.seed))
    set_initial_conditions(sim, context, scenario)
    simulator.AdvanceTo(warm_up_s)
    controller = sim.stack.controller
    controller_context = controller.GetMyContextFromRoot(context)
    discrete = controller_context.get_discrete_state().Clone()
    update = controller._update
    for _ in range(20):
        update(controller_context, discrete)
    per_call = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            update(controller_context, discrete)
        per_call.append(1e6 * (time.perf_counter() - start) / calls)
    command = discrete.get_vector(0).CopyToVector()
    return {
        "case": CASES[index][0],
        "us_per_call_best": min(per_call),
        "us_per_call_median": float(np.median(per_call)),
        "valid": bool(command[4] == 1.0),
    }


def record(path: Path, cases: list[int]) -> None:
    """Runs each case's trial and stores the controller's inputs and outputs at every update."""
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.systems.wrench_inverse_controller import WrenchInverseController

    rows: dict[int, list] = {}
    original = WrenchInverseController._update

    def recording(self, context, discrete_state):
        has_density = self._density_input.HasValue(context)
        inputs = np.concatenate(
            [
                self._state.Eval(context),
                self._desired.Eval(context),
                self._parameters.Eval(context),
                self._density_input.Eval(context) if has_density else [np.nan],
                [context.get_time(), float(has_density)],
            ]
        )
        original(self, context, discrete_state)
        outputs = np.concatenate(
            [
                discrete_state.get_vector(0).CopyToVector(),
                discrete_state.get_vector(1).CopyToVector(),
            ]
        )
        rows[self._case].append(np.concatenate([inputs, outputs]))

    WrenchInverseController._update = recording
    arrays = {}
    try:
        for index in cases:
            WrenchInverseController._case = index
            rows[index] = []
            scenario = _load(index)
            run_simulation(scenario, duration_s=CASES[index][3])
            arrays[f"case_{index}"] = np.array(rows[index])
            print(f"{CASES[index][0]:48s} {len(rows[index])} updates recorded", flush=True)
    finally:
        WrenchInverseController._update = original
    atomic_save_npz(path, **arrays)


#: Replays a record in a fresh process of either tree: only APIs both trees have.
_REPLAY = """
import json, sys, time
import numpy as np
from eddy_drake.diagrams.simulation import make_simulation
from eddy_drake.scenario.loading import load_scenario
records, out, cases = np.load(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
results = {}
for key, (name, text) in cases.items():
    controller = make_simulation(load_scenario(name, scenario_text=text or None)).stack.controller
    context = controller.CreateDefaultContext()
    discrete = context.get_discrete_state().Clone()
    rows = records[key]
    outputs = []
    seconds = 0.0
    for warm_up in (True, False):  # the first calls load compiled code: not timed
        for row in rows[:5] if warm_up else rows:
            controller.get_input_port(0).FixValue(context, row[0:13])
            controller.get_input_port(1).FixValue(context, row[13:32])
            controller.get_input_port(2).FixValue(context, row[32:34])
            if row[36] == 1.0:
                controller.get_input_port(3).FixValue(context, row[34:35])
            context.SetTime(row[35])
            start = time.perf_counter()
            controller._update(context, discrete)
            if not warm_up:
                seconds += time.perf_counter() - start
                outputs.append(np.concatenate([discrete.get_vector(0).CopyToVector(),
                                               discrete.get_vector(1).CopyToVector()]))
    results[key] = np.array(outputs)
    results[key + "_seconds"] = np.array(seconds)
np.savez(out, **results)
"""


def replay(path: Path, baseline: Path, out: Path) -> dict:
    """This tree's and ``baseline``'s commands on the recorded inputs, compared."""
    here = ROOT
    records = np.load(path)
    cases = {key: CASES[int(key.split("_")[1])][1:3] for key in records.files}
    trees = {"this": here, "baseline": Path(baseline).resolve()}
    outputs = {"this": {}, "baseline": {}}
    for number, (key, case) in enumerate(cases.items()):
        # One process per tree and case, the trees alternating (a change of load hits both).
        for tree_name in ("this", "baseline") if number % 2 == 0 else ("baseline", "this"):
            tree = trees[tree_name]
            target = out / f"replay_{tree_name}.npz"
            arguments = (str(path), str(target), json.dumps({key: case}))
            run_in_tree(tree, _REPLAY, *arguments, what="replay")
            with np.load(target) as replayed:
                outputs[tree_name].update({name: replayed[name] for name in replayed.files})
    rows = []
    for key in records.files:
        index = int(key.split("_")[1])
        this, base = outputs["this"][key], outputs["baseline"][key]
        recorded = records[key][:, 37:]
        valid = base[:, 4] == 1.0

        def worst(a, b):
            both = np.isfinite(a) & np.isfinite(b)
            if not np.array_equal(np.isfinite(a), np.isfinite(b)):
                return float("inf")
            scale = np.maximum(np.abs(b[both]), 1e-300)
            return float(np.max(np.abs(a[both] - b[both]) / np.maximum(scale, 1.0), initial=0.0))

        row = {
            "case": CASES[index][0],
            "updates": len(base),
            "valid_updates": int(valid.sum()),
            "identical": bool(np.array_equal(this, base, equal_nan=True)),
            "same_source_and_validity": bool(np.array_equal(this[:, [0, 4]], base[:, [0, 4]])),
            # max |a - b| / max(|b|, 1) over m, psi, xi, time and the cost
            "worst_difference": worst(this[:, [1, 2, 3, 5, 6]], base[:, [1, 2, 3, 5, 6]]),
            "baseline_vs_recorded": worst(base[:, [1, 2, 3, 5, 6]], recorded[:, [1, 2, 3, 5, 6]]),
            # mean wall time of one _update over the recorded states (inputs fixed, no upstream)
            "us_per_update_this": 1e6 * float(outputs["this"][key + "_seconds"]) / len(base),
            "us_per_update_baseline": 1e6
            * float(outputs["baseline"][key + "_seconds"])
            / len(base),
        }
        rows.append(row)
        print(
            f"{row['case']:48s} {row['updates']:5d} updates, identical: {row['identical']}, "
            f"worst difference {row['worst_difference']:.2e} "
            f"(baseline vs the recorded run {row['baseline_vs_recorded']:.2e}); "
            f"{row['us_per_update_baseline']:.0f} -> {row['us_per_update_this']:.0f} us per update"
        )
    return {"baseline": str(Path(baseline).resolve()), "cases": rows}


def main(argv=None) -> dict:
    parser = experiment_parser(__file__, __doc__, None, executor=False)
    parser.add_argument("--quick", action="store_true", help="fewer calls and repeats")
    parser.add_argument("--cases", default=None, help="comma-separated case indices (default all)")
    parser.add_argument("--warm-up", type=float, default=60.0, help="simulated s before timing")
    parser.add_argument("--record", type=Path, default=None, help="record the inputs to FILE")
    parser.add_argument("--replay", type=Path, default=None, help="replay FILE (with --baseline)")
    parser.add_argument("--baseline", type=Path, default=None, help="tree to replay against")
    args = parser.parse_args(argv)
    cases = [int(c) for c in args.cases.split(",")] if args.cases else list(range(len(CASES)))
    args.out.mkdir(parents=True, exist_ok=True)
    if args.record is not None:
        record(args.record, cases)
        return {}
    if args.replay is not None:
        if args.baseline is None:
            parser.error("--replay needs --baseline")
        result = replay(args.replay, args.baseline, args.out)
        write_json(args.out / "bench_controller_replay.json", result, indent=2)
        return result
    calls, repeats = (100, 3) if args.quick else (400, 7)
    rows = []
    for index in cases:
        row = time_update(index, args.warm_up, calls, repeats)
        rows.append(row)
        print(
            f"{row['case']:48s} {row['us_per_call_best']:7.1f} us per call (best), "
            f"{row['us_per_call_median']:7.1f} (median)",
            flush=True,
        )
    from eddy_drake.control import inverse

    result = {
        "calls": calls,
        "repeats": repeats,
        "warm_up_s": args.warm_up,
        "kernel_origin": inverse.kernel_origin,
        "load_average": os.getloadavg(),
        "rows": rows,
    }
    write_json(args.out / "bench_controller_update.json", result, indent=2)
    return result


if __name__ == "__main__":
    main()
