"""LcmImageReceiver: camera frames from ``lcmt_image`` messages, as the pose sensor's image ports.

Input ``lcmt_image`` (abstract ``drake.lcmt_image``, from an LcmSubscriberSystem on the camera
channel); outputs ``image`` (abstract ``ImageGrey8U``) and ``image_time`` (1, s; -inf before the
first frame), the ports ``ArucoPoseSensor`` reads, like the simulated ``ArucoCamera``'s.

A periodic unrestricted update polls the subscriber's newest message; a message it has not seen
(a new ``header.seq`` or ``header.utime``) is decoded (``eddy_drake.lcm_messages``: raw, zlib, PNG
or JPEG; colour converted to grey) and held in abstract state.  No new message: the frame and its
time stay, so the sensor does not process it again and the camera interlock can time out.

Time stamps (``time_stamp``):
* ``"arrival"`` (default): the context time of the poll that first saw the frame.  Right for a
  camera in another process or on another machine, whose clock is not the diagram's; late by at
  most one poll period plus the transport.
* ``"header"``: the sender's capture time, ``header.utime``.  Exact when the sender runs on the
  diagram's clock (the rig emulator in the same Simulator).
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_image
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageGrey8U

from eddy_drake import lcm_messages
from eddy_drake.validation import as_positive_array

TIME_STAMPS = ("arrival", "header")


class LcmImageReceiver(LeafSystem):
    """Polls an image subscriber at the frame rate.

    Args:
        width, height: the frame size the camera model expects (another size raises ValueError).
        period_s: poll period (the camera's frame period, or shorter).
        offset_s: time of the first poll.
        time_stamp: "arrival" or "header" (see the module docstring).
    """

    def __init__(
        self,
        width: int,
        height: int,
        *,
        period_s: float = 1.0 / 30.0,
        offset_s: float = 0.0,
        time_stamp: str = "arrival",
    ):
        super().__init__()
        if time_stamp not in TIME_STAMPS:
            raise ValueError(f"time_stamp: must be one of {list(TIME_STAMPS)} (got {time_stamp!r})")
        self._width, self._height = int(width), int(height)
        if self._width < 1 or self._height < 1:
            raise ValueError(f"width, height: must be positive (got {width}x{height})")
        self._use_header_time = time_stamp == "header"
        period_s = float(as_positive_array("period_s", period_s))
        self._message = self.DeclareAbstractInputPort(
            "lcmt_image", AbstractValue.Make(lcmt_image())
        )
        self._image_index = self.DeclareAbstractState(
            AbstractValue.Make(ImageGrey8U(self._width, self._height))
        )
        # [time stamp of the held frame (-inf: none), its header seq, its header utime, frames]
        self._status_index = self.DeclareDiscreteState(BasicVector([-np.inf, -1.0, -1.0, 0.0]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, float(offset_s), self._poll)
        self.DeclareVectorOutputPort(
            "image_time",
            1,
            self._calc_image_time,
            prerequisites_of_calc={self.discrete_state_ticket(self._status_index)},
        )
        self.DeclareStateOutputPort("image", self._image_index)

    def frames_received(self, context) -> int:
        """Distinct frames decoded so far in ``context`` (this system's context)."""
        return int(context.get_discrete_state(self._status_index).GetAtIndex(3))

    def _poll(self, context, state):
        message = self._message.Eval(context)
        status = context.get_discrete_state(self._status_index).value()
        if message.width <= 0 or (
            float(message.header.seq) == status[1] and float(message.header.utime) == status[2]
        ):
            return  # nothing yet, or the frame already held
        grey = lcm_messages.unpack_grey_image(message)
        if grey.shape != (self._height, self._width):
            raise ValueError(
                f"lcmt_image: {grey.shape[1]}x{grey.shape[0]} frame for a "
                f"{self._width}x{self._height} camera model"
            )
        image = state.get_mutable_abstract_state(self._image_index).get_mutable_value()
        image.mutable_data[:, :, 0] = grey
        stamp = (
            lcm_messages.utime_to_seconds(message.header.utime)
            if self._use_header_time
            else context.get_time()
        )
        state.get_mutable_discrete_state(self._status_index).SetFromVector(
            [stamp, float(message.header.seq), float(message.header.utime), status[3] + 1.0]
        )

    def _calc_image_time(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._status_index).GetAtIndex(0))
