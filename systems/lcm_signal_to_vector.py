"""LcmSignalToVector: the vector of the newest ``lcmt_drake_signal`` from an LcmSubscriberSystem.

Input ``message`` (abstract ``drake.lcmt_drake_signal``); outputs ``signal`` (``size``) and
``message_time`` (1: the sender's timestamp, s; NaN before the first message).  Before the first
message arrives the subscriber holds an empty message and ``signal`` is ``default`` (zeros: for the
dipole commands, no field).  A message of the wrong size raises: the two ends disagree on the number
of sources.  Stateless, direct feedthrough; the unpacking is ``eddy_drake.lcm_messages``.
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_drake_signal
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from eddy_drake import lcm_messages


class LcmSignalToVector(LeafSystem):
    def __init__(self, size: int, default=None):
        """Args:
        size: entries of the vector.
        default: the output before any message (zeros if None).
        """
        super().__init__()
        if int(size) < 1:
            raise ValueError(f"size: must be >= 1 (got {size})")
        self._size = int(size)
        self._default = np.zeros(self._size) if default is None else np.asarray(default, float)
        if self._default.shape != (self._size,):
            raise ValueError(f"default: expected {self._size} entries (got {self._default.shape})")
        self._message = self.DeclareAbstractInputPort(
            "message", AbstractValue.Make(lcmt_drake_signal())
        )
        self.DeclareVectorOutputPort(
            "signal",
            self._size,
            self._calc_signal,
            prerequisites_of_calc={self._message.ticket()},
        )
        self.DeclareVectorOutputPort(
            "message_time",
            1,
            self._calc_message_time,
            prerequisites_of_calc={self._message.ticket()},
        )

    def _calc_signal(self, context, output):
        values = lcm_messages.unpack_signal(self._message.Eval(context), self._size)
        output.SetFromVector(self._default if values is None else values)

    def _calc_message_time(self, context, output):
        message = self._message.Eval(context)
        stamp = np.nan if message.dim == 0 else lcm_messages.utime_to_seconds(message.timestamp)
        output.SetFromVector([stamp])
