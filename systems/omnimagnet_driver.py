"""OmnimagnetDriver: the controller's command -> per-source dipoles and coil currents, within limits.

Input ``command`` (6, layouts.py: [source_index, dipole_strength, psi, xi, valid, time]); outputs
``dipole_commands`` (5 n: per source [m, omega_hat (3), frequency_hz]; only the commanded source is
nonzero, one source at a time as in the paper) and ``coil_currents`` (3 n: per source the
instantaneous currents of its x, y, z coils at the context time, i = R^T m(t) / alpha).

The dipole strength is capped by ``eddy_drake.rig.omnimagnet.max_dipole_strength`` (8 A per coil, 10 A
supply, 80 V at the rotation frequency, m_max), so no current over a full rotation exceeds a limit.
Watchdog: an invalid command, a non-finite one, a bad source index, or one whose time stamp is
more than ``watchdog_timeout_s`` from the context time gives zero dipoles and zero currents.

Stateless, with the ports, the limits cache and the watchdog of ``OmnimagnetDriverBase``.
"""

from __future__ import annotations

import numpy as np

from eddy_drake.common import layouts
from eddy_drake.physics.superposition import rotating_phasor
from eddy_drake.rig.omnimagnet import drive_outputs
from eddy_drake.systems.omnimagnet_driver_base import OmnimagnetDriverBase


class OmnimagnetDriver(OmnimagnetDriverBase):
    """Hardware-limited dipole commands and coil currents for n Omnimagnets.

    Input ports:
        command (6): [source_index, dipole_strength A m^2, psi rad, xi rad, valid, time s].
    Output ports:
        dipole_commands (5 n): per source [m A m^2, omega_hat (3), frequency Hz].
        coil_currents (3 n): per source the x, y, z coil currents at the context time, A.
        coil_power (1): their cycle-averaged power sum_coils R_c |I_c|^2 / 2, W.

    Args: as ``OmnimagnetDriverBase`` (layout, limits, watchdog_timeout_s).
    """

    _COMMAND_PORT = "command"
    _LIMITED_PORT = "dipole_commands"
    _LIMITED_NOUN = "dipoles"

    @staticmethod
    def _sizes(count):
        return layouts.COMMAND_SIZE, layouts.DIPOLE_COMMAND_WIDTH * count, layouts.COMMAND_TIME

    def _drive(self, command, time, *, with_currents):
        return drive_outputs(
            command, time, self._layout, self._limits, self._timeout, with_currents=with_currents
        )

    def _limited_command(self, command, time):
        return self._drive(command, time, with_currents=False)[0]

    def _coil_currents(self, command, time):
        return self._drive(command, time, with_currents=True)[1]

    def _phasors_of(self, limited):
        # Per source [m, omega_hat, f]: the rotating phasor m (u - j v) (zero for m = 0).
        rows = np.asarray(limited).reshape(-1, layouts.DIPOLE_COMMAND_WIDTH)
        phasors = np.zeros((len(rows), 3), dtype=complex)
        for i in np.flatnonzero(rows[:, 0] > 0.0):
            phasors[i] = rotating_phasor(rows[i, 0], rows[i, 1:4])
        return phasors
