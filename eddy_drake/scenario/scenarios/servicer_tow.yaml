# Sources that move (§6): a servicer carrying 6 sources tows an aluminium sphere along a path
# longer than its source cage, its pose planned online for authority along the task
# (servicer.planner; eddy_drake.control.online_placement) and held by its thrusters.  The debris,
# the servicer and the control law are those of servicer_detumble.yaml; the task is a tow instead
# of a detumble.  With station_keeping.mode inertial (and no planner) the sources stay where they
# started and lose the debris (analysis/beyond/servicer.py compares the two).
name: servicer_tow
dof: 6
object:
  shape: !Sphere
    material: aluminum
    radius: 0.025             # as servicer_detumble: a 2.5 cm aluminium ball, 0.177 kg
  in_raft: false
  truth_model: exact
  motion_induced: true
sources:
  layout: !Equidistant
    count: 6                  # an octahedron around the debris, mounted on the servicer
    distance: 0.10
servicer:
  mass: 12.0
  inertia: [0.18, 0.20, 0.16]
  center_of_mass: [0.0, 0.0, -0.25]
  size: [0.3, 0.3, 0.3]
  # (choice) the cage around the debris at the tow's start; the tow ends at the world origin
  initial_position: [-0.2, -0.2, 0.0]
  thrusters:
    max_force: [0.02, 0.02, 0.02]
    max_torque: [0.005, 0.005, 0.005]
    torque_arm: 0.15
    specific_impulse: 65.0
    minimum_impulse_bit: 1.0e-6
    period_s: 0.5
  station_keeping:
    mode: planned             # follow the planner's target
    position_stiffness: 0.01
    position_damping: 0.2
    orientation_stiffness: 0.01
    orientation_damping: 0.2
  planner:
    period_s: 5.0             # (choice) slow: the tow moves 7 mm per plan at its fastest
    horizon_s: 20.0           # (choice) the next 20 s of the reference
    horizon_points: 4
    step_m: 0.01              # (choice) 2 mm/s, above the tow's peak speed (1.4 mm/s)
    step_rad: 0.05
    min_standoff_m: 0.0
    max_standoff_m: 0.05      # the cage's centre within half the source distance of the debris
sensing:
  sensor: !NoisyPose
    position_noise_m: 0.0001
    orientation_noise_rad: 0.001
  tracker_window_s: 4.0
controller:
  policy: wrench
  model: continuous
  orientation_mode: detumble  # no orientation target: the tow is a translation
  period_s: 0.5
  position_stiffness: 0.01
  position_damping: 0.2
  orientation_stiffness: 0.0
  orientation_damping: 0.2
  nominal_mass: 0.1767145868
  nominal_inertia: 4.41786467e-5
  torque_weight: 4000.0
estimator:
  enabled: false
  initial_radius: 0.025
  initial_conductivity: 2.5e7
  density: 2700.0
trajectory: !Regulate
  duration_s: 300.0           # (choice) 0.28 m in 300 s, rest to rest: 1.4 mm/s at its fastest
  initial_position: [-0.2, -0.2, 0.0]   # at the centre of the sources
  initial_rotation_vector: [0.0, 0.0, 0.0]
  initial_angular_velocity: [0.0, 0.0, 0.0]
simulation:
  duration_s: 360.0
  log_period_s: 0.5
simulator_config:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-4
  max_step_size: 0.25
  use_error_control: true
