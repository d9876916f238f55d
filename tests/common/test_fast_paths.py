"""The hot paths' scalar shortcuts agree with the vectorised reference formulas they replace."""

import numpy as np
import pytest

from eddy_drake.common import layouts
from eddy_drake.physics import phase_reference
from eddy_drake.physics.sources import OmnimagnetLimits, equidistant_layout, tank_layout
from eddy_drake.rig import omnimagnet


def _reference_drive(command, time, layout, limits):
    """drive_outputs' active-source result from the public vectorised functions."""
    index = int(command[layouts.COMMAND_SOURCE])
    psi, xi = command[layouts.COMMAND_PSI], command[layouts.COMMAND_XI]
    axis = np.array([np.sin(psi) * np.cos(xi), np.sin(psi) * np.sin(xi), np.cos(psi)])
    rotation = layout.orientations[index]
    strength = omnimagnet.limited_dipole_strength(
        command[layouts.COMMAND_DIPOLE], axis, rotation, limits, limits.frequency_hz
    )
    dipole = omnimagnet.rotating_dipole(strength, axis, limits.frequency_hz, time)
    currents = omnimagnet.coil_currents(dipole, rotation, limits.dipole_per_current)
    return strength, currents


@pytest.mark.slow
def test_driver_fast_path_matches_the_vectorised_formulas():
    rng = np.random.default_rng(3)
    limits = OmnimagnetLimits()
    tight = OmnimagnetLimits(max_supply_current=3.0, max_coil_current=2.0)
    for layout in (tank_layout(), equidistant_layout(6, 0.1)):
        for _ in range(300):
            command = np.zeros(layouts.COMMAND_SIZE)
            time = rng.uniform(0.0, 100.0)
            command[layouts.COMMAND_SOURCE] = rng.integers(layout.count)
            command[layouts.COMMAND_DIPOLE] = rng.uniform(0.0, 80.0)
            command[layouts.COMMAND_PSI] = rng.uniform(0.0, np.pi)
            command[layouts.COMMAND_XI] = rng.uniform(-np.pi, np.pi)
            command[layouts.COMMAND_VALID] = 1.0
            command[layouts.COMMAND_TIME] = time
            for lim in (limits, tight):
                dipoles, currents = omnimagnet.drive_outputs(command, time, layout, lim, 0.5)
                strength, expected = _reference_drive(command, time, layout, lim)
                index = int(command[layouts.COMMAND_SOURCE])
                got = dipoles.reshape(layout.count, -1)[index, 0]
                np.testing.assert_allclose(got, strength, rtol=1e-12)
                np.testing.assert_allclose(
                    currents.reshape(layout.count, 3)[index], expected, rtol=1e-9, atol=1e-12
                )


def test_driver_fast_path_near_the_singular_axis():
    # omega_hat = -pole: the Gram-Schmidt fallback, the same as rotation_plane_basis's.
    axis = -phase_reference.PHASE_POLE
    u, v, cap = omnimagnet._unit_basis_and_cap(axis, np.eye(3).tolist(), OmnimagnetLimits(), 15.0)
    u_ref, v_ref = phase_reference.rotation_plane_basis(axis)
    np.testing.assert_allclose(u, u_ref, atol=1e-14)
    np.testing.assert_allclose(v, v_ref, atol=1e-14)
    ref_cap = omnimagnet.max_dipole_strength(axis, np.eye(3), OmnimagnetLimits())
    np.testing.assert_allclose(cap, ref_cap, rtol=1e-12)


def test_orientation_error_of_one_pair_matches_the_batch_formula():
    from eddy_drake.common import rotations

    rng = np.random.default_rng(5)
    q1 = rng.normal(size=(500, 4))
    q2 = q1 + rng.normal(size=(500, 4)) * 10.0 ** rng.uniform(-9, 0, size=(500, 1))
    q1 /= np.linalg.norm(q1, axis=1, keepdims=True)
    q2 /= np.linalg.norm(q2, axis=1, keepdims=True)
    batch = rotations.orientation_error(q1, q2)  # the vectorised path
    one = np.array([rotations.orientation_error(a, b) for a, b in zip(q1, q2, strict=True)])
    np.testing.assert_allclose(one, batch, rtol=1e-12, atol=1e-15)


def _rotation(rotation_vector):
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(rotation_vector).as_matrix()


