"""OmnimagnetDriverBase: what the two Omnimagnet drivers share (ports, limits cache, watchdog).

``OmnimagnetDriver`` (one rotating dipole at a time) and ``PhasorOmnimagnetDriver`` (a phasor per
source, superposed) both take one command vector stamped with its time, scale it into every
hardware limit of ``eddy_drake.rig`` and give the limited command and the instantaneous coil
currents i = R^T m(t) / alpha.  What differs is the command's layout and the limiting numerics: a
subclass names its ports and gives their sizes and two functions of ``(command, time)``.

Stateless: both outputs are direct feedthrough of the command and depend on time (the rotating
phase); their declared prerequisites are exactly those two.  The limited command depends on the
command alone (time enters only through the watchdog), so it is a Drake cache entry
(``DeclareCacheEntry``, prerequisite: the command input) computed once per new command however
often the integrator evaluates the output.

``coil_power`` (1) is the cycle-averaged Joule heat of the limited command's coil currents,
sum_coils R_c |I_c|^2 / 2 (``eddy_drake.rig.phasor_drive.coil_power``, R_c the limits' coil
resistance), zero when the command is stale: what the run spends, logged as its own column.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from eddy_drake.common.validation import as_positive_array
from eddy_drake.physics.sources import OmnimagnetLimits, SourceLayout
from eddy_drake.rig.phasor_drive import coil_power

#: What a driver subclass defines (the class docstring).
_SUBCLASS_HOOKS = ("_sizes", "_limited_command", "_coil_currents", "_phasors_of")


class OmnimagnetDriverBase(LeafSystem):
    """The base of the Omnimagnet drivers: a limited command and coil currents for n sources.

    Input ports:
        the command (named by the subclass): a vector whose entry ``_command_time_index`` is its
            time stamp, s.
    Output ports:
        the limited command (named by the subclass), zero when the command is stale.
        coil_currents (3 n): per source the x, y, z coil currents at the context time, A.
        coil_power (1): the cycle-averaged power of the limited command's coil currents, W.

    A subclass sets ``_COMMAND_PORT``, ``_LIMITED_PORT`` (the two names) and ``_LIMITED_NOUN``
    (what the command holds, for the cache entry's name) and defines (checked on construction):

    * ``_sizes(count)`` (static): (command size, limited output size, index of the command's time
      stamp) for n sources;
    * ``_limited_command(command, time)``: the limited output (zeros when the watchdog rejects it);
    * ``_coil_currents(command, time)``: the 3 n coil currents (zeros when rejected);
    * ``_phasors_of(limited)``: the (n, 3) complex dipole phasors of a limited command, for the power.

    Args:
        layout: the sources (their orientations world_R_magnet set the coil axes).
        limits: Omnimagnet hardware limits (None: the defaults).
        watchdog_timeout_s: largest accepted |context time - command time|, s.
    """

    _COMMAND_PORT: str
    _LIMITED_PORT: str
    _LIMITED_NOUN: str

    def __init__(
        self,
        layout: SourceLayout,
        limits: OmnimagnetLimits | None = None,
        *,
        watchdog_timeout_s: float = 0.5,
    ):
        super().__init__()
        missing = [name for name in _SUBCLASS_HOOKS if not hasattr(self, name)]
        if missing:
            raise TypeError(f"{type(self).__name__}: a driver must define {missing}")
        self._layout = layout
        self._limits = limits if limits is not None else OmnimagnetLimits()
        self._timeout = float(as_positive_array("watchdog_timeout_s", watchdog_timeout_s))
        command_size, limited_size, self._command_time_index = self._sizes(layout.count)
        self._command = self.DeclareVectorInputPort(self._COMMAND_PORT, command_size)
        self._limited = self.DeclareCacheEntry(
            f"the command's {self._LIMITED_NOUN} within the hardware limits (before the watchdog)",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(limited_size)),
                calc=self._calc_limited,
            ),
            {self._command.ticket()},
        )
        prerequisites = {self._command.ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort(
            self._LIMITED_PORT,
            BasicVector(limited_size),
            self._calc_limited_output,
            prerequisites_of_calc=prerequisites,
        )
        self.DeclareVectorOutputPort(
            "coil_currents",
            BasicVector(3 * layout.count),
            self._calc_coil_currents,
            prerequisites_of_calc=prerequisites,
        )
        self.DeclareVectorOutputPort(
            "coil_power", BasicVector(1), self._calc_coil_power, prerequisites_of_calc=prerequisites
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
        value.set_value(self._limited_command(command, command[self._command_time_index]))

    def _fresh(self, context) -> bool:
        command = self._command.Eval(context)
        age = context.get_time() - command[self._command_time_index]
        return bool(np.isfinite(age) and abs(age) <= self._timeout)

    def _calc_limited_output(self, context, output):
        if self._fresh(context):
            output.SetFromVector(self._limited.Eval(context))
        else:
            output.SetFromVector(np.zeros(output.size()))

    def _calc_coil_power(self, context, output):
        power = 0.0
        if self._fresh(context):
            phasors = self._phasors_of(self._limited.Eval(context))
            power = float(np.sum(coil_power(phasors, self._layout.orientations, self._limits)))
        output.SetFromVector([power])

    def _calc_coil_currents(self, context, output):
        output.SetFromVector(self._coil_currents(self._command.Eval(context), context.get_time()))
