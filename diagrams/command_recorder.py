"""``CommandRecorder``: every message on the rig's command channels, appended to a JSON-lines file.

What ``hardware_run.run_hardware(record_commands=...)`` writes, including the final zero commands: the
record a test of a run in another process reads (tests use ``memq://`` only, so the test process
cannot listen to a subprocess's bus).
"""

from __future__ import annotations

import json
import os

from drake import lcmt_drake_signal
from pydrake.lcm import DrakeLcmInterface

from eddy_drake.diagrams.rig_interface import LcmChannels


class CommandRecorder:
    """Appends every message on the command channels to a JSON-lines file, fsynced per line:
    {"channel", "timestamp_us", "val"}.  Subscribes on the hardware's own bus, so it records what
    was published (a memq:// bus delivers a process's messages to itself)."""

    def __init__(self, lcm: DrakeLcmInterface, channels: LcmChannels, path: str | os.PathLike):
        self._file = open(path, "w", encoding="utf-8")  # a log stream, not a result file
        self._lcm = lcm
        for channel in (channels.dipole_commands, channels.coil_currents, channels.dipole_phasors):
            lcm.Subscribe(channel, lambda data, channel=channel: self._write(channel, data))

    def _write(self, channel: str, data: bytes) -> None:
        message = lcmt_drake_signal.decode(data)
        record = {"channel": channel, "timestamp_us": message.timestamp, "val": list(message.val)}
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def drain(self) -> None:
        """Records what is still queued (the final zeros)."""
        for _ in range(3):
            self._lcm.HandleSubscriptions(10)

    def close(self) -> None:
        self._file.close()