def test_exact_world_fused_wrench_matches_the_per_sphere_public_formula(object_wrench_by_hand):
    """ObjectWrenchModel's fused exact path against exact.sphere_wrench summed over the spheres,
    torques about the body origin including the lever arms (r x f), several active sources."""
    from eddy_drake.physics import exact
    from eddy_drake.physics.objects import cuboid_of_spheres, single_sphere
    from eddy_drake.physics.world import ObjectWrenchModel

    rng = np.random.default_rng(11)
    layout = equidistant_layout(4, 0.1)
    for body in (single_sphere("copper", 0.02), cuboid_of_spheres("aluminum", (0.03, 0.02, 0.02))):
        model = ObjectWrenchModel(body, layout.positions, "exact")
        for _ in range(20):
            position = rng.uniform(-0.02, 0.02, 3)
            rotation = _rotation(rng.normal(size=3))
            commands = np.zeros((layout.count, layouts.DIPOLE_COMMAND_WIDTH))
            for source in rng.choice(layout.count, size=2, replace=False):
                commands[source] = [rng.uniform(1, 60), *rng.normal(size=3), 15.0]
            expected = object_wrench_by_hand(
                body, position, rotation, commands, layout.positions, exact.sphere_wrench
            )
            got = model.wrench(position, rotation, commands.reshape(-1))
            scale = np.abs(expected).max()
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * scale)


def test_noisy_pose_sensor_sample_is_truth_plus_noise_by_the_rotations_module():
    from eddy_drake.common import rotations
    from eddy_drake.systems.noisy_pose_sensor import NoisyPoseSensor

    rng = np.random.default_rng(2)
    for planar in (False, True):
        sensor = NoisyPoseSensor(0.1, 1e-3, 2e-2, 0.3, planar)
        context = sensor.CreateDefaultContext()
        for _ in range(20):
            truth = np.zeros(layouts.STATE_SIZE)
            truth[0:3] = rng.normal(size=3)
            truth[3:7] = rotations.quaternion_normalize(rng.normal(size=4))
            gaussian, uniform = rng.normal(size=6), rng.uniform()
            sensor.GetInputPort("true_state").FixValue(context, truth)
            sensor.GetInputPort("gaussian_noise").FixValue(context, gaussian)
            sensor.GetInputPort("uniform_noise").FixValue(context, [uniform])
            context.SetTime(rng.uniform(0, 100))
            state = context.get_mutable_discrete_state()
            sensor._sample(context, state)
            got = state.get_vector(0).CopyToVector()
            noise = gaussian.copy()
            noise[0:3] *= 1e-3
            noise[3:6] *= 2e-2
            if planar:
                noise[[2, 3, 4]] = 0.0
            expected_q = rotations.quaternion_multiply(
                rotations.quaternion_from_rotation_vector(noise[3:6]), truth[3:7]
            )
            assert got[0] == context.get_time() and got[1] == (1.0 if uniform >= 0.3 else 0.0)
            np.testing.assert_allclose(got[2:5], truth[0:3] + noise[0:3], rtol=0, atol=1e-15)
            np.testing.assert_allclose(got[5:9], expected_q, rtol=0, atol=1e-14)


def test_tank_drag_scalar_path_matches_eq_24():
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.multibody.tree import BodyIndex

    from eddy_drake.physics.dynamics import PAPER_DRAG, drag_wrench
    from eddy_drake.systems.tank_drag import TankDrag

    rng = np.random.default_rng(4)
    drag = TankDrag(BodyIndex(1))
    context = drag.CreateDefaultContext()
    for _ in range(50):
        w, v = rng.normal(scale=0.05, size=3), rng.normal(scale=0.02, size=3)
        drag.GetInputPort("body_spatial_velocities").FixValue(
            context, [SpatialVelocity(), SpatialVelocity(w, v)]
        )
        planar = np.array([v[0], v[1], 0.0, 0.0, 0.0, w[2]])
        np.testing.assert_allclose(
            drag._drag(context), drag_wrench(planar, PAPER_DRAG), rtol=1e-15, atol=1e-20
        )


