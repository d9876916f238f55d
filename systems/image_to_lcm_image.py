"""ImageToLcmImage: a grey camera frame as an ``lcmt_image`` message, for an LcmPublisherSystem.

Inputs ``image`` (abstract ``ImageGrey8U``) and ``image_time`` (1: the capture time, s), the
``ArucoCamera``'s outputs; output ``lcmt_image`` (abstract ``drake.lcmt_image``) with the capture
time as ``header.utime`` and the frame number (capture time / frame period) as ``header.seq``.
Stateless, direct feedthrough; the packing is ``eddy_drake.rig.lcm_messages.pack_grey_image``.  The rig
emulator publishes its rendered frames with it; a real rig's camera process would do the same.
"""

from __future__ import annotations

import numpy as np
from drake import lcmt_image
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageGrey8U

from eddy_drake.common.validation import as_positive_array
from eddy_drake.rig import lcm_messages

_INT32_RANGE = 1 << 31


class ImageToLcmImage(LeafSystem):
    """A grey frame as an ``lcmt_image`` message.

    Input ports:
        image: abstract ``ImageGrey8U`` (width x height, grey levels 0-255)
        image_time (1): the frame's capture time, s
    Output ports:
        lcmt_image: abstract ``drake.lcmt_image`` (header utime in microseconds)

    Args:
    width, height: the frame size.
    frame_period_s: the camera's frame period (numbers the frames in ``header.seq``).
    compression: "none", "zlib", "png" or "jpeg" (``lcm_messages.pack_grey_image``).
    frame_name: ``header.frame_name``.
    """

    def __init__(
        self,
        width: int,
        height: int,
        *,
        frame_period_s: float = 1.0 / 30.0,
        compression: str = "none",
        frame_name: str = "tank_camera",
    ):
        super().__init__()
        if compression not in lcm_messages.IMAGE_COMPRESSIONS:
            raise ValueError(
                f"compression: must be one of {sorted(lcm_messages.IMAGE_COMPRESSIONS)} "
                f"(got {compression!r})"
            )
        self._period = float(as_positive_array("frame_period_s", frame_period_s))
        self._compression = compression
        self._frame_name = frame_name
        self._image = self.DeclareAbstractInputPort(
            "image", AbstractValue.Make(ImageGrey8U(int(width), int(height)))
        )
        self._image_time = self.DeclareVectorInputPort("image_time", 1)
        self.DeclareAbstractOutputPort(
            "lcmt_image",
            lambda: AbstractValue.Make(lcmt_image()),
            self._calc_message,
            prerequisites_of_calc={self._image.ticket(), self._image_time.ticket()},
        )

    def _calc_message(self, context, output):
        time_s = float(self._image_time.Eval(context)[0])
        if not np.isfinite(time_s):
            output.set_value(lcmt_image())  # no frame yet: an empty message
            return
        image = self._image.Eval(context)
        message = lcm_messages.pack_grey_image(
            image.data[:, :, 0],
            time_s=time_s,
            sequence=int(round(time_s / self._period)) % _INT32_RANGE,
            frame_name=self._frame_name,
            compression=self._compression,
        )
        output.set_value(message)
