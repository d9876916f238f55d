"""OmnimagnetDriver: the controller's command -> per-source dipoles and coil currents, within limits.

Input ``command`` (6, layouts.py: [source_index, dipole_strength, psi, xi, valid, time]); outputs
``dipole_commands`` (5 n: per source [m, omega_hat (3), frequency_hz]; only the commanded source is
nonzero, one source at a time as in the paper) and ``coil_currents`` (3 n: per source the
instantaneous currents of its x, y, z coils at the context time, i = R^T m(t) / alpha).

The dipole strength is capped by ``eddy_drake.rig.omnimagnet.max_dipole_strength`` (8 A per coil, 10 A
supply, 80 V at the rotation frequency, m_max), so no current over a full rotation exceeds a limit.
Watchdog: an invalid command, a non-finite one, a bad source index, or one whose time stamp is
more than ``watchdog_timeout_s`` from the context time gives zero dipoles and zero currents.

Stateless: both outputs are direct feedthrough of ``command`` and depend on time (the rotating
phase); their declared prerequisites are exactly those two.  The limited dipoles depend on the
command alone (time enters only through the watchdog), so they are a Drake cache entry
(``DeclareCacheEntry``, prerequisite: the command input) computed once per new command however
often the integrator evaluates the output.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from eddy_drake.common import layouts
from eddy_drake.common.validation import as_positive_array
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout
from eddy_drake.rig.omnimagnet import drive_outputs


class OmnimagnetDriver(LeafSystem):
    """Hardware-limited dipole commands and coil currents for n Omnimagnets.

    Input ports:
        command (6): [source_index, dipole_strength A m^2, psi rad, xi rad, valid, time s].
    Output ports:
        dipole_commands (5 n): per source [m A m^2, omega_hat (3), frequency Hz].
        coil_currents (3 n): per source the x, y, z coil currents at the context time, A.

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
        self._command = self.DeclareVectorInputPort("command", layouts.COMMAND_SIZE)
        self._limited_dipoles = self.DeclareCacheEntry(
            "the command's dipoles within the hardware limits (before the watchdog)",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(layouts.DIPOLE_COMMAND_WIDTH * count)),
                calc=self._calc_limited_dipoles,
            ),
            {self._command.ticket()},
        )
        prerequisites = {self._command.ticket(), self.time_ticket()}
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

    def _calc_limited_dipoles(self, context, value):
        # Evaluated at the command's own time stamp, so the watchdog passes a valid command here
        # and the output applies it against the context time.
        command = self._command.Eval(context)
        value.set_value(
            drive_outputs(
                command,
                command[layouts.COMMAND_TIME],
                self._layout,
                self._limits,
                self._timeout,
                with_currents=False,
            )[0]
        )

    def _calc_dipole_commands(self, context, output):
        command = self._command.Eval(context)
        age = context.get_time() - command[layouts.COMMAND_TIME]
        fresh = np.isfinite(age) and abs(age) <= self._timeout
        if fresh:
            output.SetFromVector(self._limited_dipoles.Eval(context))
        else:
            output.SetFromVector(np.zeros(output.size()))

    def _calc_coil_currents(self, context, output):
        output.SetFromVector(self._outputs(context)[1])
