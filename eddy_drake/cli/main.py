"""``eddy-drake``: run the default demo, simulate a scenario, draw a diagram, replay a video.

    eddy-drake demo [--out DIR] [--meshcat] [--html FILE]
    eddy-drake simulate SCENARIO.yaml [--scenario-text YAML] --out DIR [--duration S] [--meshcat] [--html FILE]
    eddy-drake diagram SCENARIO.yaml --out FILE
    eddy-drake replay VIDEO [--scenario S] [--scenario-text YAML] --out DIR [--meshcat] [--html FILE]
    eddy-drake sweep SPEC.yaml --out DIR [--executor local|dask|ray] [--address A] [--workers N]
    eddy-drake sweep DIR --report
    eddy-drake reproduce [--quick] --out DIR
    eddy-drake place SCENARIO [--out DIR] [--count N] [--starts S] [--margin M | --radii RMIN RMAX] ...
    eddy-drake fem SCENARIO.yaml|SHAPE.yaml [--frequency F ...] [--quiet]
    eddy-drake fem --list

Exit status: 0 done; 2 a user error (a bad scenario, argument or file, or an FEM response that
must be computed without ngsolve), reported as one line on stderr naming the field or file, without
a traceback; 3 the run did not complete (a wall, or the
controller never produced a valid command: see summary.json's failure_reason).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from eddy_drake.cli import fem_responses, place
from eddy_drake.cli import sweep as sweep_cli
from eddy_drake.cli.arguments import UserError, _duration, _out_file, _out_folder
from eddy_drake.common.atomic_io import atomic_open, atomic_write_text
from eddy_drake.common.layouts import FLAG_THRESHOLD, MEASUREMENT_VALID
from eddy_drake.physics.fem import FemUnavailableError
from eddy_drake.scenario.loading import DEFAULT_SCENARIO, load_scenario
from eddy_drake.scenario.schema import ScenarioError


def _add_view_arguments(parser) -> None:
    parser.add_argument(
        "--meshcat", action="store_true", help="a live 3D view in the browser (prints its URL)"
    )
    parser.add_argument(
        "--html", default=None, help="write the 3D recording to FILE.html (self-contained page)"
    )


def _check_html(args) -> None:
    """``--html FILE``: a file (not a directory) in a folder that can be written (before the run)."""
    if not getattr(args, "html", None):
        return
    html = Path(args.html)
    if html.is_dir():
        raise UserError(f"--html: {args.html!r} is a directory, expected FILE.html")
    # The user named the file: it may be replaced, but its folder must take it.
    _out_folder(html.parent, [html.name], explicit=[html.name], flag="--html")


def _open_view(args, scenario, duration_s):
    """(meshcat, recording, period) for --meshcat / --html, or (None, None, None)."""
    if not (args.meshcat or args.html):
        return None, None, None
    _check_html(args)
    from eddy_drake.diagrams.visualization import MeshcatRecording, frame_camera, new_meshcat
    from eddy_drake.diagrams.visualization import recording_period_s as period_for

    meshcat = new_meshcat()
    frame_camera(meshcat, scenario)
    if args.meshcat:
        print(f"eddy-drake: the 3D view is at {meshcat.web_url()}", file=sys.stderr)
    period = period_for(duration_s)
    return meshcat, MeshcatRecording(meshcat, 1.0 / period, live=args.meshcat), period


def _close_view(args, meshcat, recording) -> None:
    if recording is None:
        return
    if args.html:
        path = recording.save(args.html)
        print(f"wrote {path} (open it in a browser)", file=sys.stderr)
    else:
        recording.publish()
    if args.meshcat and sys.stdin.isatty():
        input(f"the recording is in the 3D view at {meshcat.web_url()}; press Enter to quit ")


def _simulate(scenario, out, duration=None, args=None, inputs=()):
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.files import OUTPUT_FILES, write_outputs

    folder = _out_folder(out, OUTPUT_FILES, inputs=inputs)
    _check_html(args)
    folder.clear()  # a run killed from here on leaves no file that looks like a result
    length = scenario.simulation.duration_s if duration is None else duration
    meshcat, recording, period = _open_view(args, scenario, length)
    run = run_simulation(
        scenario,
        duration_s=duration,
        progress=sys.stderr.isatty(),
        meshcat=meshcat,
        meshcat_period_s=period,
    )
    summary = write_outputs(scenario, run, folder)
    print(json.dumps(summary, indent=2))
    print(
        f"wrote {out}/log.npz, scenario.yaml, trajectory.png, errors.png, summary.json",
        file=sys.stderr,
    )
    _close_view(args, meshcat, recording)
    return 0 if summary["completed"] else 3


def _replay(args) -> int:
    from eddy_drake.diagrams.replay import CSV_NAME, PNG_NAME, replay_video

    folder = _out_folder(args.out, (CSV_NAME, PNG_NAME), inputs=(args.video, args.scenario))
    scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
    _check_html(args)
    try:
        result = replay_video(args.video, folder, scenario=scenario)
    except ValueError as error:  # documented: the video cannot be used (names it)
        raise UserError(str(error)) from None
    if args.meshcat or args.html:
        from eddy_drake.diagrams.visualization import record_poses

        times = result.times
        meshcat, recording, _ = _open_view(args, scenario, float(times[-1]) if len(times) else 1.0)
        measured = result.measurements[:, 2:9].copy()
        measured[result.measurements[:, MEASUREMENT_VALID] < FLAG_THRESHOLD] = float("nan")
        # The tracker's estimate is the object; the raw detections are its ghost.
        record_poses(meshcat, scenario, times, result.smoothed_states[:, 0:7], ghost_poses=measured)
        _close_view(args, meshcat, recording)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="eddy-drake", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="the default scenario: copper sphere, the square, the tank")
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--duration", type=float, default=None, help="override, s (default 2400)")
    _add_view_arguments(demo)
    simulate = sub.add_parser("simulate", help="run a scenario file")
    simulate.add_argument("scenario", help="a YAML file, or the name of a shipped scenario")
    simulate.add_argument("--scenario-text", default=None, help="YAML merged over the file")
    simulate.add_argument("--out", required=True)
    simulate.add_argument("--duration", type=float, default=None, help="override, s")
    _add_view_arguments(simulate)
    diagram = sub.add_parser("diagram", help="render the diagram's graph")
    diagram.add_argument("scenario")
    diagram.add_argument("--scenario-text", default=None)
    diagram.add_argument("--out", required=True, help="FILE.png, FILE.svg or FILE.dot")
    replay = sub.add_parser("replay", help="track the fiducial in a recorded video")
    replay.add_argument("video")
    replay.add_argument(
        "--scenario",
        default=None,
        help="the camera and marker (sensing.sensor: !ArucoCamera; with !NoisyPose the default "
        "camera); default: the default scenario",
    )
    replay.add_argument("--scenario-text", default=None, help="YAML merged over the scenario")
    replay.add_argument("--out", required=True)
    _add_view_arguments(replay)
    sweep_cli.add_parsers(sub)
    place.add_parser(sub)
    fem_responses.add_parser(sub)
    args = parser.parse_args(argv)

    try:
        if args.command == "demo":
            duration = _duration(args.duration)
            scenario = load_scenario(DEFAULT_SCENARIO)
            return _simulate(scenario, args.out, duration, args)
        if args.command == "simulate":
            duration = _duration(args.duration)
            scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
            return _simulate(scenario, args.out, duration, args, inputs=(args.scenario,))
        if args.command == "diagram":
            out = _out_file(args.out)
            folder = _out_folder(
                out.parent, _diagram_names(out), inputs=(args.scenario,), explicit=[out.name]
            )
            scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
            return _diagram(scenario, out, folder)
        if args.command == "replay":
            return _replay(args)
        if args.command in ("sweep", "reproduce"):
            return sweep_cli.run(args)
        if args.command == "place":
            return place.run(args)
        if args.command == "fem":
            return fem_responses.run(args)
    except (ScenarioError, UserError, FemUnavailableError) as error:
        print(f"eddy-drake: {error}", file=sys.stderr)
        return 2
    return 1


def _diagram_names(out: Path) -> list[str]:
    """The files ``diagram --out FILE`` writes: FILE, and without Graphviz its DOT text beside it
    (``FILE.dot``, which must not replace a file eddy-drake did not write)."""
    import shutil

    if out.suffix == ".dot" or shutil.which("dot"):
        return [out.name]
    return [out.name, out.with_suffix(".dot").name]


def _diagram(scenario, out: Path, folder) -> int:
    import shutil

    from eddy_drake.diagrams.simulation import make_simulation

    diagram = make_simulation(scenario).diagram
    dot = diagram.GetGraphvizString(max_depth=2)  # the station's contents too
    folder.clear()
    if out.suffix == ".dot":
        atomic_write_text(out, dot)
    elif shutil.which("dot"):
        import pydot

        (graph,) = pydot.graph_from_dot_data(dot)
        with atomic_open(out, "wb") as handle:
            handle.write(graph.create(format=out.suffix.lstrip(".") or "png"))
    else:
        # No Graphviz on this machine: draw the wiring with matplotlib, and keep the DOT text.
        from eddy_drake.diagrams.diagram_plot import plot_diagram

        plot_diagram(diagram, out)
        atomic_write_text(out.with_suffix(".dot"), dot)
        print("graphviz 'dot' not found: drew the graph with matplotlib", file=sys.stderr)
    folder.written(*folder.names)
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
