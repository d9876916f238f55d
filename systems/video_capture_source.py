"""VideoCaptureSource: grey frames from a camera or a video file (``cv2.VideoCapture``), one per period.

Outputs ``image`` (abstract ``pydrake.systems.sensors.ImageGrey8U``) and ``image_time`` (1: the
context time at which the frame was grabbed; -inf before the first frame), the ports
``ArucoPoseSensor`` reads.  A periodic unrestricted update grabs one frame and holds it in abstract
state.  This is the hardware diagram's only camera I/O (hardware I/O lives only in dedicated systems).

* A failed read (end of the file, a camera unplugged) keeps the previous frame and its time stamp,
  so the pose sensor sees no new frame and the hardware's camera interlock times out: stale frames
  are never passed on as fresh.
* Fail safe: a frame of the wrong size or type is dropped and counted (``dropped``), never
  raised out of the Simulator; a frame within the noise floor of a frame grabbed in the last
  ``memory_s`` seconds (a stuck driver resending its buffer, a looping file: a real sensor's noise
  changes every frame; ``eddy_drake.sensing.frame_freshness``) is counted ``replayed`` and not
  passed on as new, so it counts as no detection.
* The ``cv2.VideoCapture`` handle is an external resource, deliberately outside the Context (like a
  visualiser's window); the frames and time stamps live in the Context.  An initialization event
  rewinds a video file, so each ``Simulator.Initialize`` replays it from the first frame.
* A camera device is asked for a one-frame buffer (``CAP_PROP_BUFFERSIZE``, where the backend
  supports it) so that a read returns the newest frame rather than a queued old one.  On a device
  the read blocks until the next frame; run the Simulator in real time (target_realtime_rate 1).
"""

from __future__ import annotations

import os

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageGrey8U

from eddy_drake.common.validation import as_positive_array
from eddy_drake.sensing.frame_freshness import FrameHistory

COUNT_NAMES = ("received", "failed", "dropped", "replayed")


def open_video_capture(source: int | str | os.PathLike) -> cv2.VideoCapture:
    """``cv2.VideoCapture`` of a device index or a video file; ValueError if it does not open."""
    if isinstance(source, (bool, np.bool_)):
        raise ValueError(f"source: expected a device index or a file path (got {source!r})")
    if isinstance(source, (int, np.integer)):
        capture = cv2.VideoCapture(int(source))
    else:
        path = os.fspath(source)
        if not os.path.exists(path):
            raise ValueError(f"source: no video file {path!r}")
        capture = cv2.VideoCapture(path)
    if not capture.isOpened():
        raise ValueError(f"source: cv2.VideoCapture cannot open {source!r}")
    return capture


def to_grey(frame: np.ndarray) -> np.ndarray:
    """A (height, width) uint8 frame from OpenCV's BGR, BGRA or grey frames.

    Raises:
        ValueError: for another dtype or channel count.
    """
    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim not in (2, 3):
        raise ValueError(
            f"frame: expected uint8 grey, BGR or BGRA (got {frame.dtype} {frame.shape})"
        )
    if frame.ndim == 2:
        return frame
    if frame.shape[2] == 1:
        return frame[:, :, 0]
    if frame.shape[2] not in (3, 4):
        raise ValueError(f"frame: expected 1, 3 or 4 channels (got {frame.shape[2]})")
    code = cv2.COLOR_BGRA2GRAY if frame.shape[2] == 4 else cv2.COLOR_BGR2GRAY
    return cv2.cvtColor(np.ascontiguousarray(frame), code)


