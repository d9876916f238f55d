"""The station keeping's allocation: the reaction predicted from the command, and its split.

Independent numbers: the predicted reaction against the world's own wrench plant (its second
force, the reaction about the servicer's origin, in the world frame) for a turned and offset
servicer, moved to the centre of mass by hand; with a known shape's response as the controller's
model, against the FEM world's own evaluation of that response (``fem.WorldObject``, the compiled
kernel), and with the identified tensor against its linear basis (``TensorResponseModel.wrench``
of each source's phasor); the split rules on hand-made wrenches.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import BodyIndex

from eddy_drake.common import rotations
from eddy_drake.control.station_keeping import allocated_thrust
from eddy_drake.physics import fem, objects, tensor_response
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
    # The estimator's (r, sigma), when connected, is the sphere: a predictor built with another.
    estimated = _predicted(
        MOUNTS,
        commands,
        DEBRIS_POSE,
        SERVICER_POSE,
        {"object_parameters": [0.02, 5.8e7]},
        radius=0.01,
        conductivity=1.0e7,
    )
    np.testing.assert_allclose(estimated, predicted, rtol=1e-12, atol=1e-15 * scale)


def _predicted(mounts, commands, debris_pose, servicer_pose, fixed=None, **model):
    """The ReactionPredictor's output (a sphere of r = 20 mm copper unless ``model`` says)
    with ``fixed`` ({port: value}) fixed too."""
    arguments = {"radius": 0.02, "conductivity": 5.8e7, "coefficients": "experiment"} | model
    predictor = ReactionPredictor(mounts, CENTER, **arguments)
    context = predictor.CreateDefaultContext()
    values = {
        "dipole_commands": commands,
        "debris_state": _state(debris_pose),
        "servicer_state": _state(servicer_pose),
    }
    for port, value in (values | (fixed or {})).items():
        predictor.GetInputPort(port).FixValue(context, value)
    return predictor.GetOutputPort("predicted_reaction").Eval(context)


def _assert_predicts_the_reaction_of(
    wrench,
    mounts,
    commands,
    debris_pose,
    servicer_pose,
    fixed,
    object_model,
    *,
    response=None,
    order=1,
):
    """The predictor on ``object_model`` gives the reaction of ``wrench`` (world, on the debris
    about its origin) on the servicer, by hand (``_reaction_in_body``)."""
    expected = _reaction_in_body(wrench, debris_pose, servicer_pose, CENTER)
    model = {"object_model": object_model, "object_response": response, "tensor_order": order}
    predicted = _predicted(mounts, commands, debris_pose, servicer_pose, fixed, **model)
    scale = np.abs(expected).max()
    assert scale > 0.0
    # A wrench from the FEM world's kernel (float32 arrays, float32 lanes) holds to float32's
    # precision, with room for a CPU with fewer lanes.
    rtol, atol = (1e-9, 1e-10) if response is None else (1e-5, 1e-5)
    np.testing.assert_allclose(predicted, expected, rtol=rtol, atol=atol * scale)


def _reaction_in_body(wrench, debris_pose, servicer_pose, center):
    """The reaction on the servicer of ``wrench`` [f; tau about the debris origin] (world) on
    the debris, about the servicer's centre of mass ``center``, body frame (by hand)."""
    rotation = servicer_pose.rotation().matrix()
    lever = debris_pose.translation() - servicer_pose.translation()
    force = -rotation.T @ wrench[:3]
    torque = -rotation.T @ (wrench[3:] + np.cross(lever, wrench[:3]))
    return np.r_[force, torque - np.cross(center, force)]


def test_a_known_response_predicts_minus_the_responses_wrench():
    shape, sigma = fem.library_conductor("aluminum_cylinder")
    world = fem.WorldObject(shape, sigma, name="aluminum_cylinder")
    response = world.response_at(15.0)
    mounts = 4.0 * world.scale * np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.3]])
    servicer_pose = RigidTransform(RollPitchYaw(0.4, -0.3, 1.1), [0.03, -0.02, 0.01])
    offset = np.array([0.004, -0.003, 0.002])
    debris_pose = RigidTransform(RollPitchYaw(0.2, 0.5, -0.7), servicer_pose.translation() + offset)
    axes = np.array([[0.3, -0.5, 0.8], [-0.6, 0.2, 0.4]])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    commands = np.r_[20.0, axes[0], 15.0, 35.0, axes[1], 15.0]
    sources = servicer_pose.translation() + mounts @ servicer_pose.rotation().matrix().T
    wrench = world.commands_wrench(
        debris_pose.translation(), debris_pose.rotation().matrix(), sources, commands
    )
    _assert_predicts_the_reaction_of(
        wrench, mounts, commands, debris_pose, servicer_pose, None, "response", response=response
    )


def test_the_split_rules():
    pd = np.array([2.0, -2.0, 1.0, 0.0, -1.0, 0.5])
    reaction = np.array([1.0, 1.0, 3.0, 0.2, -0.4, -0.5])
    np.testing.assert_array_equal(allocated_thrust(pd, reaction, "none"), pd)
    np.testing.assert_allclose(allocated_thrust(pd, reaction, "cancel"), pd - reaction)
    # assist: the aligned part of the reaction is taken off, never past zero; opposing: untouched.
    np.testing.assert_allclose(
        allocated_thrust(pd, reaction, "assist"), [1.0, -2.0, 0.0, 0.0, -0.6, 0.5]
    )


def test_the_identified_tensor_predicts_minus_its_wrench():
    order = 2
    model = tensor_response.TensorResponseModel(MOUNTS, order)
    rng = np.random.default_rng(3)
    theta = 1e-6 * rng.standard_normal(model.parameter_count)
    axes = np.array([[0.3, -0.5, 0.8], [-0.6, 0.2, 0.4]])
    commands = np.r_[20.0, axes[0], 15.0, 35.0, axes[1], 15.0]
    rotation = SERVICER_POSE.rotation().matrix()
    seen = rotation.T @ (DEBRIS_POSE.translation() - SERVICER_POSE.translation())
    seen_rotation = rotation.T @ DEBRIS_POSE.rotation().matrix()
    wrench = np.zeros(6)  # in the servicer frame, one source at a time
    for index, strength in ((0, 20.0), (1, 35.0)):
        phasors = np.zeros((2, 3), dtype=complex)
        phasors[index] = fem.phasors_from_rotating(rotation.T @ axes[index], strength)[0]
        wrench += model.wrench(seen, seen_rotation, phasors.ravel(), theta)
    world = np.r_[rotation @ wrench[:3], rotation @ wrench[3:]]
    fixed = {"tensor_parameters": np.r_[theta, 1.0, 1.0, 1.0, 1.0]}
    _assert_predicts_the_reaction_of(
        world, MOUNTS, commands, DEBRIS_POSE, SERVICER_POSE, fixed, "tensor", order=order
    )
