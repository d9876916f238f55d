"""``python -m eddy_drake.diagrams.hardware SCENARIO --duration S [--camera 0]``: the control stack
against the rig over LCM.

The diagram is ``hardware_diagram.make_hardware`` (the rig's station and the simulation's control
stack); ``hardware_run.run_hardware`` advances it in real time and publishes zero commands however the
run ends.  ``--rig-emulator`` runs it against ``rig_emulator`` in this process, on ``memq://`` (a dry
run).  A bad argument, scenario or file is one line on stderr and exit status 2; a run stopped by a
signal exits 128 + the signal's number.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from pydrake.lcm import DrakeLcm

from eddy_drake.diagrams.hardware_diagram import make_hardware
from eddy_drake.diagrams.hardware_run import run_hardware
from eddy_drake.diagrams.rig_interface import IN_PROCESS_LCM_URL, LcmChannels, scenario_lcm
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError


def _error(message: str) -> int:
    print(f"python -m eddy_drake.diagrams.hardware: {message}", file=sys.stderr)
    return 2


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eddy_drake.diagrams.hardware",
        description="Run the control stack against the rig over LCM (see analysis/notes/hardware.md).",
    )
    parser.add_argument("scenario", help="a YAML file, or the name of a shipped scenario")
    parser.add_argument("--scenario-text", default=None)
    parser.add_argument("--duration", type=float, required=True, help="s of wall-clock time")
    parser.add_argument(
        "--camera",
        default=None,
        help="a camera device index or a video file; default: frames on the LCM image channel",
    )
    parser.add_argument("--channel-prefix", default="", help="prefix on every channel name")
    parser.add_argument(
        "--realtime-rate", type=float, default=1.0, help="1: the wall clock; 0: as fast as possible"
    )
    parser.add_argument(
        "--status-period", type=float, default=5.0, help="s between status lines on stderr"
    )
    parser.add_argument(
        "--record-commands",
        default=None,
        help="also append every command message to this JSON-lines file (fsynced)",
    )
    parser.add_argument(
        "--one-source-rig",
        action="store_true",
        help="superposition only: the rig takes one source at a time (rotating commands); a "
        "phasor command that is not one rotating source is sent as zero field",
    )
    parser.add_argument(
        "--rig-emulator",
        action="store_true",
        help="run against the rig emulator in this process, on memq:// (a dry run)",
    )
    args = parser.parse_args(argv)
    for name in ("duration", "realtime_rate", "status_period"):
        value = getattr(args, name)
        if not (math.isfinite(value) and (value > 0.0 or (name == "realtime_rate" and value == 0))):
            return _error(f"--{name.replace('_', '-')}: must be a finite number > 0 (got {value})")
    if args.record_commands is not None:
        parent = Path(args.record_commands).resolve().parent
        if not parent.is_dir() or Path(args.record_commands).is_dir():
            return _error(f"--record-commands: cannot write {args.record_commands!r}")
    try:
        scenario = load_scenario(args.scenario, scenario_text=args.scenario_text)
    except ScenarioError as error:
        return _error(str(error))
    camera = args.camera
    if camera is not None and camera.isdigit():
        camera = int(camera)
    channels = LcmChannels().prefixed(args.channel_prefix)
    if args.rig_emulator and camera is not None:
        return _error("--rig-emulator: runs on memq:// with the emulator's camera (no --camera)")
    # The bus is the scenario's lcm_buses.default, Drake's DrakeLcmParams (e.g. --scenario-text
    # "lcm_buses: {default: {lcm_url: 'udpm://239.255.76.67:7667?ttl=0'}}"); "": LCM's default.
    try:
        lcm = DrakeLcm(IN_PROCESS_LCM_URL) if args.rig_emulator else scenario_lcm(scenario)
    except ValueError as error:
        return _error(str(error))
    simulator = initialise = None
    try:
        if args.rig_emulator:
            from eddy_drake.diagrams import rig_emulator

            hil = rig_emulator.make_hardware_in_the_loop(
                scenario,
                lcm=lcm,
                channels=channels,
                rig_takes_phasors=not args.one_source_rig,
            )
            hardware = hil.hardware
            simulator = rig_emulator.simulator_for(hil.diagram, scenario)

            def initialise(sim):
                rig_emulator.initialise(sim, hil.emulator, scenario)
        else:
            hardware = make_hardware(
                scenario,
                lcm=lcm,
                camera_source=camera,
                channels=channels,
                rig_takes_phasors=not args.one_source_rig,
            )
    except ValueError as error:
        return _error(str(error))
    started = time.perf_counter()
    run = run_hardware(
        hardware,
        args.duration,
        realtime_rate=args.realtime_rate,
        simulator=simulator,
        status_period_s=args.status_period,
        record_commands=args.record_commands,
        initialise=initialise,
    )
    print(
        f"ran {run.simulator.get_context().get_time():.1f} s in "
        f"{time.perf_counter() - started:.1f} s; published zero commands",
        file=sys.stderr,
    )
    if run.stopped_by_signal is not None:
        return 128 + int(run.stopped_by_signal)
    return 0


if __name__ == "__main__":
    sys.exit(main())
