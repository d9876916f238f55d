# §5.2 / §5.6: 6-DOF microgravity (no gravity, no drag), a copper sphere (r = 0.02 m) regulated from
# an offset pose to the workspace frame with 3 sources equidistant from the centre, maximally separated.
name: regulate_6dof_3_sources
dof: 6
object:
  shape: !Sphere
    material: copper
    radius: 0.02
  in_raft: false
  truth_model: exact     # the multipole solution of the sphere (eddy_drake.physics.exact); the controller keeps Table 1
sources:
  layout: !Equidistant
    count: 3
    distance: 0.10           # (choice) rho / r = 5 at the centre
sensing:
  sensor: !NoisyPose
    position_noise_m: 0.0005   # (choice)
    orientation_noise_rad: 0.005
controller:
  policy: inverse_dynamics
  period_s: 0.5
  position_stiffness: 0.01
  position_damping: 0.2
  orientation_stiffness: 0.01
  orientation_damping: 0.2
  nominal_mass: 0.30         # wrench policy only: the copper sphere (no raft in 6-DOF)
  nominal_inertia: 4.8e-5
estimator:
  enabled: true
  initial_radius: 0.01
  initial_conductivity: 5.8e7
  density: 8940.0
  use_prior: true
  prior_weight: 4000.0      # (choice) no raft in 6-DOF: the mass is all estimate, a firmer prior keeps it stable
  momentum: 0.5
  angular_acceleration_weight: 1.0e-3
trajectory: !Regulate
  initial_position: [0.02, -0.015, 0.01]
  initial_rotation_vector: [0.3, -0.2, 0.4]
  duration_s: 300.0          # (choice) a rest-to-rest move to the origin in 5 min
simulation:
  duration_s: 600.0
simulator_config:            # Drake's SimulatorConfig (pydrake.systems.analysis)
  integration_scheme: runge_kutta3  # error-controlled: the 6-DOF rotation is not polynomial between events
  accuracy: 1.0e-4
  max_step_size: 0.25        # (choice) s; the world's wrench is held for 0.25 s anyway
  use_error_control: true
