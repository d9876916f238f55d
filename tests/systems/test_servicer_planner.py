"""Sources that move: the online placement's bounds, its direction, and its fail-safe holds.

Independent numbers: the step box and the standoff shell by hand, the direction a debris
leaving the cage needs (the cage moves toward it), the objective recomputed for the planned and
the held pose, and the station keeping's pure damping on a lost target
(f = -m K_d v by hand).
"""

import numpy as np

from eddy_drake.common import rotations
from eddy_drake.control import online_placement
from eddy_drake.control.station_keeping import StationKeepingGains
from eddy_drake.control.trajectories import regulation_task
from eddy_drake.physics.sources import equidistant_layout
from eddy_drake.systems.servicer_planner import ServicerPlanner
from eddy_drake.systems.station_keeping import StationKeeping

MOUNTS = equidistant_layout(6, 0.1).positions
TASK = online_placement.AuthorityTask(MOUNTS, 0.025, 2.5e7, max_dipole=40.0, model="experiment")
BOUNDS = online_placement.PoseBounds(
    step_m=0.01, step_rad=0.05, min_standoff_m=0.0, max_standoff_m=0.05
)
DIAGONAL = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)  # between two sources: the path clears them


def _within_bounds(pose, current, debris):
    assert np.all(np.abs(pose[:3] - current[:3]) <= BOUNDS.step_m + 1e-12)
    assert np.all(np.abs(pose[3:] - current[3:]) <= BOUNDS.step_rad + 1e-12)
    centre = online_placement.source_positions(pose[:3], pose[3:], MOUNTS.mean(axis=0)[None])[0]
    assert np.linalg.norm(centre - debris) <= BOUNDS.max_standoff_m + 1e-12


def test_the_planned_pose_is_within_its_step_and_standoff_and_follows_the_debris():
    current = np.zeros(6)
    debris = 0.06 * DIAGONAL  # near the cage's face x + y = 0.1, the tow leaving through it
    upcoming = debris + np.outer([0.02, 0.04, 0.06], DIAGONAL)
    pose, value = online_placement.plan_pose(TASK, current, debris, upcoming, BOUNDS)
    _within_bounds(pose, current, debris)
    path = np.vstack([debris, upcoming])
    references = online_placement.nominal_references(TASK)
    here = online_placement.pose_score(TASK, current, path, references)
    assert value > here
    # The debris leaves the cage along the diagonal: the cage follows it.
    assert pose[:3] @ DIAGONAL > 0.0


def test_a_pose_that_puts_a_source_on_the_path_scores_minus_infinity():
    references = online_placement.nominal_references(TASK)
    path = np.array([[0.1, 0.0, 0.0]])  # the +x source's centre
    assert online_placement.pose_score(TASK, np.zeros(6), path, references) == -np.inf


TOW = regulation_task(np.r_[-0.2 * DIAGONAL, 1.0, 0, 0, 0], duration=300.0)


def _planner():
    trajectory = TOW
    start = np.r_[-0.2 * DIAGONAL, 1.0, 0.0, 0.0, 0.0]
    return ServicerPlanner(
        trajectory,
        TASK,
        BOUNDS,
        period_s=5.0,
        horizon_s=20.0,
        horizon_points=2,
        initial_pose=start,
    ), start


def _advance(planner, context, debris, tau):
    planner.GetInputPort("debris_state").FixValue(context, debris)
    planner.GetInputPort("reference_time").FixValue(context, [tau, 1.0])
    context.SetDiscreteState(planner.EvalUniquePeriodicDiscreteUpdate(context))
    return planner.GetOutputPort("servicer_target").Eval(context)


def test_the_planner_steps_within_its_bounds_and_holds_on_a_nan_estimate():
    planner, start = _planner()
    context = planner.CreateDefaultContext()
    debris = np.r_[-0.17 * DIAGONAL, 1.0, np.zeros(9)]  # the tow ahead of the cage
    target = _advance(planner, context, debris, 100.0)
    np.testing.assert_allclose(np.linalg.norm(target[3:7]), 1.0, atol=1e-12)
    moved = target[0:3] - start[0:3]
    assert np.all(np.abs(moved) <= BOUNDS.step_m + 1e-12)
    turn = rotations.rotation_vector_from_quaternion(target[3:7])
    assert np.all(np.abs(turn) <= BOUNDS.step_rad + 1e-12)
    # Never worse than staying: J recomputed for both poses over the same path.
    upcoming = TOW.evaluate_many([110.0, 120.0])[:, 0:3]
    path = np.vstack([debris[0:3], upcoming])
    references = online_placement.nominal_references(TASK)
    stay = online_placement.pose_score(TASK, np.r_[start[0:3], 0, 0, 0], path, references)
    planned = online_placement.pose_score(TASK, np.r_[target[0:3], turn], path, references)
    assert planned >= stay and (planned > stay or not np.any(moved) and not np.any(turn))
    np.testing.assert_allclose(target[7:10], moved / 5.0, atol=1e-15)  # the step over the period
    score = planner.GetOutputPort("planner_score").Eval(context)[0]
    np.testing.assert_allclose(score, planned, rtol=1e-12)
    lost = debris.copy()
    lost[0] = np.nan
    held = _advance(planner, context, lost, 105.0)
    np.testing.assert_array_equal(held[0:7], target[0:7])
    np.testing.assert_array_equal(held[7:10], np.zeros(3))
    # No plan on the NaN estimate: the logged score is NaN, not the last plan's J.
    assert np.isnan(planner.GetOutputPort("planner_score").Eval(context)[0])


def test_planned_station_keeping_brakes_still_on_a_nan_target():
    gains = StationKeepingGains(0.01, 0.2, 0.04, 0.4)
    keeping = StationKeeping(
        "planned", gains, mass=5.0, inertia_body=np.eye(3), period_s=0.5, standoff=np.zeros(3)
    )
    context = keeping.CreateDefaultContext()
    servicer = np.r_[0.3, -0.1, 0.2, 1.0, 0, 0, 0, 0.002, 0.0, -0.001, 0, 0, 0]
    keeping.GetInputPort("servicer_state").FixValue(context, servicer)
    keeping.GetInputPort("debris_state").FixValue(context, np.full(13, np.nan))
    keeping.GetInputPort("servicer_target").FixValue(context, np.full(10, np.nan))
    context.SetDiscreteState(keeping.EvalUniquePeriodicDiscreteUpdate(context))
    command = keeping.GetOutputPort("thruster_command").Eval(context)
    # Hold still where it is: f = m K_d (0 - v) = 5 * 0.2 * (-0.002, 0, 0.001); no torque at rest.
    np.testing.assert_allclose(command, [-2e-3, 0, 1e-3, 0, 0, 0], atol=1e-15)
    # A finite target: f = m (K_p (p* - p) + K_d (v* - v)), p* = 0, v* = (0.001, 0, 0).
    keeping.GetInputPort("servicer_target").FixValue(
        context, np.r_[0, 0, 0, 1.0, 0, 0, 0, 1e-3, 0, 0]
    )
    context.SetDiscreteState(keeping.EvalUniquePeriodicDiscreteUpdate(context))
    command = keeping.GetOutputPort("thruster_command").Eval(context)
    expected = 5.0 * (0.01 * -servicer[0:3] + 0.2 * (np.array([1e-3, 0, 0]) - servicer[7:10]))
    np.testing.assert_allclose(command[0:3], expected, atol=1e-15)