@pytest.mark.slow
def test_exact_world_fused_wrench_of_a_spinning_body_matches_the_turned_kernels():
    """The fused spinning path (slow spins by the five-point expansion, fast ones by 2L + 1 turned
    kernels, a close source growing the tables) against exact.sphere_wrench_from_phasors, whose
    spinning sphere always sums the 2L + 1 turned kernels, per sphere with the lever arms."""
    from eddy_drake.physics import exact
    from eddy_drake.physics.objects import cuboid_of_spheres, single_sphere
    from eddy_drake.physics.world import ObjectWrenchModel

    rng = np.random.default_rng(5)
    layout = equidistant_layout(4, 0.1)
    for body in (single_sphere("copper", 0.02), cuboid_of_spheres("aluminum", (0.03, 0.02, 0.02))):
        model = ObjectWrenchModel(body, layout.positions, "exact", motion_induced=True)
        for trial in range(16):
            # the last trials put the body next to a source (long series: the tables grow)
            reach = 0.02 if trial < 12 else 0.06
            position = rng.uniform(-reach, reach, 3)
            rotation = _rotation(rng.normal(size=3))
            spin = rng.normal(size=3) * 10.0 ** rng.uniform(-4.0, 1.5)
            commands = np.zeros((layout.count, layouts.DIPOLE_COMMAND_WIDTH))
            source = int(rng.integers(layout.count))
            axis = rng.normal(size=3)
            commands[source] = [rng.uniform(1, 60), *axis, 15.0]
            phasor = exact.rotating_phasor(commands[source, 0], axis / np.linalg.norm(axis))
            expected = np.zeros(6)
            for sphere in body.spheres:
                lever = rotation @ np.asarray(sphere.offset)
                w = exact.sphere_wrench_from_phasors(
                    position + lever,
                    layout.positions[source : source + 1],
                    phasor[None],
                    sphere.radius,
                    sphere.conductivity,
                    frequency_hz=15.0,
                    angular_velocity=spin,
                )
                expected[:3] += w[:3]
                expected[3:] += w[3:] + np.cross(lever, w[:3])
            got = model.wrench(position, rotation, commands.reshape(-1), angular_velocity=spin)
            scale = np.abs(expected).max()
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-7 * scale)


def test_estimator_loss_gradient_and_hessian_match_finite_differences():
    """The compiled loss sums: the gradient is the central difference of the value, and the
    Gauss-Newton Hessian is J^T W J of the residuals differenced independently here."""
    from eddy_drake.estimation.data import DENSITY_SCALE, ModelSpec, to_scaled
    from eddy_drake.estimation.losses import PreparedBatch, _evaluate, unit_magnitudes

    rng = np.random.default_rng(2)
    pairs = 30
    basis = rng.normal(size=(pairs, 6, 5)) * 1e-4
    accelerations = rng.normal(size=(pairs, 6)) * 1e-3
    drag = rng.normal(size=(pairs, 6)) * 1e-5
    batch = PreparedBatch(basis, accelerations, drag)
    for loss in ("acceleration", "wrench"):
        for estimates_density in (False, True):
            spec = ModelSpec(
                loss=loss,
                added_mass_diagonal=np.array([0.15, 0.15, 0.15, 3.7e-4, 3.7e-4, 6.7e-4]),
                weights=np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.3]),
                density_bounds=(2000.0, 20000.0) if estimates_density else None,
            )
            params = [0.02, 3e7] + ([7000.0] if estimates_density else [])
            z = to_scaled(np.array(params))
            value, gradient, hessian = _evaluate(z, batch, spec, loss, True)
            assert _evaluate(z, batch, spec, loss, False) == value

            def residuals(zz, spec=spec, loss=loss):
                magnitudes, _ = unit_magnitudes(zz, spec, derivatives=False)
                density = zz[2] / DENSITY_SCALE if len(zz) == 3 else spec.density
                from eddy_drake.physics.objects import sphere_mass_matrix_diagonal

                mass = spec.added_mass_diagonal + sphere_mass_matrix_diagonal(zz[0], density)
                total = basis @ magnitudes + drag
                if loss == "acceleration":
                    return (accelerations - total / mass) * np.sqrt(spec.weights)
                return (mass * accelerations - total) * np.sqrt(spec.weights)

            assert value == pytest.approx(float(np.sum(residuals(z) ** 2)), rel=1e-12)
            steps = 1e-6 * np.abs(z)
            jacobian = np.empty((residuals(z).size, len(z)))
            fd_gradient = np.empty(len(z))
            for c in range(len(z)):
                up, down = z.copy(), z.copy()
                up[c] += steps[c]
                down[c] -= steps[c]
                jacobian[:, c] = (residuals(up) - residuals(down)).ravel() / (2 * steps[c])
                fd_gradient[c] = (
                    _evaluate(up, batch, spec, loss, False)
                    - _evaluate(down, batch, spec, loss, False)
                ) / (2 * steps[c])
            np.testing.assert_allclose(
                gradient, fd_gradient, rtol=1e-5, atol=1e-9 * np.abs(gradient).max()
            )
            np.testing.assert_allclose(
                hessian, 2.0 * jacobian.T @ jacobian, rtol=1e-5, atol=1e-9 * np.abs(hessian).max()
            )


