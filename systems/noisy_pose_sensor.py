"""NoisyPoseSensor: a stand-in for the camera that measures the true pose with noise and dropouts.

Inputs ``true_state`` (13) and ``noise`` (7 standard-normal + 1 uniform, from Drake RandomSources so
that the randomness lives in the Context and is seeded by ``SetRandomContext``); output
``measured_pose`` (9, layouts.py), sampled and held at the sensor rate like a camera.  Planar mode
perturbs x, y and yaw only.  An optional dropout burst (a fault: the camera blinded for a while) uses
another dropout probability over a time window.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.layouts import (
    MEASUREMENT_POSITION,
    MEASUREMENT_QUATERNION,
    MEASUREMENT_SIZE,
    POSITION,
    QUATERNION,
    STATE_SIZE,
    PoseMeasurementView,
)

NOISE_SIZE = 7  # 3 position + 3 rotation-vector standard normals, 1 uniform for the dropout


def _perturbed(quaternion, rotation_vector) -> np.ndarray:
    """exp(rotation_vector) * quaternion, written out: this runs at every sample (scalar math is
    cheaper than the vectorised rotations module on one quaternion)."""
    angle = math.sqrt(float(rotation_vector @ rotation_vector))
    w1 = math.cos(0.5 * angle)
    scale = 0.5 if angle < 1e-8 else math.sin(0.5 * angle) / angle
    x1, y1, z1 = scale * rotation_vector
    w2, x2, y2, z2 = quaternion
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


class NoisyPoseSensor(LeafSystem):
    """NoisyPoseSensor.

    Input ports:
        true_state (13): [p (3) m, q (4) w x y z, v (3) m/s, omega (3) rad/s], world frame
        gaussian_noise (6): standard normal samples (position, rotation vector)
        uniform_noise (1): a U[0, 1) sample (the dropout draw)
    Output ports:
        measured_pose (9): [capture time s, valid (1.0 / 0.0), p (3) m, q (4) w x y z]
    """

    def __init__(
        self,
        period_s: float,
        position_noise_m: float,
        orientation_noise_rad: float,
        dropout_probability: float,
        planar: bool,
        dropout_burst: tuple[float, float, float] | None = None,
    ):
        """Args: ``dropout_burst`` = (start_s, duration_s, probability): samples with time in
        [start, start + duration) are dropped with that probability instead (None: no burst)."""
        super().__init__()
        self._position_noise = float(position_noise_m)
        self._orientation_noise = float(orientation_noise_rad)
        self._dropout = float(dropout_probability)
        self._burst = None if dropout_burst is None else tuple(map(float, dropout_burst))
        self._planar = planar
        self._true_state = self.DeclareVectorInputPort("true_state", STATE_SIZE)
        self._gaussian = self.DeclareVectorInputPort("gaussian_noise", 6)
        self._uniform = self.DeclareVectorInputPort("uniform_noise", 1)
        state_index = self.DeclareDiscreteState(BasicVector(np.zeros(MEASUREMENT_SIZE)))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._sample)
        self.DeclareStateOutputPort("measured_pose", state_index)

    def _sample(self, context, discrete_state):
        truth = self._true_state.Eval(context)
        gaussian = self._gaussian.Eval(context)
        uniform = self._uniform.Eval(context)[0]
        measurement = np.zeros(MEASUREMENT_SIZE)
        view = PoseMeasurementView(measurement)
        view.time = context.get_time()
        dropout = self._dropout
        if self._burst is not None:
            start, duration, probability = self._burst
            if start <= view.time < start + duration:
                dropout = probability
        view.valid = 1.0 if uniform >= dropout else 0.0
        position_noise = self._position_noise * gaussian[0:3]
        rotation_noise = self._orientation_noise * gaussian[3:6]
        if self._planar:
            position_noise[2] = 0.0
            rotation_noise[0:2] = 0.0
        measurement[MEASUREMENT_POSITION] = truth[POSITION] + position_noise
        measurement[MEASUREMENT_QUATERNION] = _perturbed(truth[QUATERNION], rotation_noise)
        discrete_state.set_value(measurement)
