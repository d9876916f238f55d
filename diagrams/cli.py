"""``eddy-drake``: run the default demo, simulate a scenario, draw a diagram, replay a video.

eddy-drake demo [--out DIR]
eddy-drake simulate SCENARIO.yaml [--scenario-text YAML] --out DIR [--duration S]
eddy-drake diagram SCENARIO.yaml --out FILE
eddy-drake replay VIDEO --out DIR
eddy-drake sweep SPEC.yaml --out DIR [--executor local|dask|ray] [--address A] [--workers N]
eddy-drake sweep DIR --report
eddy-drake reproduce [--quick] --out DIR
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from diagrams import sweep_cli
from eddy_drake.config import DEFAULT_SCENARIO, ScenarioError, load_scenario


def _simulate(scenario, out, duration=None):
    from diagrams.outputs import write_outputs
    from diagrams.simulation import run_simulation

    run = run_simulation(scenario, duration_s=duration, progress=sys.stderr.isatty())
    summary = write_outputs(scenario, run, out)
    print(json.dumps(summary, indent=2))
    print(f"wrote {out}/summary.json, log.npz, trajectory.png, errors.png", file=sys.stderr)
    return 0 if summary["completed"] else 3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="eddy-drake", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="the default scenario: copper sphere, the square, the tank")
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--duration", type=float, default=None, help="override, s (default 2400)")
    simulate = sub.add_parser("simulate", help="run a scenario file")
    simulate.add_argument("scenario", help="a YAML file, or the name of a shipped scenario")
    simulate.add_argument("--scenario-text", default=None, help="YAML merged over the file")
    simulate.add_argument("--out", required=True)
    simulate.add_argument("--duration", type=float, default=None, help="override, s")
    diagram = sub.add_parser("diagram", help="render the diagram's graph")
    diagram.add_argument("scenario")
    diagram.add_argument("--scenario-text", default=None)
    diagram.add_argument("--out", required=True, help="FILE.png, FILE.svg or FILE.dot")
    replay = sub.add_parser("replay", help="track the fiducial in a recorded video")
    replay.add_argument("video")
    replay.add_argument("--out", required=True)
    sweep_cli.add_parsers(sub)
    args = parser.parse_args(argv)

    try:
        if args.command == "demo":
            return _simulate(load_scenario(DEFAULT_SCENARIO), args.out, args.duration)
        if args.command == "simulate":
            scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
            return _simulate(scenario, args.out, args.duration)
        if args.command == "diagram":
            scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
            return _diagram(scenario, Path(args.out))
        if args.command == "replay":
            from diagrams.replay import replay_video

            replay_video(args.video, args.out)
            return 0
        if args.command in ("sweep", "reproduce"):
            return sweep_cli.run(args)
    except ScenarioError as error:
        print(f"eddy-drake: {error}", file=sys.stderr)
        return 2
    return 1


def _diagram(scenario, out: Path) -> int:
    import shutil

    from diagrams.simulation import make_simulation

    diagram = make_simulation(scenario).diagram
    dot = diagram.GetGraphvizString(max_depth=2)  # the station's contents too
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix == ".dot":
        out.write_text(dot)
    elif shutil.which("dot"):
        import pydot

        (graph,) = pydot.graph_from_dot_data(dot)
        graph.write(str(out), format=out.suffix.lstrip(".") or "png")
    else:
        # No Graphviz on this machine: draw the wiring with matplotlib, and keep the DOT text.
        from diagrams.diagram_plot import plot_diagram

        plot_diagram(diagram, out)
        out.with_suffix(".dot").write_text(dot)
        print("graphviz 'dot' not found: drew the graph with matplotlib", file=sys.stderr)
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
