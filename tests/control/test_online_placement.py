"""The online placement's score on one placement problem per plan equals the placement tool's
score of a problem built for each candidate (its default layout the candidate's own positions),
and the plan on it is the plan on that score, the current pose scored once."""

import math

import numpy as np

from eddy_drake.control import online_placement, placement
from eddy_drake.physics.sources import equidistant_layout

MOUNTS = equidistant_layout(6, 0.1).positions
TASK = online_placement.AuthorityTask(MOUNTS, 0.025, 2.5e7, max_dipole=40.0, model="experiment")
BOUNDS = online_placement.PoseBounds(
    step_m=0.01, step_rad=0.05, min_standoff_m=0.0, max_standoff_m=0.05
)
DIAGONAL = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)


def _score_per_candidate(pose, path, references):
    """The score with a placement problem built for the candidate (the formula before)."""
    positions = online_placement.source_positions(pose[:3], pose[3:], MOUNTS)
    gaps = np.linalg.norm(path[:, None, :] - positions[None, :, :], axis=-1)
    if gaps.min() <= online_placement.CLEARANCE_RADII * TASK.radius:
        return -math.inf
    problem = online_placement.problem(TASK, path, positions)
    return placement.score(problem, positions, references)


def test_one_problem_per_plan_scores_as_one_per_candidate():
    references = online_placement.nominal_references(TASK)
    debris = 0.06 * DIAGONAL
    path = np.vstack([debris, debris + np.outer([0.02, 0.04], DIAGONAL)])
    rng = np.random.default_rng(5)
    poses = np.c_[0.01 * rng.standard_normal((6, 3)), 0.05 * rng.standard_normal((6, 3))]
    for pose in [np.zeros(6), *poses]:
        expected = _score_per_candidate(pose, path, references)
        assert online_placement.pose_score(TASK, pose, path, references) == expected
    # A pose with a source on the path: refused.
    assert online_placement.pose_score(TASK, np.zeros(6), MOUNTS[:1], references) == -math.inf


def test_the_plan_is_the_plan_on_the_per_candidate_score(monkeypatch):
    references = online_placement.nominal_references(TASK)
    current = np.zeros(6)
    debris = 0.06 * DIAGONAL
    upcoming = debris + np.outer([0.02, 0.04, 0.06], DIAGONAL)
    path = np.vstack([debris, upcoming])
    planned = online_placement.plan_pose(
        TASK, current, debris, upcoming, BOUNDS, references=references
    )
    scored = []

    def per_candidate(placement_problem, task, pose, refs):
        scored.append(np.array(pose))
        return _score_per_candidate(np.asarray(pose), path, refs)

    monkeypatch.setattr(online_placement, "_pose_score", per_candidate)
    before = online_placement.plan_pose(
        TASK, current, debris, upcoming, BOUNDS, references=references
    )
    np.testing.assert_array_equal(planned[0], before[0])
    assert planned[1] == before[1]
    assert sum(np.array_equal(pose, current) for pose in scored[:2]) == 1  # scored once
