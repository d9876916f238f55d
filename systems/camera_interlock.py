"""CameraInterlock: the rig's outputs go to zero when the camera stops seeing the marker.

Inputs ``measured_pose`` (9, layouts.py), ``dipole_commands`` (5 n) and ``coil_currents`` (3 n)
from the OmnimagnetDriver; outputs the same two vectors, passed through while a valid measurement is
at most ``timeout_s`` old and zero otherwise (also before the first one), and ``camera_fresh`` (1:
1.0 or 0.0).  With ``phasors=True`` (superposition, §6) a third pair, ``dipole_phasors`` (6 n), is
gated the same way.

Why on the hardware side: the shared control stack keeps commanding from its last estimate when
frames stop (the PoseTracker holds its pose after a short extrapolation, and the driver's watchdog
only checks the command's age), which in simulation never happens but on the rig means pushing the
object blind.  The interlock sits between the driver and the LCM publishers, so the rig receives
zero dipoles however the stack behaves.

A periodic discrete update (at the sensor's rate) records the newest valid measurement time; the
outputs are direct feedthrough of the driver's and depend on time.  Measurement times must be on the
diagram's clock (``LcmImageReceiver`` "arrival" stamps, ``VideoCaptureSource``).

Fail safe: a measurement stamped in the future (more than ``clock_tolerance_s`` ahead of the
context time) or with a non-finite pose is not recorded, so one bad stamp cannot hold the field on;
a command vector with any NaN or Inf entry is replaced by zeros (the whole vector: when in doubt,
no field).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common import layouts
from eddy_drake.common.validation import as_nonnegative_array, as_positive_array


class CameraInterlock(LeafSystem):
    """Zeroes the rig's outputs when the camera has not seen the marker recently.

    Input ports:
        measured_pose (9): [capture time s, valid (1.0 / 0.0), p (3) m, q (4) w x y z]
        dipole_commands (5 n): per source [m A m^2, omega_hat (3), frequency Hz]
        coil_currents (3 n): per source coil x, y, z currents, A
        dipole_phasors (6 n, only with phasors=True): per source [Re M (3), Im M (3)], A m^2
    Output ports:
        dipole_commands (5 n): the input, or zeros
        coil_currents (3 n): the input, or zeros, A
        camera_fresh (1): 1.0 while a valid detection is at most timeout_s old, else 0.0
        dipole_phasors (6 n, only with phasors=True): the input, or zeros

    Args:
    source_count: n, the number of field sources.
    timeout_s: the longest accepted age of the newest valid measurement, s.
    period_s: how often the measurement is sampled (the camera's frame period).
    phasors: also gate every source's dipole phasor (superposition).
    """

    def __init__(
        self,
        source_count: int,
        timeout_s: float,
        *,
        period_s: float = 1.0 / 30.0,
        clock_tolerance_s: float = 1e-3,
        phasors: bool = False,
    ):
        super().__init__()
        count = int(source_count)
        if count < 1:
            raise ValueError(f"source_count: must be >= 1 (got {source_count})")
        self._timeout = float(as_positive_array("timeout_s", timeout_s))
        period_s = float(as_positive_array("period_s", period_s))
        self._tolerance = float(as_nonnegative_array("clock_tolerance_s", clock_tolerance_s))
        self._measurement = self.DeclareVectorInputPort("measured_pose", layouts.MEASUREMENT_SIZE)
        self._dipoles = self.DeclareVectorInputPort(
            "dipole_commands", layouts.DIPOLE_COMMAND_WIDTH * count
        )
        self._currents = self.DeclareVectorInputPort("coil_currents", 3 * count)
        self._last_valid_index = self.DeclareDiscreteState(BasicVector([-np.inf]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._record)
        fresh_prerequisites = {
            self.discrete_state_ticket(self._last_valid_index),
            self.time_ticket(),
        }
        self.DeclareVectorOutputPort(
            "dipole_commands",
            layouts.DIPOLE_COMMAND_WIDTH * count,
            lambda context, output: self._gate(context, output, self._dipoles),
            prerequisites_of_calc=fresh_prerequisites | {self._dipoles.ticket()},
        )
        self.DeclareVectorOutputPort(
            "coil_currents",
            3 * count,
            lambda context, output: self._gate(context, output, self._currents),
            prerequisites_of_calc=fresh_prerequisites | {self._currents.ticket()},
        )
        self.DeclareVectorOutputPort(
            "camera_fresh",
            1,
            lambda context, output: output.SetAtIndex(0, float(self._fresh(context))),
            prerequisites_of_calc=fresh_prerequisites,
        )
        if phasors:
            self._phasors = self.DeclareVectorInputPort(
                "dipole_phasors", layouts.PHASOR_WIDTH * count
            )
            self.DeclareVectorOutputPort(
                "dipole_phasors",
                layouts.PHASOR_WIDTH * count,
                lambda context, output: self._gate(context, output, self._phasors),
                prerequisites_of_calc=fresh_prerequisites | {self._phasors.ticket()},
            )

    def _record(self, context, discrete_state):
        measurement = self._measurement.Eval(context)
        last = context.get_discrete_state(self._last_valid_index).GetAtIndex(0)
        time = measurement[layouts.MEASUREMENT_TIME]
        if (
            layouts.is_valid(measurement[layouts.MEASUREMENT_VALID])
            and np.all(np.isfinite(measurement))
            and last < time <= context.get_time() + self._tolerance
        ):
            discrete_state.set_value(int(self._last_valid_index), [time])

    def _fresh(self, context) -> bool:
        last = context.get_discrete_state(self._last_valid_index).GetAtIndex(0)
        age = context.get_time() - last
        return -self._tolerance <= age <= self._timeout

    def _gate(self, context, output, port):
        values = port.Eval(context)
        if self._fresh(context) and np.all(np.isfinite(values)):
            output.SetFromVector(values)
        else:
            output.SetFromVector(np.zeros(output.size()))
