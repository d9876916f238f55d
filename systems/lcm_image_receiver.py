"""LcmImageReceiver: camera frames from ``lcmt_image`` messages, as the pose sensor's image ports.

Input ``lcmt_image`` (abstract ``drake.lcmt_image``, from an LcmSubscriberSystem on the camera
channel); outputs ``image`` (abstract ``ImageGrey8U``) and ``image_time`` (1, s; -inf before the
first frame), the ports ``ArucoPoseSensor`` reads, like the simulated ``ArucoCamera``'s.

A periodic unrestricted update polls the subscriber's newest message; a message it has not seen
(a new ``header.seq`` or ``header.utime``) is decoded (``eddy_drake.rig.lcm_messages``: raw, zlib, PNG
or JPEG; colour converted to grey) and held in abstract state.  No new message: the frame and its
time stay, so the sensor does not process it again and the camera interlock can time out.

Time stamps (``time_stamp``):
* ``"arrival"`` (default): the context time of the poll that first saw the frame.  Right for a
  camera in another process or on another machine, whose clock is not the diagram's; late by at
  most one poll period plus the transport.
* ``"header"``: the sender's capture time, ``header.utime``.  Exact when the sender runs on the
  diagram's clock (the rig emulator in the same Simulator).

Fail safe (the rig path): every new message is validated where it enters, and a bad one
is dropped and counted, never raised out of the Simulator:
* ``dropped``: it does not decode (garbage bytes, bad compression, a size that does not match its
  header; bytes that are no ``lcmt_image`` at all reach it as the marker of
  ``eddy_drake.systems.untrusted_lcm_subscriber``) or is not the camera model's size;
* ``rejected``: its time stamp is in the receiver's future (more than ``clock_tolerance_s`` ahead),
  older than ``max_age_s``, or not newer than the frame held (header stamps only; one
  future-stamped frame must not make every later real frame look old);
* ``replayed``: its pixels are within the noise floor (``change_floor``, grey levels of mean
  absolute difference) of a frame accepted in the last ``memory_s`` seconds
  (``eddy_drake.sensing.frame_freshness``).  A real sensor's noise changes every frame, so a frozen
  frame, a frozen frame with a bit toggled, or a ring of old frames re-sent under new sequence
  numbers is a stuck or hostile sender: it is not passed on as a new frame, the pose sensor sees no
  detection, and the interlock times out.
Declared sizes are checked before anything is decompressed: a header that is not the camera
model's size, or a PNG/JPEG whose own header disagrees with it, is dropped undecoded, and zlib
inflates at most one frame (``lcm_messages.unpack_grey_image``'s ``expected_size``).
The counts are in the discrete state (``counts``) for the hardware's status line.
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_image
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageGrey8U

from eddy_drake.common.validation import as_nonnegative_array, as_positive_array
from eddy_drake.rig import lcm_messages
from eddy_drake.sensing.frame_freshness import FrameHistory

TIME_STAMPS = ("arrival", "header")

# Discrete state: [stamp of the held frame (-inf: none), seq and utime of the newest message seen,
# then the counts].
_STAMP, _SEEN_SEQ, _SEEN_UTIME = 0, 1, 2
COUNT_NAMES = ("received", "dropped", "rejected", "replayed")
_COUNTS = slice(3, 3 + len(COUNT_NAMES))


class LcmImageReceiver(LeafSystem):
    """Polls an image subscriber at the frame rate.

    Input ports:
        lcmt_image: abstract ``drake.lcmt_image`` from an LcmSubscriberSystem
    Output ports:
        image: abstract ``ImageGrey8U`` (width x height, grey levels 0-255)
        image_time (1): the accepted frame's time stamp, s

    Args:
        width, height: the frame size the camera model expects (other sizes are dropped).
        period_s: poll period (the camera's frame period, or shorter).
        offset_s: time of the first poll.
        time_stamp: "arrival" or "header" (see the module docstring).
        max_age_s: header stamps: oldest accepted frame, s before the receiver's clock.
        clock_tolerance_s: header stamps: largest accepted lead over the receiver's clock, s.
        change_floor: a frame within this mean absolute difference (grey levels) of a frame of
            the last ``memory_s`` is replayed (``frame_freshness.FrameHistory``).
        memory_s: how long an accepted frame is remembered, s.
    """

    def __init__(
        self,
        width: int,
        height: int,
        *,
        period_s: float = 1.0 / 30.0,
        offset_s: float = 0.0,
        time_stamp: str = "arrival",
        max_age_s: float = 1.0,
        clock_tolerance_s: float = 1e-3,
        change_floor: float = 0.25,
        memory_s: float = 10.0,
    ):
        super().__init__()
        if time_stamp not in TIME_STAMPS:
            raise ValueError(f"time_stamp: must be one of {list(TIME_STAMPS)} (got {time_stamp!r})")
        self._width, self._height = int(width), int(height)
        if self._width < 1 or self._height < 1:
            raise ValueError(f"width, height: must be positive (got {width}x{height})")
        self._use_header_time = time_stamp == "header"
        period_s = float(as_positive_array("period_s", period_s))
        self._max_age = float(as_positive_array("max_age_s", max_age_s))
        self._tolerance = float(as_nonnegative_array("clock_tolerance_s", clock_tolerance_s))
        self._message = self.DeclareAbstractInputPort(
            "lcmt_image", AbstractValue.Make(lcmt_image())
        )
        self._image_index = self.DeclareAbstractState(
            AbstractValue.Make(ImageGrey8U(self._width, self._height))
        )
        self._history_index = self.DeclareAbstractState(
            AbstractValue.Make(FrameHistory(change_floor, memory_s, period_s))
        )
        initial = np.zeros(3 + len(COUNT_NAMES))
        initial[[_STAMP, _SEEN_SEQ, _SEEN_UTIME]] = [-np.inf, np.nan, np.nan]
        self._status_index = self.DeclareDiscreteState(BasicVector(initial))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, float(offset_s), self._poll)
        self.DeclareVectorOutputPort(
            "image_time",
            1,
            self._calc_image_time,
            prerequisites_of_calc={self.discrete_state_ticket(self._status_index)},
        )
        self.DeclareStateOutputPort("image", self._image_index)

    def counts(self, context) -> dict[str, int]:
        """Messages by outcome so far in ``context`` (this system's context): received (accepted
        as new frames), dropped, rejected, replayed (see the module docstring)."""
        values = context.get_discrete_state(self._status_index).value()[_COUNTS]
        return dict(zip(COUNT_NAMES, (int(v) for v in values), strict=True))

    def frames_received(self, context) -> int:
        """Distinct frames accepted so far in ``context`` (this system's context)."""
        return self.counts(context)["received"]

    def _poll(self, context, state):
        message = self._message.Eval(context)
        status = context.get_discrete_state(self._status_index).value().copy()
        if lcm_messages.is_empty_image(message) or (
            float(message.header.seq) == status[_SEEN_SEQ]
            and float(message.header.utime) == status[_SEEN_UTIME]
        ):
            return  # nothing yet, or the message already seen
        status[_SEEN_SEQ] = float(message.header.seq)
        status[_SEEN_UTIME] = float(message.header.utime)
        outcome, grey, stamp = self._classify(context, message, status[_STAMP])
        if outcome == "received":
            history = state.get_mutable_abstract_state(self._history_index).get_mutable_value()
            if not history.admit(grey, context.get_time()):
                outcome = "replayed"
        if outcome == "received":
            held = state.get_mutable_abstract_state(self._image_index).get_mutable_value()
            held.mutable_data[:, :, 0] = grey
            status[_STAMP] = stamp
        status[3 + COUNT_NAMES.index(outcome)] += 1.0
        state.get_mutable_discrete_state(self._status_index).SetFromVector(status)

    def _classify(self, context, message, held_stamp):
        try:
            grey = lcm_messages.unpack_grey_image(
                message, expected_size=(self._width, self._height)
            )
        except ValueError:
            return "dropped", None, None
        if grey is None or grey.shape != (self._height, self._width):
            return "dropped", None, None
        now = context.get_time()
        if self._use_header_time:
            stamp = lcm_messages.utime_to_seconds(message.header.utime)
            if not (now - self._max_age <= stamp <= now + self._tolerance and stamp > held_stamp):
                return "rejected", None, None
        else:
            stamp = now
        return "received", grey, stamp

    def _calc_image_time(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._status_index).GetAtIndex(_STAMP))
