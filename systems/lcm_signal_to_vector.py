"""LcmSignalToVector: the vector of the newest ``lcmt_drake_signal``, validated, with a watchdog.

Input ``message`` (abstract ``drake.lcmt_drake_signal``, from an LcmSubscriberSystem); outputs
``signal`` (``size``) and ``message_time`` (1: the sender's timestamp, s; NaN before the first
message).  The unpacking is ``eddy_drake.rig.lcm_messages``.

What comes off the bus is untrusted; the output is ``default`` (zeros: for the dipole
commands, no field) whenever there is doubt:
* before the first message (the subscriber holds an empty message);
* for a message that does not unpack: wrong size (the two ends disagree on the number of sources),
  NaN or Inf entries.  It is dropped and counted, never raised out of the Simulator;
* with ``timeout_s``: once the newest message has been on the input for longer than ``timeout_s``
  on this system's own clock (its arrival is recorded by a periodic poll every ``period_s``), so a
  sender that stops, or dies, cannot leave its last command standing.  The sender's time stamp is
  not trusted for this: its clock need not be ours.
``sanitize`` (optional) maps an accepted vector to one within limits (``(vector, unchanged)``, e.g.
``lcm_messages.sanitize_dipole_commands``); messages it had to change are counted ``clipped``.

The output is direct feedthrough of the message (a new message applies at once) and depends on the
poll's state and on time.
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_drake_signal
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common.validation import as_positive_array
from eddy_drake.rig import lcm_messages

COUNT_NAMES = ("received", "dropped", "clipped")
# Discrete state: [timestamp of the newest message seen (NaN: none), its arrival time, counts].
_SEEN, _ARRIVAL = 0, 1
_COUNTS = slice(2, 2 + len(COUNT_NAMES))


class LcmSignalToVector(LeafSystem):
    """LcmSignalToVector.

    Input ports:
        message: abstract ``drake.lcmt_drake_signal``
    Output ports:
        signal (size): the message's values, in the units of its coordinates
        message_time (1): the accepted message's time, s
    """

    def __init__(
        self,
        size: int,
        default=None,
        *,
        sanitize=None,
        timeout_s: float | None = None,
        period_s: float = 0.1,
    ):
        """Args:
        size: entries of the vector.
        default: the output before any message, for a bad one and after a timeout (zeros).
        sanitize: None, or a function vector -> (vector within limits, unchanged).
        timeout_s: None (hold the newest message forever), or the watchdog's limit, s.
        period_s: the poll that records arrivals and counts messages.
        """
        super().__init__()
        if int(size) < 1:
            raise ValueError(f"size: must be >= 1 (got {size})")
        self._size = int(size)
        self._default = np.zeros(self._size) if default is None else np.asarray(default, float)
        if self._default.shape != (self._size,):
            raise ValueError(f"default: expected {self._size} entries (got {self._default.shape})")
        self._sanitize = sanitize
        self._timeout = (
            None if timeout_s is None else float(as_positive_array("timeout_s", timeout_s))
        )
        period_s = float(as_positive_array("period_s", period_s))
        self._memo_key = None
        self._memo_value = None
        self._message = self.DeclareAbstractInputPort(
            "message", AbstractValue.Make(lcmt_drake_signal())
        )
        initial = np.zeros(2 + len(COUNT_NAMES))
        initial[[_SEEN, _ARRIVAL]] = [np.nan, -np.inf]
        self._status_index = self.DeclareDiscreteState(BasicVector(initial))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._poll)
        self.DeclareVectorOutputPort(
            "signal",
            self._size,
            self._calc_signal,
            prerequisites_of_calc={
                self._message.ticket(),
                self.discrete_state_ticket(self._status_index),
                self.time_ticket(),
            },
        )
        self.DeclareVectorOutputPort(
            "message_time",
            1,
            self._calc_message_time,
            prerequisites_of_calc={self._message.ticket()},
        )

    def counts(self, context) -> dict[str, int]:
        """Messages so far in ``context`` (this system's): received (valid), dropped, clipped."""
        values = context.get_discrete_state(self._status_index).value()[_COUNTS]
        return dict(zip(COUNT_NAMES, (int(v) for v in values), strict=True))

    def _checked(self, message):
        """(vector or None for a bad or absent message, unchanged by ``sanitize``), memoised on the
        message: a cache of a pure function (the output is evaluated at every integrator step)."""
        key = (message.timestamp, message.dim, tuple(message.val))
        if key != self._memo_key:
            try:
                values = lcm_messages.unpack_signal(message, self._size)
            except ValueError:
                values = None
            unchanged = True
            if values is not None and self._sanitize is not None:
                values, unchanged = self._sanitize(values)
            self._memo_key, self._memo_value = key, (values, unchanged)
        return self._memo_value

    def _poll(self, context, discrete_state):
        message = self._message.Eval(context)
        status = context.get_discrete_state(self._status_index).value().copy()
        if message.dim == 0 and not message.val or float(message.timestamp) == status[_SEEN]:
            return
        values, unchanged = self._checked(message)
        status[_SEEN] = float(message.timestamp)
        status[_ARRIVAL] = context.get_time()
        outcome = "dropped" if values is None else ("received" if unchanged else "clipped")
        status[2 + COUNT_NAMES.index(outcome)] += 1.0
        discrete_state.set_value(int(self._status_index), status)

    def _calc_signal(self, context, output):
        message = self._message.Eval(context)
        values, _ = self._checked(message)
        if values is not None and self._timeout is not None:
            status = context.get_discrete_state(self._status_index).value()
            # A message the poll has not seen yet arrived since the last poll: it is fresh.
            seen = float(message.timestamp) == status[_SEEN]
            if seen and not context.get_time() - status[_ARRIVAL] <= self._timeout:
                values = None
        output.SetFromVector(self._default if values is None else values)

    def _calc_message_time(self, context, output):
        message = self._message.Eval(context)
        stamp = np.nan if message.dim == 0 else lcm_messages.utime_to_seconds(message.timestamp)
        output.SetFromVector([stamp])
