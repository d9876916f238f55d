"""PhasorToRotatingCommand: serves a rig that takes one source at a time from a phasor command.

Inputs ``dipole_phasors`` (6 n, layouts.py: the phasor driver's limited phasors) and
``dipole_commands`` (5 n, the one-source driver's); output ``dipole_commands`` (5 n) for a rig
that only knows the one-source rotating command:

* phasors all zero: the one-source command passes through (one-at-a-time actuation);
* exactly one source nonzero and circular (M^T M = 0: a dipole rotating at constant strength,
  ``phasor_drive.as_rotating_command``): that source's command [m, omega_hat, f], the others zero;
* anything else (several sources, an elliptical or linear dipole, a non-finite entry): zero field,
  since such a rig cannot produce it and a part of it would be a different wrench.

Stateless, direct feedthrough.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts
from eddy_drake.common.validation import as_positive_array
from eddy_drake.rig.phasor_drive import as_rotating_command


class PhasorToRotatingCommand(LeafSystem):
    """The one-source rig's command from a phasor command (module docstring).

    Input ports:
        dipole_phasors (6 n): per source [Re M (3), Im M (3)], A m^2
        dipole_commands (5 n): per source [m A m^2, omega_hat (3), frequency Hz]
    Output ports:
        dipole_commands (5 n): what the one-source rig is sent

    Args:
        source_count: n.
        frequency_hz: the phasors' common frequency, Hz.
    """

    def __init__(self, source_count: int, frequency_hz: float):
        super().__init__()
        count = int(source_count)
        if count < 1:
            raise ValueError(f"source_count: must be >= 1 (got {source_count})")
        self._count = count
        self._frequency = float(as_positive_array("frequency_hz", frequency_hz))
        self._phasors = self.DeclareVectorInputPort("dipole_phasors", layouts.PHASOR_WIDTH * count)
        self._commands = self.DeclareVectorInputPort(
            "dipole_commands", layouts.DIPOLE_COMMAND_WIDTH * count
        )
        self.DeclareVectorOutputPort(
            "dipole_commands",
            BasicVector(layouts.DIPOLE_COMMAND_WIDTH * count),
            self._calc,
            prerequisites_of_calc={self._phasors.ticket(), self._commands.ticket()},
        )

    def _calc(self, context, output):
        output.SetFromVector(
            rotating_command_for(
                self._phasors.Eval(context), self._commands.Eval(context), self._frequency
            )
        )


def rotating_command_for(phasors, commands, frequency_hz) -> np.ndarray:
    """The 5 n command of the module docstring (pure function, for tests and the hardware)."""
    packed = np.asarray(phasors, dtype=float).reshape(-1)
    commands = np.asarray(commands, dtype=float).reshape(-1)
    out = np.zeros_like(commands)
    if not np.all(np.isfinite(packed)):
        return out
    if not np.any(packed):
        return commands.copy() if np.all(np.isfinite(commands)) else out
    rotating = as_rotating_command(layouts.unpack_phasors(packed))
    if rotating is None:
        return out
    index, strength, axis = rotating
    out = out.reshape(-1, layouts.DIPOLE_COMMAND_WIDTH)
    out[index] = [strength, *axis, frequency_hz]
    return out.reshape(-1)