def test_joint_state_reporter_matches_the_kinematics_of_body_state_reporter():
    """The station's true state read from the joint coordinates equals the general reporter's
    (the plant's kinematics: poses, spatial velocities, RotationMatrix.ToQuaternion), for a
    planar body (yaws beyond +-pi too) and a floating one (quaternions with w < 0, unnormalised)."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import PlanarJoint, SpatialInertia, UnitInertia
    from pydrake.systems.framework import DiagramBuilder

    from eddy_drake.systems.body_state import BodyStateReporter
    from eddy_drake.systems.joint_state import JointStateReporter

    rng = np.random.default_rng(8)
    for planar in (True, False):
        builder = DiagramBuilder()
        plant = builder.AddSystem(MultibodyPlant(0.0))
        body = plant.AddRigidBody("object", SpatialInertia(0.3, np.zeros(3), UnitInertia(1, 1, 1)))
        joint = None
        if planar:
            joint = plant.AddJoint(PlanarJoint("planar", plant.world_frame(), body.body_frame()))
        plant.Finalize()
        general = builder.AddSystem(BodyStateReporter(body.index()))
        builder.Connect(plant.get_body_poses_output_port(), general.GetInputPort("body_poses"))
        builder.Connect(
            plant.get_body_spatial_velocities_output_port(),
            general.GetInputPort("body_spatial_velocities"),
        )
        fast = builder.AddSystem(JointStateReporter(plant, body, joint))
        builder.Connect(plant.get_state_output_port(), fast.GetInputPort("plant_state"))
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        plant_context = plant.GetMyContextFromRoot(context)
        for _ in range(40):
            if planar:
                q = [*rng.uniform(-0.1, 0.1, 2), rng.uniform(-12.0, 12.0)]
            else:
                quaternion = rng.normal(size=4) * rng.uniform(0.5, 2.0)
                q = [*quaternion, *rng.uniform(-0.1, 0.1, 3)]
            plant.SetPositions(plant_context, q)
            plant.SetVelocities(plant_context, rng.normal(size=plant.num_velocities()))
            expected = general.get_output_port().Eval(general.GetMyContextFromRoot(context))
            got = fast.get_output_port().Eval(fast.GetMyContextFromRoot(context))
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_online_step_returns_the_information_at_its_new_parameters():
    """The estimator logs the information from the online step's own accepted evaluation; it must
    be ``information.information`` evaluated afresh at the new parameters, accepted or not."""
    from eddy_drake.estimation.data import ModelSpec, to_scaled
    from eddy_drake.estimation.information import information, information_from_hessian
    from eddy_drake.estimation.losses import PreparedBatch
    from eddy_drake.estimation.online import OnlineOptions, online_step

    rng = np.random.default_rng(4)
    basis = rng.normal(size=(25, 6, 5)) * 1e-4
    accelerations = rng.normal(size=(25, 6)) * 1e-3
    batch = PreparedBatch(basis, accelerations, np.zeros((25, 6)))
    spec = ModelSpec(weights=np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.3]))
    options = OnlineOptions()
    moved = 0
    for params in ([0.01, 5.8e7], [0.03, 2e7], [0.05, 7e7]):
        momentum = np.zeros(2)
        for _ in range(6):
            new, momentum, info = online_step(params, momentum, batch, spec, options)
            moved += info.step_scale > 0.0
            expected = information(new, batch, spec)
            got = information_from_hessian(to_scaled(new), info.data_hessian)
            np.testing.assert_allclose(got.matrix, expected.matrix, rtol=1e-12)
            np.testing.assert_allclose(got.relative_std, expected.relative_std, rtol=1e-10)
            params = new
    assert moved > 0  # both branches: accepted steps and (at a bound or converged) none


def test_one_sphere_unit_log_magnitudes_compiled_match_the_array_formula():
    """kernels._unit_log_magnitudes_one (the estimator's compiled Eq. 1 at unit distance)
    against wrench_model.log_canonical_magnitudes' array path (numpy over the five rows)."""
    from eddy_drake.estimation.data import _unit_log_magnitude_rows
    from eddy_drake.estimation.kernels import _unit_log_magnitudes_one
    from eddy_drake.physics import wrench_model

    rng = np.random.default_rng(11)
    for name in ("fea", "experiment"):
        table = wrench_model.coefficient_set(name)
        rows = _unit_log_magnitude_rows(table)
        for _ in range(200):
            radius = np.exp(rng.uniform(np.log(1e-3), np.log(0.1)))
            conductivity = np.exp(rng.uniform(np.log(2e6), np.log(8e7)))
            frequency = rng.uniform(1.0, 50.0)
            log_values, dlog = np.empty(5), np.empty(5)
            _unit_log_magnitudes_one(radius, conductivity, frequency, rows, log_values, dlog)
            expected, expected_dlog = wrench_model.log_canonical_magnitudes(
                np.ones(1), np.array([radius]), np.array([conductivity]), frequency, table
            )
            np.testing.assert_allclose(log_values, expected[0], rtol=1e-14, atol=1e-13)
            np.testing.assert_allclose(dlog, expected_dlog[0], rtol=1e-13, atol=1e-15)


def test_one_sphere_mass_diagonal_compiled_matches_eq_19():
    from eddy_drake.physics.objects import (
        sphere_mass_diagonal_one,
        sphere_mass_matrix_diagonal,
        sphere_mass_matrix_diagonal_derivative,
    )

    rng = np.random.default_rng(12)
    for _ in range(100):
        radius, density = rng.uniform(1e-3, 0.1), rng.uniform(1.0, 2e4)
        mass, derivative = np.empty(6), np.empty(6)
        sphere_mass_diagonal_one(radius, density, mass, derivative)
        m, i = 4 / 3 * np.pi * radius**3 * density, 8 / 15 * np.pi * radius**5 * density
        dm, di = 4 * np.pi * radius**2 * density, 8 / 3 * np.pi * radius**4 * density
        np.testing.assert_allclose(mass, [m, m, m, i, i, i], rtol=1e-14)
        np.testing.assert_allclose(derivative, [dm, dm, dm, di, di, di], rtol=1e-14)
        radii = np.array([radius, 0.5 * radius])
        np.testing.assert_allclose(mass, sphere_mass_matrix_diagonal(radii, density)[0], rtol=1e-14)
        np.testing.assert_allclose(
            derivative, sphere_mass_matrix_diagonal_derivative(radii, density)[0], rtol=1e-14
        )


def test_drag_rows_compiled_match_eq_24_and_the_scalar_path():
    from eddy_drake.physics.dynamics import PAPER_DRAG, drag_wrench

    rng = np.random.default_rng(13)
    velocities = rng.normal(scale=[0.02, 0.02, 0.02, 0.1, 0.1, 0.1], size=(4, 5, 6))
    got = drag_wrench(velocities, PAPER_DRAG)
    c = PAPER_DRAG
    v, w = velocities[..., :3], velocities[..., 3:]
    speed = np.sqrt(np.sum(v**2, axis=-1, keepdims=True))
    spin = np.sqrt(np.sum(w**2, axis=-1, keepdims=True))
    expected = np.concatenate(
        [
            -c.linear_translational * v - c.quadratic_translational * speed * v,
            -c.linear_rotational * w - c.quadratic_rotational * spin * w,
        ],
        axis=-1,
    )
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-20)
    for row in velocities.reshape(-1, 6):
        np.testing.assert_allclose(
            drag_wrench(row, PAPER_DRAG), drag_wrench(row[None])[0], rtol=1e-15
        )


