"""``run_hardware``: the hardware diagram (``hardware_diagram.make_hardware``) advanced in real time,
ended safely however it ends, with a status line.

Fail safe (when in doubt, zero field):
* every frame is validated where it enters (``LcmImageReceiver``, ``VideoCaptureSource``): a bad,
  mis-stamped, oversized or replayed (frozen) frame is dropped and counted, never raised out of
  ``AdvanceTo``; the ``CameraInterlock`` zeroes the outputs once the newest valid detection is
  ``camera_timeout_s`` old, and for any non-finite command;
* every way ``run_hardware`` ends (the duration reached, an exception, SIGINT, SIGTERM, SIGHUP)
  publishes zero dipole commands and zero coil currents first (``publish_zero_commands``): a
  signal sets a flag that the Simulator's monitor turns into a clean termination, and a
  ``finally`` publishes the zeros.  Only SIGKILL or a power cut can skip that; the rig's own
  watchdog (the emulator's ``command_timeout_s``) covers those;
* a status line on stderr (every ``status_period_s`` and at the end) reports the frames received,
  dropped, rejected (time stamp) and replayed, and the interlock's state;
* ``record_commands``: every message seen on the two command channels, including the final
  zeros, is appended to a JSON-lines file and fsynced (what the SIGTERM test reads: tests use
  ``memq://`` only, so the test process cannot listen to a subprocess's bus).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from eddy_drake.common import layouts
from eddy_drake.diagrams.command_recorder import CommandRecorder
from eddy_drake.diagrams.hardware_diagram import HardwareDiagram
from eddy_drake.rig import lcm_messages

STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


@dataclass
class HardwareRun:
    simulator: Simulator
    stopped_by_signal: int | None
    status: dict


def publish_zero_commands(hardware: HardwareDiagram, time_s: float = 0.0) -> None:
    """Publishes zero dipole commands and zero coil currents on the rig's channels, now."""
    count = hardware.stack.driver.layout.count
    outgoing = [
        (hardware.channels.dipole_commands, lcm_messages.dipole_command_coordinates(count)),
        (hardware.channels.coil_currents, lcm_messages.coil_current_coordinates(count)),
    ]
    if hardware.dipole_phasor_publisher is not None:
        outgoing.append(
            (hardware.channels.dipole_phasors, lcm_messages.dipole_phasor_coordinates(count))
        )
    for channel, coordinates in outgoing:
        message = lcm_messages.pack_signal(
            np.zeros(len(coordinates)), coordinates, time_s=time_s if math.isfinite(time_s) else 0.0
        )
        hardware.lcm.Publish(channel, message.encode())


def hardware_status(hardware: HardwareDiagram, root_context) -> dict:
    """Frames by outcome (received, dropped, rejected, replayed, ...) and the interlock's state."""
    camera_context = hardware.camera.GetMyContextFromRoot(root_context)
    interlock_context = hardware.interlock.GetMyContextFromRoot(root_context)
    fresh = layouts.is_valid(
        hardware.interlock.GetOutputPort("camera_fresh").Eval(interlock_context)[0]
    )
    return {
        "time_s": root_context.get_time(),
        "frames": hardware.camera.counts(camera_context),
        "field_allowed": bool(fresh),
    }


def format_status(status: dict) -> str:
    frames = ", ".join(f"{count} {name}" for name, count in status["frames"].items())
    interlock = "field allowed" if status["field_allowed"] else "ZERO (no fresh valid detection)"
    return f"hardware t={status['time_s']:.1f} s: frames {frames}; interlock {interlock}"


@contextlib.contextmanager
def _stop_on_signals(flag: dict):
    """Turns SIGINT/SIGTERM/SIGHUP into flag["signal"] (main thread only; restored on exit)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}

    def handler(number, frame):
        flag["signal"] = number

    for number in STOP_SIGNALS:
        previous[number] = signal.signal(number, handler)
    try:
        yield
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


def run_hardware(
    hardware: HardwareDiagram,
    duration_s: float,
    *,
    realtime_rate: float = 1.0,
    simulator: Simulator | None = None,
    status_period_s: float | None = 5.0,
    record_commands: str | os.PathLike | None = None,
    initialise=None,
) -> HardwareRun:
    """Advances the hardware diagram for ``duration_s`` at ``realtime_rate`` (1: the wall clock;
    0: as fast as possible), and publishes zero commands however it ends (module docstring).

    Args:
        simulator: a Simulator of a diagram that contains ``hardware.diagram`` (the
            hardware-in-the-loop diagram); default: one of ``hardware.diagram``.
        status_period_s: the status line's period in diagram time (None: only at the end).
        record_commands: a JSON-lines file for every command message (see ``CommandRecorder``).
        initialise: called with the simulator instead of ``simulator.Initialize()``.

    Returns:
        a ``HardwareRun``: the simulator, the signal that stopped the run (None: the duration was
        reached) and the final status.
    """
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s: must be finite and > 0 (got {duration_s})")
    recorder = (
        CommandRecorder(hardware.lcm, hardware.channels, record_commands)
        if (record_commands is not None)
        else None
    )
    simulator = simulator if simulator is not None else Simulator(hardware.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    flag = {"signal": None}
    next_status = [status_period_s if status_period_s else math.inf]

    def monitor(root_context):
        if status_period_s and root_context.get_time() >= next_status[0]:
            print(format_status(hardware_status(hardware, root_context)), file=sys.stderr)
            next_status[0] += status_period_s
        if flag["signal"] is not None:
            return EventStatus.ReachedTermination(
                hardware.diagram, f"stopped by signal {flag['signal']}"
            )
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    try:
        with _stop_on_signals(flag):
            if initialise is not None:
                initialise(simulator)
            else:
                simulator.Initialize()
            if flag["signal"] is None:
                simulator.AdvanceTo(duration_s)
    finally:
        publish_zero_commands(hardware, simulator.get_context().get_time())
        if recorder is not None:
            recorder.drain()
            recorder.close()
    status = hardware_status(hardware, simulator.get_context())
    print(format_status(status), file=sys.stderr)
    return HardwareRun(simulator, flag["signal"], status)
