"""VectorToLcmSignal: a vector input as an ``lcmt_drake_signal`` message, for an LcmPublisherSystem.

Input ``signal`` (len(coordinates)); output ``message`` (abstract ``drake.lcmt_drake_signal``) with a
name per entry and the context time as ``timestamp`` (microseconds).  Stateless, direct feedthrough;
the packing is ``eddy_drake.rig.lcm_messages.pack_signal``.  Used for the driver's dipole commands and
coil currents on their way to the rig.
"""

from __future__ import annotations

from drake import lcmt_drake_signal
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from eddy_drake.rig import lcm_messages


class VectorToLcmSignal(LeafSystem):
    """VectorToLcmSignal.

    Input ports:
        signal (len(coordinates)): values in the coordinates' units
    Output ports:
        message: abstract ``drake.lcmt_drake_signal`` (the coordinate names, timestamp in microseconds)
    """

    def __init__(self, coordinates: list[str]):
        """Args:
        coordinates: one name per vector entry (``lcm_messages.dipole_command_coordinates``).
        """
        super().__init__()
        if not coordinates:
            raise ValueError("coordinates: need at least one entry name")
        self._coordinates = list(coordinates)
        self._signal = self.DeclareVectorInputPort("signal", len(self._coordinates))
        self.DeclareAbstractOutputPort(
            "message",
            lambda: AbstractValue.Make(lcmt_drake_signal()),
            self._calc_message,
            prerequisites_of_calc={self._signal.ticket(), self.time_ticket()},
        )

    def _calc_message(self, context, output):
        message = lcm_messages.pack_signal(
            self._signal.Eval(context), self._coordinates, time_s=context.get_time()
        )
        output.set_value(message)