class VideoCaptureSource(LeafSystem):
    """Periodic frame grabber.

    Output ports:
        image: abstract ``ImageGrey8U`` (width x height, grey levels 0-255)
        image_time (1): the grabbed frame's time on the diagram's clock, s

    Args:
        source: camera device index (int) or video file path.
        width, height: the frame size the camera model expects; a device is asked for it, and a
            frame of another size raises ValueError (the intrinsics would not apply).
        period_s: grab period (the camera's frame period).
        offset_s: time of the first grab.
        change_floor: a frame within this mean absolute difference (grey levels) of a frame of
            the last ``memory_s`` is replayed (``frame_freshness.FrameHistory``).
        memory_s: how long a grabbed frame is remembered, s.
    """

    def __init__(
        self,
        source: int | str | os.PathLike,
        width: int,
        height: int,
        *,
        period_s: float = 1.0 / 30.0,
        offset_s: float = 0.0,
        change_floor: float = 0.25,
        memory_s: float = 10.0,
    ):
        super().__init__()
        self._source = source
        self._width, self._height = int(width), int(height)
        if self._width < 1 or self._height < 1:
            raise ValueError(f"width, height: must be positive (got {width}x{height})")
        period_s = float(as_positive_array("period_s", period_s))
        self._new_history = lambda: FrameHistory(change_floor, memory_s, period_s)
        self._new_history()  # the arguments are checked here, not at the first frame
        self._is_file = not isinstance(source, (int, np.integer))
        self._capture = open_video_capture(source)
        if not self._is_file:
            self._capture.set(cv2.CAP_PROP_FRAME_WIDTH, self._width)
            self._capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self._height)
            self._capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self._image_index = self.DeclareAbstractState(
            AbstractValue.Make(ImageGrey8U(self._width, self._height))
        )
        # [capture time of the held frame (-inf: none yet), frames grabbed, failed reads, dropped
        # (wrong size or type), replayed (within the floor of a recent frame)]
        self._status_index = self.DeclareDiscreteState(BasicVector([-np.inf, 0.0, 0.0, 0.0, 0.0]))
        self._history_index = self.DeclareAbstractState(AbstractValue.Make(self._new_history()))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._rewind)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, float(offset_s), self._grab)
        self.DeclareVectorOutputPort(
            "image_time",
            1,
            self._calc_image_time,
            prerequisites_of_calc={self.discrete_state_ticket(self._status_index)},
        )
        self.DeclareStateOutputPort("image", self._image_index)

    def frames_grabbed(self, context) -> int:
        """Frames read successfully so far in ``context`` (this system's context)."""
        return int(context.get_discrete_state(self._status_index).GetAtIndex(1))

    def failed_reads(self, context) -> int:
        return int(context.get_discrete_state(self._status_index).GetAtIndex(2))

    def counts(self, context) -> dict[str, int]:
        """Frames by outcome so far: received (grabbed), failed (reads), dropped, replayed."""
        values = context.get_discrete_state(self._status_index).value()[1:]
        return dict(zip(COUNT_NAMES, (int(v) for v in values), strict=True))

    def release(self) -> None:
        """Releases the device or file (the system grabs nothing afterwards)."""
        self._capture.release()

    def _rewind(self, context, state):
        if self._is_file:
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
        state.get_mutable_discrete_state(self._status_index).SetFromVector(
            [-np.inf, 0.0, 0.0, 0.0, 0.0]
        )
        state.get_mutable_abstract_state(self._history_index).set_value(self._new_history())

    def _grab(self, context, state):
        status = state.get_mutable_discrete_state(self._status_index)
        ok, frame = self._capture.read() if self._capture.isOpened() else (False, None)
        if not ok or frame is None:
            status.SetAtIndex(2, status.GetAtIndex(2) + 1.0)
            return
        try:
            grey = to_grey(frame)
        except ValueError:
            grey = None
        if grey is None or grey.shape != (self._height, self._width):
            status.SetAtIndex(3, status.GetAtIndex(3) + 1.0)
            return
        history = state.get_mutable_abstract_state(self._history_index).get_mutable_value()
        if not history.admit(grey, context.get_time()):
            status.SetAtIndex(4, status.GetAtIndex(4) + 1.0)
            return
        image = state.get_mutable_abstract_state(self._image_index).get_mutable_value()
        image.mutable_data[:, :, 0] = grey
        status.SetAtIndex(0, context.get_time())
        status.SetAtIndex(1, status.GetAtIndex(1) + 1.0)

    def _calc_image_time(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._status_index).GetAtIndex(0))
