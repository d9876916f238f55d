"""The station keeping's allocation: the reaction predicted from the command, and its split.

Independent numbers: the predicted reaction against the world's own wrench plant (its second
force, the reaction about the servicer's origin, in the world frame) for a turned and offset
servicer, moved to the centre of mass by hand; the split rules on hand-made wrenches.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import BodyIndex

from eddy_drake.common import rotations
from eddy_drake.control.station_keeping import allocated_thrust
from eddy_drake.physics import objects
from eddy_drake.physics.world import ObjectWrenchModel
from eddy_drake.systems.eddy_wrench_plant import EddyWrenchPlant
from eddy_drake.systems.reaction_predictor import ReactionPredictor

MOUNTS = np.array([[0.1, 0.0, 0.0], [0.0, -0.1, 0.02]])  # servicer frame
CENTER = np.array([0.01, -0.02, -0.25])
SERVICER_POSE = RigidTransform(RollPitchYaw(0.4, -0.3, 1.1), [0.03, -0.02, 0.01])
DEBRIS_POSE = RigidTransform(RollPitchYaw(0.2, 0.5, -0.7), [0.02, 0.01, -0.015])


def _state(pose):
    quaternion = rotations.matrix_to_quaternion(pose.rotation().matrix())
    return np.r_[pose.translation(), quaternion, np.zeros(6)]


def test_the_predicted_reaction_is_the_world_plants_reaction_in_the_body_frame():
    sphere = objects.single_sphere("copper", 0.02)
    plant = EddyWrenchPlant(
        BodyIndex(1), ObjectWrenchModel(sphere, MOUNTS, "experiment"), servicer_index=BodyIndex(2)
    )
    context = plant.CreateDefaultContext()
    poses = [RigidTransform(), DEBRIS_POSE, SERVICER_POSE]
    plant.GetInputPort("body_poses").FixValue(context, AbstractValue.Make(poses))
    if plant.HasInputPort("body_spatial_velocities"):
        plant.GetInputPort("body_spatial_velocities").FixValue(
            context, AbstractValue.Make([SpatialVelocity()] * 3)
        )
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])  # world frame
    commands = np.zeros(10)
    commands[5:10] = [25.0, *axis, 15.0]
    plant.GetInputPort("dipole_commands").FixValue(context, commands)
    forces = plant.GetOutputPort("spatial_forces").Eval(context)
    world = forces[1].F_Bq_W  # the reaction about the servicer's origin, world frame
    rotation = SERVICER_POSE.rotation().matrix()
    force_body = rotation.T @ world.translational()
    torque_body = rotation.T @ world.rotational() - np.cross(CENTER, force_body)

    predictor = ReactionPredictor(
        MOUNTS, CENTER, radius=0.02, conductivity=5.8e7, coefficients="experiment"
    )
    predictor_context = predictor.CreateDefaultContext()
    predictor.GetInputPort("dipole_commands").FixValue(predictor_context, commands)
    predictor.GetInputPort("debris_state").FixValue(predictor_context, _state(DEBRIS_POSE))
    predictor.GetInputPort("servicer_state").FixValue(predictor_context, _state(SERVICER_POSE))
    predicted = predictor.GetOutputPort("predicted_reaction").Eval(predictor_context)
    scale = np.abs(force_body).max()
    np.testing.assert_allclose(predicted[:3], force_body, rtol=1e-9, atol=1e-12 * scale)
    np.testing.assert_allclose(predicted[3:], torque_body, rtol=1e-9, atol=1e-12 * scale)
    # A lost debris estimate predicts nothing (the feedback alone).
    predictor.GetInputPort("debris_state").FixValue(predictor_context, np.full(13, np.nan))
    lost = predictor.GetOutputPort("predicted_reaction").Eval(predictor_context)
    np.testing.assert_array_equal(lost, np.zeros(6))


def test_the_split_rules():
    pd = np.array([2.0, -2.0, 1.0, 0.0, -1.0, 0.5])
    reaction = np.array([1.0, 1.0, 3.0, 0.2, -0.4, -0.5])
    np.testing.assert_array_equal(allocated_thrust(pd, reaction, "none"), pd)
    np.testing.assert_allclose(allocated_thrust(pd, reaction, "cancel"), pd - reaction)
    # assist: the aligned part of the reaction is taken off, never past zero; opposing: untouched.
    np.testing.assert_allclose(
        allocated_thrust(pd, reaction, "assist"), [1.0, -2.0, 0.0, 0.0, -0.6, 0.5]
    )