def test_buffer_batch_matches_the_batch_of_the_buffers_data():
    """buffers.BufferBatch (the estimator's compiled batch straight from its buffer) against
    prepare_batch(data_from_buffer(...)) and, for the usable pairs and the horizon's window means
    of the accelerations and drag, against the definitions computed here with numpy."""
    from eddy_drake.estimation.buffers import (
        ROW_COMMAND_VALID,
        ROW_DIPOLE,
        ROW_OMEGA_HAT,
        ROW_POSITION,
        ROW_SOURCE_POSITION,
        ROW_STATE_VALID,
        ROW_VELOCITY,
        ROW_WIDTH,
        BufferBatch,
        data_from_buffer,
    )
    from eddy_drake.estimation.data import ModelSpec
    from eddy_drake.estimation.losses import prepare_batch
    from eddy_drake.physics.dynamics import PAPER_DRAG, drag_wrench
    from eddy_drake.physics.sources import tank_layout

    rng = np.random.default_rng(14)
    sources = tank_layout().positions
    for horizon in (1, 3, 10):
        spec = ModelSpec(drag=PAPER_DRAG, acceleration_horizon=horizon)
        rows, dt = 35, 0.5
        batcher = BufferBatch(rows, spec)
        for trial in range(30):
            buffer = np.zeros((rows, ROW_WIDTH))
            buffer[:, ROW_POSITION] = rng.uniform(-0.05, 0.05, (rows, 3)) * [1, 1, 0]
            buffer[:, ROW_VELOCITY] = rng.normal(scale=0.01, size=(rows, 6))
            buffer[:, ROW_SOURCE_POSITION] = sources[rng.integers(4, size=rows)]
            axes = rng.normal(size=(rows, 3))
            buffer[:, ROW_OMEGA_HAT] = axes / np.linalg.norm(axes, axis=1, keepdims=True)
            buffer[:, ROW_DIPOLE] = rng.uniform(0.0, 40.0, rows)
            buffer[:, ROW_STATE_VALID] = rng.uniform(size=rows) > 0.05 * (trial % 3)
            buffer[:, ROW_COMMAND_VALID] = rng.uniform(size=rows) > 0.05 * (trial % 3)
            if trial % 4 == 1:
                buffer[rng.integers(rows), rng.integers(ROW_DIPOLE + 1)] = np.nan
            got = batcher.prepare(buffer, dt)
            expected = prepare_batch(data_from_buffer(buffer, dt), spec)
            for name in ("basis", "accelerations", "drag"):
                np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))
            # The definitions: both samples valid and finite, the first's command valid and finite.
            state_ok = (buffer[:, ROW_STATE_VALID] > 0.5) & np.isfinite(buffer[:, :9]).all(axis=1)
            command_ok = (buffer[:, ROW_COMMAND_VALID] > 0.5) & np.isfinite(buffer[:, 9:16]).all(
                axis=1
            )
            pairs = np.flatnonzero(state_ok[:-1] & state_ok[1:] & command_ok[:-1])
            velocities = buffer[:, ROW_VELOCITY]
            windows = [
                s
                for s in range(len(pairs) - horizon + 1)
                if pairs[s + horizon - 1] - pairs[s] == horizon - 1
            ]
            acc = (velocities[pairs + 1] - velocities[pairs]) / dt
            drag = drag_wrench(velocities[pairs], PAPER_DRAG)
            mean_acc = np.array([acc[s : s + horizon].mean(axis=0) for s in windows]).reshape(-1, 6)
            mean_drag = np.array([drag[s : s + horizon].mean(axis=0) for s in windows]).reshape(
                -1, 6
            )
            np.testing.assert_allclose(got.accelerations, mean_acc, rtol=1e-12, atol=1e-18)
            np.testing.assert_allclose(got.drag, mean_drag, rtol=1e-12, atol=1e-20)


