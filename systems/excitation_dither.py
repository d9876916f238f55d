"""ExcitationDither: persistent excitation on the reference while the information is poor (§6).

Inputs ``desired_state`` (19, the reference) and ``information`` (6, the AdaptiveEstimator's:
entry 0 is the smallest eigenvalue of the relative information of its mini-batch); outputs
``desired_state`` (19: the reference plus the dither, ``eddy_drake.control.trajectories.with_dither``) and
``excitation_active`` (1).  Once per period a discrete update applies
``trajectories.excitation_switch`` (on below the threshold, off at the end of the turn during which
the information recovered above recover_factor x threshold; NaN, no information yet or no
estimator, counts as poor), held as [active, start, stop].
"""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, LeafSystem

from eddy_drake.common.layouts import DESIRED_STATE_SIZE, FLAG_THRESHOLD
from eddy_drake.control import trajectories

INFORMATION_INPUT_SIZE = 6  # eddy_drake.systems.adaptive_estimator.INFORMATION_SIZE


class ExcitationDither(LeafSystem):
    """ExcitationDither.

    Input ports:
        desired_state (19): the reference (layouts.py)
        information (6): the estimator's excitation summary (entry 0: smallest eigenvalue)
    Output ports:
        desired_state (19): the reference plus the dither while active
        excitation_active (1): 1 while the dither runs, else 0
    """

    def __init__(
        self,
        *,
        period_s: float,
        threshold: float,
        recover_factor: float,
        amplitude_m: float,
        angle_rad: float,
        dither_period_s: float,
        planar: bool,
    ):
        """Args:
        period_s: how often the information is checked (the controller's period).
        threshold, recover_factor: the switch (``trajectories.excitation_switch``).
        amplitude_m, angle_rad, dither_period_s: the dither (``trajectories.with_dither``).
        planar: the 3-DOF tank (no z dither).
        """
        super().__init__()
        for name, value in (
            ("period_s", period_s),
            ("dither_period_s", dither_period_s),
            ("recover_factor", recover_factor),
        ):
            if not value > 0.0:
                raise ValueError(f"{name}: must be > 0 (got {value!r})")
        self._switch = dict(
            threshold=float(threshold),
            recover_factor=float(recover_factor),
            period_s=float(dither_period_s),
        )
        self._dither = dict(
            amplitude_m=float(amplitude_m),
            angle_rad=float(angle_rad),
            period_s=float(dither_period_s),
            planar=bool(planar),
        )
        self._desired = self.DeclareVectorInputPort("desired_state", DESIRED_STATE_SIZE)
        self._information = self.DeclareVectorInputPort("information", INFORMATION_INPUT_SIZE)
        self._state = self.DeclareDiscreteState(BasicVector([0.0, 0.0, float("inf")]))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period_s), 0.0, self._update)
        self.DeclareVectorOutputPort(
            "desired_state",
            DESIRED_STATE_SIZE,
            self._calc_desired_state,
            prerequisites_of_calc={
                self.time_ticket(),
                self.xd_ticket(),
                self.all_input_ports_ticket(),
            },
        )
        self.DeclareVectorOutputPort(
            "excitation_active",
            1,
            lambda context, output: output.SetFromVector(
                [float(self._running(context) is not None)]
            ),
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket()},
        )

    def _running(self, context) -> float | None:
        """Seconds into the dither if it runs at this time, else None."""
        active, start, stop = context.get_discrete_state(self._state).get_value()
        time = context.get_time()
        if active < FLAG_THRESHOLD or time >= stop:
            return None
        return time - start

    def _update(self, context, discrete_state):
        smallest = float(self._information.Eval(context)[0])
        state = context.get_discrete_state(self._state).get_value()
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            trajectories.excitation_switch(state, context.get_time(), smallest, **self._switch)
        )

    def _calc_desired_state(self, context, output):
        desired = self._desired.Eval(context)
        elapsed = self._running(context)
        if elapsed is None:
            output.SetFromVector(desired)
        else:
            output.SetFromVector(trajectories.with_dither(desired, elapsed, **self._dither))
