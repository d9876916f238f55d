"""OmnimagnetDriver: the controller's command -> per-source dipoles and coil currents, within limits.

Input ``command`` (6, layouts.py: [source_index, dipole_strength, psi, xi, valid, time]); outputs
``dipole_commands`` (5 n: per source [m, omega_hat (3), frequency_hz]; only the commanded source is
nonzero, one source at a time as in the paper) and ``coil_currents`` (3 n: per source the
instantaneous currents of its x, y, z coils at the context time, i = R^T m(t) / alpha).

The dipole strength is capped by ``eddy_drake.omnimagnet.max_dipole_strength`` (8 A per coil, 10 A
supply, 80 V at the rotation frequency, m_max), so no current over a full rotation exceeds a limit.
Watchdog: an invalid command, a non-finite one, a bad source index, or one whose time stamp is
more than ``watchdog_timeout_s`` from the context time gives zero dipoles and zero currents.

Stateless: both outputs are direct feedthrough of ``command`` and depend on time (the rotating
phase); their declared prerequisites are exactly those two.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake import layouts
from eddy_drake.omnimagnet import drive_outputs
from eddy_drake.sources import OmnimagnetLimits, SourceLayout
from eddy_drake.validation import as_positive_array


class OmnimagnetDriver(LeafSystem):
    """Hardware-limited dipole commands and coil currents for n Omnimagnets.

    Args:
        layout: the sources (their orientations world_R_magnet set the coil axes).
        limits: Omnimagnet hardware limits.
        watchdog_timeout_s: largest accepted |context time - command time|, s.
    """

    def __init__(
        self,
        layout: SourceLayout,
        limits: OmnimagnetLimits | None = None,
        *,
        watchdog_timeout_s: float = 0.5,
    ):
        super().__init__()
        self._layout = layout
        self._limits = limits if limits is not None else OmnimagnetLimits()
        self._timeout = float(as_positive_array("watchdog_timeout_s", watchdog_timeout_s))
        count = layout.count
        self._memo_key = None
        self._memo_value = None
        self._command = self.DeclareVectorInputPort("command", layouts.COMMAND_SIZE)
        prerequisites = {self.input_port_ticket(self._command.get_index()), self.time_ticket()}
        self.DeclareVectorOutputPort(
            "dipole_commands",
            BasicVector(layouts.DIPOLE_COMMAND_WIDTH * count),
            self._calc_dipole_commands,
            prerequisites_of_calc=prerequisites,
        )
        self.DeclareVectorOutputPort(
            "coil_currents",
            BasicVector(3 * count),
            self._calc_coil_currents,
            prerequisites_of_calc=prerequisites,
        )

    @property
    def layout(self) -> SourceLayout:
        return self._layout

    @property
    def limits(self) -> OmnimagnetLimits:
        return self._limits

    def _outputs(self, context):
        return drive_outputs(
            self._command.Eval(context),
            context.get_time(),
            self._layout,
            self._limits,
            self._timeout,
        )

    def _calc_dipole_commands(self, context, output):
        # The dipole commands depend on time only through the watchdog, so the limit computation
        # (the expensive part, evaluated at every integrator step in simulation) is memoised on the
        # command: a cache of a pure function, not state.
        command = self._command.Eval(context)
        key = command.tobytes()
        if key != self._memo_key:
            self._memo_key = key
            self._memo_value = drive_outputs(
                command, command[layouts.COMMAND_TIME], self._layout, self._limits, self._timeout
            )[0]
        age = context.get_time() - command[layouts.COMMAND_TIME]
        fresh = np.isfinite(age) and abs(age) <= self._timeout
        output.SetFromVector(self._memo_value if fresh else np.zeros_like(self._memo_value))

    def _calc_coil_currents(self, context, output):
        output.SetFromVector(self._outputs(context)[1])
