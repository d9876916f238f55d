"""PhasorOmnimagnetDriver: phasor commands for every source at once -> limited phasors and currents.

Input ``phasor_command`` (6 n + 2, layouts.py: per source [Re M (3), Im M (3)], then [valid,
time]); outputs ``dipole_phasors`` (6 n: the phasors scaled per source into every limit of
``eddy_drake.rig.phasor_drive``, packed as the command) and ``coil_currents`` (3 n: per source the
instantaneous currents of its x, y, z coils at the context time, Re(R^T M e^{jwt}) / alpha).

Watchdog and fail safe as ``OmnimagnetDriver``: an invalid flag, any non-finite entry, or a time
stamp more than ``watchdog_timeout_s`` from the context time gives zero phasors and zero currents.
The one-source rotating command is the special case of one nonzero, circular phasor
(``superposition.rotating_phasor``): this driver then produces exactly the currents of
``OmnimagnetDriver``.  Stateless; both outputs are direct feedthrough of the command and time.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from eddy_drake.common import layouts
from eddy_drake.common.validation import as_positive_array
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout
from eddy_drake.rig.phasor_drive import drive_phasor_outputs, limited_command_phasors


class PhasorOmnimagnetDriver(LeafSystem):
    """Hardware-limited dipole phasors and coil currents for n Omnimagnets driven at once.

    Input ports:
        phasor_command (6 n + 2): per source [Re M (3), Im M (3)] A m^2, then [valid, time s].
    Output ports:
        dipole_phasors (6 n): the phasors scaled per source into every limit, A m^2.
        coil_currents (3 n): per source the x, y, z coil currents at the context time, A.

    Input ports:
        phasor_command (6 n + 2): per source [Re M (3), Im M (3)] A m^2, then valid, time s
    Output ports:
        dipole_phasors (6 n): the limited phasors, A m^2
        coil_currents (3 n): per source coil x, y, z currents at the context time, A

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
        self._command = self.DeclareVectorInputPort(
            "phasor_command", layouts.phasor_command_size(count)
        )
        # The limited phasors depend on the command alone (time enters only through the
        # watchdog): a cache entry computed once per new command, as in OmnimagnetDriver.
        self._limited = self.DeclareCacheEntry(
            "the command's phasors within the hardware limits (before the watchdog)",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(layouts.PHASOR_WIDTH * count)),
                calc=self._calc_limited,
            ),
            {self._command.ticket()},
        )
        prerequisites = {self._command.ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort(
            "dipole_phasors",
            BasicVector(layouts.PHASOR_WIDTH * count),
            self._calc_dipole_phasors,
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

    def _calc_limited(self, context, value):
        # Evaluated at the command's own time stamp, so the watchdog passes a valid command here
        # and the output applies it against the context time.
        command = self._command.Eval(context)
        stamp = command[layouts.phasor_command_time(self._layout.count)]
        value.set_value(
            layouts.pack_phasors(
                limited_command_phasors(command, stamp, self._layout, self._limits, self._timeout)
            )
        )

    def _calc_dipole_phasors(self, context, output):
        command = self._command.Eval(context)
        age = context.get_time() - command[layouts.phasor_command_time(self._layout.count)]
        limited = self._limited.Eval(context)
        fresh = np.isfinite(age) and abs(age) <= self._timeout
        output.SetFromVector(limited if fresh else np.zeros_like(limited))

    def _calc_coil_currents(self, context, output):
        output.SetFromVector(
            drive_phasor_outputs(
                self._command.Eval(context),
                context.get_time(),
                self._layout,
                self._limits,
                self._timeout,
            )[1]
        )
