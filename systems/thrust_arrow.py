"""ThrustArrow: the servicer's delivered thrust as an arrow in Meshcat (a visualiser).

The force the thrusters put on the servicer (``Thrusters``' ``applied_wrench``, body frame), drawn
from its centre of mass along the force in the world frame, its length growing with the logarithm
of |f| between the smallest force the thrusters fire (``min_force``: the minimum impulse bit over
their period) and the largest they deliver (``thrust_arrow_length``): station keeping fires
microthrust, decades below the limit, which a linear scale would draw all at the shortest length;
hidden while they do not fire.  Updates are recorded
as ``MeshcatOverlay``'s (``time_in_recording``), so a static HTML page replays them.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, Rgba
from pydrake.systems.framework import EventStatus, LeafSystem

from eddy_drake.common import layouts, rotations
from eddy_drake.common.layouts import STATE_SIZE
from eddy_drake.systems.meshcat_overlay import add_arrow, set_arrow

THRUST_BASE_M = 0.05  # the shortest arrow still shows outside the servicer's box
THRUST_SPAN_M = 0.25  # added at the largest deliverable force
_THRUST_COLOR = Rgba(0.10, 0.55, 0.95, 1.0)


def thrust_arrow_length(magnitude: float, min_force: float, max_force: float) -> float:
    """The arrow's length, m: THRUST_BASE_M at ``min_force`` and below, THRUST_BASE_M +
    THRUST_SPAN_M at ``max_force`` and above, logarithmic between.

    >>> thrust_arrow_length(1e-4, 1e-6, 1e-2)  # half the decades
    0.175
    """
    if not magnitude > min_force:
        return THRUST_BASE_M
    share = np.log(magnitude / min_force) / np.log(max_force / min_force)
    return float(THRUST_BASE_M + THRUST_SPAN_M * min(share, 1.0))


class ThrustArrow(LeafSystem):
    """Draws the servicer's thrust.

    Input ports:
        thruster_wrench (6): the delivered [f (3) N, tau (3) N m], servicer body frame.
        servicer_state (13): the servicer's [p, q, v, omega], world frame.

    No output ports; a periodic publish every ``period_s``.  Its only Python state is the
    Meshcat handle.

    Args:
        meshcat: the Meshcat to draw in.
        center_of_mass: (3,) the servicer's centre of mass in its frame, m (the arrow's origin).
        max_force: the force of a full-length arrow, N (> 0).
        min_force: the force of the shortest arrow, N (0 < min_force < max_force; default
            max_force / 1000).
        period_s: the publish period, s.
        path: the arrow's Meshcat path.
    """

    def __init__(
        self,
        meshcat: Meshcat,
        center_of_mass,
        max_force: float,
        *,
        min_force: float | None = None,
        period_s: float = 0.1,
        path: str = "/overlay/thrust",
    ):
        super().__init__()
        if not max_force > 0.0:
            raise ValueError(f"max_force: must be > 0 (got {max_force!r})")
        min_force = 1e-3 * max_force if min_force is None else float(min_force)
        if not 0.0 < min_force < max_force:
            raise ValueError(f"min_force: must be in (0, max_force) (got {min_force!r})")
        self._min_force = min_force
        self._meshcat = meshcat
        self._center = np.asarray(center_of_mass, dtype=float).reshape(3)
        self._max_force = float(max_force)
        self._path = path
        self._wrench = self.DeclareVectorInputPort("thruster_wrench", 6)
        self._state = self.DeclareVectorInputPort("servicer_state", STATE_SIZE)
        self.DeclarePeriodicPublishEvent(float(period_s), 0.0, self._publish)
        self.DeclareInitializationPublishEvent(self._initialize)

    def _initialize(self, context):
        add_arrow(self._meshcat, self._path, _THRUST_COLOR, radius=0.006, head=0.03)
        return self._publish(context)

    def _publish(self, context):
        time = context.get_time()
        force = self._wrench.Eval(context)[0:3]
        state = self._state.Eval(context)
        magnitude = float(np.linalg.norm(force))
        visible = bool(magnitude > 0.0 and np.all(np.isfinite(state)))
        self._meshcat.SetProperty(self._path, "visible", visible, time_in_recording=time)
        if visible:
            rotation = rotations.quaternion_to_matrix(state[layouts.QUATERNION])
            origin = state[layouts.POSITION] + rotation @ self._center
            length = thrust_arrow_length(magnitude, self._min_force, self._max_force)
            set_arrow(self._meshcat, self._path, origin, rotation @ force, length, time)
        return EventStatus.Succeeded()
