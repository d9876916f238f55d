"""PhasorOmnimagnetDriver: phasor commands for every source at once -> limited phasors and currents.

Input ``phasor_command`` (6 n + 2, layouts.py: per source [Re M (3), Im M (3)], then [valid,
time]); outputs ``dipole_phasors`` (6 n: the phasors scaled per source into every limit of
``eddy_drake.rig.phasor_drive``, packed as the command) and ``coil_currents`` (3 n: per source the
instantaneous currents of its x, y, z coils at the context time, Re(R^T M e^{jwt}) / alpha).

Watchdog and fail safe as ``OmnimagnetDriver``: an invalid flag, any non-finite entry, or a time
stamp more than ``watchdog_timeout_s`` from the context time gives zero phasors and zero currents.
The one-source rotating command is the special case of one nonzero, circular phasor
(``superposition.rotating_phasor``): this driver then produces exactly the currents of
``OmnimagnetDriver``.  Stateless; both outputs are direct feedthrough of the command and time, with
the ports, the limits cache and the watchdog of ``OmnimagnetDriverBase``.
"""

from __future__ import annotations

from eddy_drake.common import layouts
from eddy_drake.rig.phasor_drive import drive_phasor_outputs, limited_command_phasors
from eddy_drake.systems.omnimagnet_driver_base import OmnimagnetDriverBase


class PhasorOmnimagnetDriver(OmnimagnetDriverBase):
    """Hardware-limited dipole phasors and coil currents for n Omnimagnets driven at once.

    Input ports:
        phasor_command (6 n + 2): per source [Re M (3), Im M (3)] A m^2, then [valid, time s].
    Output ports:
        dipole_phasors (6 n): the phasors scaled per source into every limit, A m^2.
        coil_currents (3 n): per source the x, y, z coil currents at the context time, A.
        coil_power (1): their cycle-averaged power sum_coils R_c |I_c|^2 / 2, W.

    Args: as ``OmnimagnetDriverBase`` (layout, limits, watchdog_timeout_s).
    """

    _COMMAND_PORT = "phasor_command"
    _LIMITED_PORT = "dipole_phasors"
    _LIMITED_NOUN = "phasors"

    @staticmethod
    def _sizes(count):
        sizes = layouts.phasor_command_size(count), layouts.PHASOR_WIDTH * count
        return (*sizes, layouts.phasor_command_time(count))

    def _limited_command(self, command, time):
        return layouts.pack_phasors(
            limited_command_phasors(command, time, self._layout, self._limits, self._timeout)
        )

    def _coil_currents(self, command, time):
        return drive_phasor_outputs(command, time, self._layout, self._limits, self._timeout)[1]

    def _phasors_of(self, limited):
        return layouts.unpack_phasors(limited)
