# In orbit (§6): a servicer carrying 6 sources detumbles a tumbling aluminium sphere and keeps its
# station with gas thrusters.  The sources ride on the servicer (servicer:), which feels the exact
# reaction of the field's wrench on the debris (eddy_drake.physics.reaction); the thrusters hold its
# standoff from the debris and its attitude.  The debris and the control law are those of
# detumble_6dof_6_sources.yaml, with the aluminium sphere's own numbers.
name: servicer_detumble
dof: 6
object:
  shape: !Sphere
    material: aluminum
    radius: 0.025             # (choice) a 2.5 cm aluminium ball, 0.177 kg
  in_raft: false
  truth_model: exact
  motion_induced: true       # the spin enters the debris's response (eddy_drake.physics.exact)
sources:
  layout: !Equidistant
    count: 6                 # (choice) an octahedron around the debris, mounted on the servicer
    distance: 0.10           # rho / r = 4 at the centre
servicer:
  mass: 12.0                 # (choice) kg: a 6U-class servicer
  inertia: [0.18, 0.20, 0.16]  # kg m^2 about its centre of mass (principal, servicer axes)
  center_of_mass: [0.0, 0.0, -0.25]  # m: the bus sits below the sources' cage
  size: [0.3, 0.3, 0.3]      # m, the box drawn
  thrusters:
    max_force: [0.02, 0.02, 0.02]       # N per axis (cold-gas micro thrusters)
    max_torque: [0.005, 0.005, 0.005]   # N m per axis
    torque_arm: 0.15                    # m: each couple's thrusters at +-0.15 m
    specific_impulse: 65.0              # s, cold nitrogen
    # (choice) N s: a commanded axis whose impulse over the 0.5 s period is below this is not fired
    minimum_impulse_bit: 1.0e-6
    period_s: 0.5                       # s, as the controller
  station_keeping:
    # (choice) inertial: hold the initial pose in the world, where the debris is regulated too;
    # relative (the standoff from the debris) also chases the debris estimate's noise (the docs).
    mode: inertial
    # (choice) critically damped at 0.1 rad/s, as the debris's position regulator: the servicer
    # follows the debris's slow drift instead of fighting the field's reaction alone.
    position_stiffness: 0.01
    position_damping: 0.2
    orientation_stiffness: 0.01
    orientation_damping: 0.2
sensing:
  sensor: !NoisyPose
    position_noise_m: 0.0001   # as detumble_6dof_6_sources
    orientation_noise_rad: 0.001
  tracker_window_s: 4.0
controller:
  policy: wrench
  model: continuous
  orientation_mode: detumble # -orientation_damping * omega
  period_s: 0.5
  position_stiffness: 0.01
  position_damping: 0.2
  orientation_stiffness: 0.0
  orientation_damping: 0.2
  nominal_mass: 0.1767145868   # the true sphere's mass, kg (aluminium, r = 0.025 m)
  nominal_inertia: 4.41786467e-5  # 2/5 m r^2, kg m^2
  torque_weight: 4000.0      # m / I = 1 / (0.4 r^2), as detumble_6dof_6_sources
estimator:
  enabled: false             # a known object
  initial_radius: 0.025
  initial_conductivity: 2.5e7
  density: 2700.0
trajectory: !Regulate
  duration_s: 0.0
  initial_position: [0.0, 0.0, 0.0]   # at the centre of the sources
  initial_rotation_vector: [0.0, 0.0, 0.0]
  initial_angular_velocity: [0.08, -0.06, 0.09]   # |omega| = 0.135 rad/s
simulation:
  duration_s: 120.0
  log_period_s: 0.5
simulator_config:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-4
  max_step_size: 0.25
  use_error_control: true