def _random_inverse_case(rng, policy, planar):
    from eddy_drake.physics.sources import equidistant_layout, tank_layout

    layout = tank_layout() if planar else equidistant_layout(int(rng.integers(2, 7)), 0.1)
    position = rng.uniform(-0.03, 0.03, size=3)
    scale = 10.0 ** rng.uniform(-6, -2)
    desired = rng.normal(size=6) * scale * np.array([1, 1, 1, 0.02, 0.02, 0.02])
    radius = rng.uniform(0.01, 0.03)
    conductivity = rng.uniform(1e7, 6e7)
    mass = None
    if policy == "inverse_dynamics":
        mass = np.concatenate(
            [np.full(3, rng.uniform(0.05, 2.0)), np.full(3, 10 ** rng.uniform(-6, -4))]
        )
    return layout, position, desired, radius, conductivity, mass


def _assert_same_command(got, result):
    """solve_command's (source, m, psi, xi, cost) is the InverseResult's command."""
    assert got[0] == result.source_index
    np.testing.assert_allclose(
        got[1:],
        [result.dipole_strength, result.psi, result.xi, result.cost],
        rtol=1e-12,
        atol=1e-300,
    )


@pytest.mark.parametrize("planar", [True, False])
def test_solve_command_is_solves_command(planar):
    """inverse.solve_command (the controller's path: no re-validation, no InverseResult) returns
    solve's command, also at a shifted frequency (against a model built at that frequency)."""
    import dataclasses

    from eddy_drake.control import inverse

    rng = np.random.default_rng(17)
    for trial in range(60):
        policy = ("wrench", "inverse_dynamics")[trial % 2]
        layout, position, desired, radius, conductivity, mass = _random_inverse_case(
            rng, policy, planar
        )
        active = None
        if trial % 5 == 4:
            active = np.ones(layout.count, dtype=bool)
            active[rng.integers(layout.count)] = False
        model = inverse.InverseModel(
            layout.positions,
            rng.uniform(0.5, 2.0, size=6),
            policy=policy,
            discrete=bool(trial % 3 == 0),
            coefficients=("experiment", "fea")[trial % 2],
            active=active,
            planar=planar,
        )
        expected = inverse.solve(model, position, desired, radius, conductivity, mass)
        got = inverse.solve_command(
            model, position.tolist(), desired.tolist(), radius, conductivity, mass
        )
        _assert_same_command(got, expected)
        shifted = 15.0 + rng.uniform(0.0, 3.0)
        reference = inverse.solve(
            dataclasses.replace(model, frequency_hz=shifted),
            position,
            desired,
            radius,
            conductivity,
            mass,
        )
        got = inverse.solve_command(
            model, position, desired, radius, conductivity, mass, frequency_hz=shifted
        )
        _assert_same_command(got, reference)


