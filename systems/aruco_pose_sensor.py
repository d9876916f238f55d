"""ArucoPoseSensor: detects the marker in camera frames and measures the body's world pose.

Inputs ``image`` (abstract ``ImageGrey8U``) and ``image_time`` (1, the capture time); output
``measured_pose`` (9, ``pose_measurement`` in layouts.py: [time, valid, x, y, z, qw, qx, qy, qz]),
held in discrete state and updated by a periodic event (the frame-processing loop of the rig).  A
frame is processed once: an event that finds the same ``image_time`` as the last processed frame
keeps the previous measurement.  A missed detection gives valid = 0 (with the frame's time and the
identity pose, which mean nothing).

The pipeline is ``eddy_drake.sensing.vision.MarkerPoseEstimator``: ArucoDetector with sub-pixel corners,
edge-line refinement, solvePnP (IPPE_SQUARE), camera-to-world transform, marker-to-body offset.

With the ArucoCamera and the sensor periodic at the same rate and offset, the sensor processes the
frame captured at the same tick (Drake applies unrestricted updates, the camera's, before discrete
ones); a PoseTracker ticking with them sees that measurement one tick later (simultaneous discrete
updates read the state from before the tick).  Either way the measurement carries the capture time.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageGrey8U

from eddy_drake.common import layouts
from eddy_drake.common.validation import as_positive_array
from eddy_drake.sensing.vision import (
    ArucoMarker,
    MarkerPoseEstimator,
    PinholeCamera,
    top_down_camera,
)


def _invalid_measurement(time: float) -> np.ndarray:
    measurement = np.zeros(layouts.MEASUREMENT_SIZE)
    measurement[layouts.MEASUREMENT_TIME] = time
    measurement[layouts.MEASUREMENT_QUATERNION] = layouts.IDENTITY_QUATERNION
    return measurement


class ArucoPoseSensor(LeafSystem):
    """Marker detection and PnP as a periodic sensor.

    Input ports:
        image: abstract ``ImageGrey8U`` (width x height, grey levels 0-255)
        image_time (1): the frame's capture time, s
    Output ports:
        measured_pose (9): [capture time s, valid (1.0 / 0.0), p (3) m, q (4) w x y z]

    Args:
        camera: the camera model (must match the images' size); default ``top_down_camera(0.5)``.
        marker: the marker and its offset on the body; default ``ArucoMarker()``.
        period_s: processing period (the camera's frame period, or longer).
        offset_s: time of the first processing event.
        edge_refinement: see ``MarkerPoseEstimator``.
    """

    def __init__(
        self,
        camera: PinholeCamera | None = None,
        marker: ArucoMarker | None = None,
        *,
        period_s: float = 1.0 / 30.0,
        offset_s: float = 0.0,
        edge_refinement: bool = True,
    ):
        super().__init__()
        self._camera = camera if camera is not None else top_down_camera(0.5)
        self._marker = marker if marker is not None else ArucoMarker()
        period_s = float(as_positive_array("period_s", period_s))
        self._estimator = MarkerPoseEstimator(
            self._camera, self._marker, edge_refinement=edge_refinement
        )
        self._image = self.DeclareAbstractInputPort(
            "image", AbstractValue.Make(ImageGrey8U(self._camera.width, self._camera.height))
        )
        self._image_time = self.DeclareVectorInputPort("image_time", 1)
        self._measurement_index = self.DeclareDiscreteState(BasicVector(_invalid_measurement(0.0)))
        # Capture time of the last processed frame (-inf: none yet).
        self._processed_index = self.DeclareDiscreteState(BasicVector(np.array([-np.inf])))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, float(offset_s), self._process)
        self.DeclareStateOutputPort("measured_pose", self._measurement_index)

    @property
    def estimator(self) -> MarkerPoseEstimator:
        return self._estimator

    def _process(self, context, discrete_state):
        image_time = float(self._image_time.Eval(context)[0])
        last = context.get_discrete_state(self._processed_index).GetAtIndex(0)
        if image_time == last:
            return  # same frame as last time: keep the measurement
        image = self._image.Eval(context)
        if image.width() != self._camera.width or image.height() != self._camera.height:
            raise ValueError(
                f"image: {image.width()}x{image.height()} frame for a "
                f"{self._camera.width}x{self._camera.height} camera model"
            )
        pose = self._estimator.estimate(image.data[:, :, 0])
        if pose is None:
            measurement = _invalid_measurement(image_time)
        else:
            measurement = np.empty(layouts.MEASUREMENT_SIZE)
            measurement[layouts.MEASUREMENT_TIME] = image_time
            measurement[layouts.MEASUREMENT_VALID] = 1.0
            measurement[layouts.MEASUREMENT_POSE] = pose
        discrete_state.set_value(int(self._measurement_index), measurement)
        discrete_state.set_value(int(self._processed_index), np.array([image_time]))
