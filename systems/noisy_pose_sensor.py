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

from eddy_drake.common.layouts import (
    MEASUREMENT_SIZE,
    STATE_SIZE,
)

NOISE_SIZE = 7  # 3 position + 3 rotation-vector standard normals, 1 uniform for the dropout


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
        # Plain floats: this runs at every frame, where numpy's per-call cost on 3- and 4-vectors
        # was most of the sample's; the noise is exp(rotation_vector) * q
        # (tests/common/test_fast_paths.py checks it against eddy_drake.common.rotations).
        x, y, z, qw, qx, qy, qz = self._true_state.Eval(context)[0:7].tolist()
        g = self._gaussian.Eval(context).tolist()
        uniform = float(self._uniform.Eval(context)[0])
        now = context.get_time()
        dropout = self._dropout
        if self._burst is not None:
            start, duration, probability = self._burst
            if start <= now < start + duration:
                dropout = probability
        p, o = self._position_noise, self._orientation_noise
        nx, ny, nz = p * g[0], p * g[1], p * g[2]
        rx, ry, rz = o * g[3], o * g[4], o * g[5]
        if self._planar:
            nz, rx, ry = 0.0, 0.0, 0.0
        angle = math.sqrt(rx * rx + ry * ry + rz * rz)
        w1 = math.cos(0.5 * angle)
        scale = 0.5 if angle < 1e-8 else math.sin(0.5 * angle) / angle
        x1, y1, z1 = scale * rx, scale * ry, scale * rz
        discrete_state.set_value(
            [
                now,
                1.0 if uniform >= dropout else 0.0,
                x + nx,
                y + ny,
                z + nz,
                w1 * qw - x1 * qx - y1 * qy - z1 * qz,
                w1 * qx + x1 * qw + y1 * qz - z1 * qy,
                w1 * qy - x1 * qz + y1 * qw + z1 * qx,
                w1 * qz + x1 * qy - y1 * qx + z1 * qw,
            ]
        )
