"""ArucoCamera: renders the fiducial marker on a body at its true pose (the simulated tank camera).

Input ``body_poses`` (abstract: the list of RigidTransform, indexed by BodyIndex, from
``MultibodyPlant.get_body_poses_output_port()``); outputs ``image`` (abstract
``pydrake.systems.sensors.ImageGrey8U``) and ``image_time`` (1: the capture time, s).  A periodic
unrestricted update at the frame rate renders a frame with ``eddy_drake.sensing.vision.MarkerRenderer`` and
holds it in abstract state, so the image is sample-and-hold like a real camera's; an initialization
event captures the first frame.

The image noise of frame k (k = round(t * rate)) is drawn with ``numpy.random.default_rng((seed,
k))``: a frame is a deterministic function of the Context's time and the body pose, and no random
state lives outside the Context.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.sensors import ImageGrey8U

from eddy_drake.common.validation import as_positive_array
from eddy_drake.sensing.vision import ArucoMarker, MarkerRenderer, PinholeCamera, top_down_camera


class ArucoCamera(LeafSystem):
    """A grey camera that sees one ArUco marker fixed to one body of a MultibodyPlant.

    Input ports:
        body_poses: abstract list of RigidTransform (the plant's, by BodyIndex), m
    Output ports:
        image: abstract ``ImageGrey8U`` (width x height, grey levels 0-255)
        image_time (1): the frame's capture time, s

    Args:
        body_index: BodyIndex (or int) of the body carrying the marker.
        camera: the camera model; default ``top_down_camera(0.5)``.
        marker: the marker; default ``ArucoMarker()`` (4x4, id 0, 5 cm, at the body origin).
        frame_rate_hz: frames per second.
        noise_std: additive Gaussian image noise, grey levels.
        blur_sigma: optical blur, px.
        background_level: grey level of the scene around the marker.
        seed: seed of the image noise.
    """

    def __init__(
        self,
        body_index,
        camera: PinholeCamera | None = None,
        marker: ArucoMarker | None = None,
        *,
        frame_rate_hz: float = 30.0,
        noise_std: float = 2.0,
        blur_sigma: float = 0.7,
        background_level: float = 90.0,
        seed: int = 0,
    ):
        super().__init__()
        self._body_index = int(body_index)
        self._camera = camera if camera is not None else top_down_camera(0.5)
        self._marker = marker if marker is not None else ArucoMarker()
        self._frame_rate = float(as_positive_array("frame_rate_hz", frame_rate_hz))
        self._seed = int(seed)
        if self._seed < 0:
            raise ValueError(f"seed: must be >= 0 (got {seed})")
        self._renderer = MarkerRenderer(
            self._camera,
            self._marker,
            background_level=background_level,
            noise_std=noise_std,
            blur_sigma=blur_sigma,
            seed=self._seed,
        )
        self._body_poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        blank = ImageGrey8U(self._camera.width, self._camera.height)
        blank.mutable_data[:, :, 0] = self._renderer.blank()
        self._image_index = self.DeclareAbstractState(AbstractValue.Make(blank))
        self._time_index = self.DeclareDiscreteState(BasicVector(np.zeros(1)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._capture)
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / self._frame_rate, 0.0, self._capture)
        self.DeclareStateOutputPort("image", self._image_index)
        self.DeclareStateOutputPort("image_time", self._time_index)

    @property
    def camera(self) -> PinholeCamera:
        return self._camera

    @property
    def marker(self) -> ArucoMarker:
        return self._marker

    def _capture(self, context, state):
        time = context.get_time()
        poses = self._body_poses.Eval(context)
        world_X_body = poses[self._body_index]
        pose7 = np.concatenate(
            [world_X_body.translation(), world_X_body.rotation().ToQuaternion().wxyz()]
        )
        # Non-negative entropy for SeedSequence, also for a simulation that starts before t = 0.
        frame_index = int(round(time * self._frame_rate)) % (1 << 63)
        frame = self._renderer.render(pose7, np.random.default_rng((self._seed, frame_index)))
        image = state.get_mutable_abstract_state(self._image_index).get_mutable_value()
        image.mutable_data[:, :, 0] = frame
        state.get_mutable_discrete_state(self._time_index).SetAtIndex(0, time)