def test_solve_command_raises_what_solve_raises():
    from eddy_drake.control import inverse
    from eddy_drake.physics.sources import tank_layout

    layout = tank_layout()
    model = inverse.InverseModel(layout.positions, np.ones(6), policy="inverse_dynamics")
    good = dict(
        object_position=[0.0, 0.0, 0.0],
        desired=[1e-3, 0.0, 0.0, 0.0, 0.0, 1e-3],
        radius=0.02,
        conductivity=5.8e7,
        mass_diagonal=np.array([0.3, 0.3, 0.3, 5e-5, 5e-5, 5e-5]),
    )
    bad_cases = [
        ("desired", dict(desired=[2e6, 0, 0, 0, 0, 0])),
        ("object_position", dict(object_position=[1e4, 0.0, 0.0])),
        ("radius", dict(radius=1e-9)),
        ("conductivity", dict(conductivity=-1.0)),
        ("mass_matrix", dict(mass_diagonal=np.array([0.3, 0.3, 0.0, 5e-5, 5e-5, 5e-5]))),
        ("mass_matrix", dict(mass_diagonal=None)),
        ("source_positions", dict(object_position=layout.positions[0].tolist(), radius=0.05)),
    ]
    for name, change in bad_cases:
        arguments = {**good, **change}
        with pytest.raises(ValueError, match=name):
            inverse.solve_command(model, *arguments.values())
        with pytest.raises(ValueError, match=name):
            inverse.solve(model, *arguments.values())
    with pytest.raises(ValueError, match="frequency_hz"):
        inverse.solve_command(model, *good.values(), frequency_hz=-1.0)


