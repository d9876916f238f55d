"""Build the station, add your own logger, and run a Monte Carlo study with Drake's own tools.

    python examples/monte_carlo_station.py [--scenario NAME] [--samples N] [--duration S]
                                           [--seed K] [--out DIR]

Everything here is public API: ``MakeEddyStation`` (the simulated world behind the ports the rig
also has), ``add_control_stack`` + ``connect_control_stack`` (the controller on those ports), a
``LogVectorOutput`` on the station's ``true_state`` port, ``simulator_for`` (the scenario's
integrator settings and initial pose, as ``eddy-drake simulate`` sets them) and
``MonteCarloSimulation``: each sample starts at the scenario's initial pose (the station's default
context) and draws new sensor noise from the generator.  It prints the tracking error per sample and writes ``monte_carlo.json``
(per sample: the final and the mean position error against the reference, m).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import MonteCarloSimulation
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from eddy_drake.common.atomic_io import atomic_write_json
from eddy_drake.diagrams.control_stack import add_control_stack, connect_control_stack
from eddy_drake.diagrams.simulation import simulator_for
from eddy_drake.diagrams.station import MakeEddyStation
from eddy_drake.scenario.loading import load_scenario


def build_closed_loop(scenario, log_period_s: float = 1.0):
    """The station, the control stack on its ports, and a logger of the true state."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeEddyStation(scenario))
    stack = add_control_stack(builder, scenario)
    connect_control_stack(builder, station, stack)
    true_log = LogVectorOutput(station.GetOutputPort("true_state"), builder, log_period_s)
    true_log.set_name("true_state_logger")
    desired_log = LogVectorOutput(
        stack.reference.GetOutputPort("desired_state"), builder, log_period_s
    )
    desired_log.set_name("desired_state_logger")
    return builder.Build()


def position_errors(diagram, context) -> np.ndarray:
    """|p_true - p_desired| at every logged sample, m."""
    true = diagram.GetSubsystemByName("true_state_logger").FindLog(context).data()
    desired = diagram.GetSubsystemByName("desired_state_logger").FindLog(context).data()
    count = min(true.shape[1], desired.shape[1])
    return np.linalg.norm(true[0:3, :count] - desired[0:3, :count], axis=0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="square_copper_tank")
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--duration", type=float, default=120.0, help="s simulated per sample")
    parser.add_argument("--seed", type=int, default=0, help="the generator's seed")
    parser.add_argument("--out", default="out/monte_carlo")
    args = parser.parse_args(argv)
    if args.samples < 1 or not args.duration > 0.0:
        parser.error("--samples must be >= 1 and --duration > 0")
    scenario = load_scenario(args.scenario)
    means = []

    def make_simulator(generator):
        # MonteCarloSimulation draws each sample's context from its own generator, so the
        # scenario's seed is not applied here (randomize=False).
        return simulator_for(scenario, build_closed_loop(scenario), randomize=False)

    def output(diagram, context):
        errors = position_errors(diagram, context)
        means.append(float(errors.mean()))
        return float(errors[-1])

    results = MonteCarloSimulation(
        make_simulator, output, args.duration, args.samples, RandomGenerator(args.seed)
    )
    rows = [
        {"sample": k, "final_position_error_m": r.output, "mean_position_error_m": means[k]}
        for k, r in enumerate(results)
    ]
    print(f"{'sample':>6}  {'final error (mm)':>16}  {'mean error (mm)':>15}")
    for row in rows:
        print(
            f"{row['sample']:>6}  {1e3 * row['final_position_error_m']:>16.3f}  "
            f"{1e3 * row['mean_position_error_m']:>15.3f}"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(
        out / "monte_carlo.json",
        {
            "scenario": scenario.name,
            "duration_s": args.duration,
            "seed": args.seed,
            "samples": rows,
        },
    )
    print(f"wrote {out / 'monte_carlo.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