def test_pd_acceleration_matches_the_pd_law_with_scipy_rotations():
    """The plain-float PD law (the controller's) against the same law from scipy's rotations."""
    from scipy.spatial.transform import Rotation

    from eddy_drake.control.feedback import PdGains, pd_acceleration

    rng = np.random.default_rng(23)
    gains = PdGains(0.01, 0.2, 0.03, 0.4)
    for _ in range(200):
        q_actual = Rotation.random(random_state=rng)
        q_desired = Rotation.from_rotvec(rng.normal(size=3) * rng.uniform(0, 3)) * q_actual
        state = np.concatenate(
            [rng.normal(size=3), np.roll(q_actual.as_quat(), 1), rng.normal(size=6)]
        )
        desired = np.concatenate(
            [rng.normal(size=3), np.roll(q_desired.as_quat(), 1), rng.normal(size=12)]
        )
        rotation_error = (q_desired * q_actual.inv()).as_rotvec()
        stiffness = np.repeat([gains.position_stiffness, gains.orientation_stiffness], 3)
        damping = np.repeat([gains.position_damping, gains.orientation_damping], 3)
        pose_error = np.concatenate([desired[0:3] - state[0:3], rotation_error])
        expected = desired[13:19] + stiffness * pose_error + damping * (desired[7:13] - state[7:13])
        np.testing.assert_allclose(
            pd_acceleration(state, desired, gains, False), expected, rtol=1e-9, atol=1e-12
        )
        planar = pd_acceleration(state, desired, gains, True)
        np.testing.assert_allclose(planar, expected * [1, 1, 0, 0, 0, 1], rtol=1e-9, atol=1e-12)
        detumble = pd_acceleration(state, desired, gains, False, "detumble")
        np.testing.assert_allclose(detumble[0:3], expected[0:3], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(detumble[3:6], -gains.orientation_damping * state[10:13])


def test_information_summary_matches_the_information_of_the_hessian():
    """information.information_summary_into (the estimator's port, one compiled call) against
    information_from_hessian's Information (and the estimator's general information_vector), for
    2 and 3 parameters, well and badly conditioned and singular Hessians."""
    from eddy_drake.estimation.data import to_scaled
    from eddy_drake.estimation.information import information_from_hessian, information_summary_into
    from eddy_drake.systems.adaptive_estimator import INFORMATION_SIZE, information_vector

    rng = np.random.default_rng(15)
    for n in (2, 3):
        for case in range(60):
            jacobian = rng.normal(size=(20, n)) * np.array([1e2, 1e-1, 1e1])[:n]
            if case % 5 == 4:
                jacobian[:, -1] = jacobian[:, 0] * 3.0  # singular
            elif case % 5 == 3:
                jacobian[:, 1] = jacobian[:, 0] + 1e-4 * jacobian[:, 1]  # ill-conditioned
            hessian = 2.0 * jacobian.T @ jacobian
            params = np.array([0.02, 3e7, 7000.0])[:n] * rng.uniform(0.5, 2.0, n)
            info = information_from_hessian(to_scaled(params), hessian)
            # Independent of the compiled path: numpy's own eigvalsh of the relative information.
            relative = 0.5 * hessian * np.multiply.outer(to_scaled(params), to_scaled(params))
            np.testing.assert_allclose(
                info.eigenvalues,
                np.linalg.eigvalsh(relative),
                rtol=1e-9,
                atol=1e-12 * np.abs(relative).max(),
            )
            out = np.full(INFORMATION_SIZE, np.nan)
            information_summary_into(params, hessian, out)
            np.testing.assert_array_equal(out, information_vector(info))
            if info.smallest > 1e-6 * info.eigenvalues[-1]:
                std = np.sqrt(np.diag(np.linalg.inv(relative)))
                np.testing.assert_allclose(out[3 : 3 + n], std, rtol=1e-8)


@pytest.mark.slow
def test_log_magnitude_offsets_with_cached_table_constants():
    """The offsets of Eq. 1 (cached ln c0, c3 ln 10, c4 - c5 per set) against the formula written
    out, for sets made one after another (a new set reusing a freed set's id included), and
    without the derivative (the inverse's call)."""
    import gc
    import math

    from eddy_drake.physics.sphere_dipole import MU0
    from eddy_drake.physics.wrench_model import CanonicalCoefficients, log_magnitude_offsets

    rng = np.random.default_rng(29)
    for _ in range(20):
        rows = rng.uniform(0.5, 2.0, size=(6, 5)) * np.array(
            [[1e3], [3.0], [-0.1], [-12], [6], [3]]
        )
        table = CanonicalCoefficients("random", *rows)
        radius, conductivity, frequency = rng.uniform(0.005, 0.05), 10 ** rng.uniform(6, 8), 15.0
        x = conductivity * MU0 * frequency * radius**2
        c0, c1, c2, c3, c4, c5 = rows
        expected = (
            c1 * x**c2 * np.log(c0 * x)
            + c3 * math.log(10)
            + math.log(MU0)
            + (c4 - c5) * math.log(radius)
        )
        offset, derivative = log_magnitude_offsets(radius, conductivity, frequency, table)
        np.testing.assert_allclose(offset, expected, rtol=1e-12)
        np.testing.assert_allclose(derivative, c1 * x**c2 * (c2 * np.log(c0 * x) + 1.0), rtol=1e-12)
        alone, none = log_magnitude_offsets(
            radius, conductivity, frequency, table, derivative=False
        )
        assert none is None and np.array_equal(alone, offset)
        del table
        gc.collect()
