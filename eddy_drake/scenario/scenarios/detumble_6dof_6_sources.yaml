# Beyond the paper (§1, §6): detumbling.  A tumbling copper sphere at the centre of 6 sources is
# held in place by a 3-DOF position regulator while the commanded torque opposes its angular
# velocity (controller.orientation_mode: detumble, no orientation target).  The world is the exact
# sphere, spin included (object.motion_induced); analysis/beyond/detumble_fast.py measures what the spin
# adds at 0.5-5 rad/s (at these 0.05-0.2 rad/s ~0.1 %: analysis/notes/motion_nearfield.md).
name: detumble_6dof_6_sources
dof: 6
object:
  shape: !Sphere
    material: copper
    radius: 0.02
  in_raft: false
  truth_model: exact         # the simulated world: the sphere's multipole solution; the controller uses "experiment"
  # (choice, default) the sphere's spin enters its response: each azimuthal component of the field
  # about the spin axis is seen at w + m Omega (eddy_drake.physics.exact); false = a sphere at rest.
  motion_induced: true
sources:
  layout: !Equidistant
    count: 6                 # (choice) an octahedron around the object; 4 is the tetrahedron
    distance: 0.10           # (choice) as the other 6-DOF scenarios: rho / r = 5 at the centre
sensing:
  sensor: !NoisyPose
    # (choice) a good tracker (bench_vision's rendered marker: ~0.07 mm, ~0.2 mrad).  With the
    # other 6-DOF scenarios' 0.5 mm / 5 mrad the first estimates (a few samples) carry cm/s
    # velocity noise, the position PD asks for mN forces, and every force comes with a torque: it
    # spun the sphere up.
    position_noise_m: 0.0001
    orientation_noise_rad: 0.001
  # (choice) the 6-DOF tracker charts orientations relative to the newest sample and wraps at
  # pi: the window must span well under pi / |omega| (15.7 s at 0.2 rad/s).  4 s spans <= 0.8 rad.
  tracker_window_s: 4.0
controller:
  policy: wrench             # §6: "our wrench control policy is agnostic to how the desired ... is generated"
  model: continuous
  orientation_mode: detumble # angular part of the PD law: -orientation_damping * omega
  period_s: 0.5
  position_stiffness: 0.01   # as the 6-DOF scenarios: critically damped at 0.1 rad/s
  position_damping: 0.2
  orientation_stiffness: 0.0 # unused in detumble mode (no orientation target)
  # (choice) K_w: |omega| decays as exp(-K_w t) if the torque is exact: 90% in ln(10)/K_w = 11.5 s.
  # The available torque (~2e-4 N m at 0.1 m, 40 A m^2) is ~200x what 0.2 rad/s needs, so K_w is
  # limited by the 0.5 s control period and the tracker's lag, not by the sources.
  orientation_damping: 0.2
  nominal_mass: 0.2995822754   # (choice) the true sphere's mass, kg (Eq. 19, r = 0.02 m, copper)
  nominal_inertia: 4.79331641e-5  # the true sphere's inertia 2/5 m r^2, kg m^2
  # (choice) Q of Eq. 17 on torques: m / I = 1 / (0.4 r^2) = 6250 (the sphere's radius of gyration
  # 12.6 mm): equal weight on linear and angular acceleration errors times that radius.  With the
  # tank's 100 the solver buys force accuracy with torque errors that kept |omega| at 0.05 rad/s.
  torque_weight: 6250.0
estimator:
  enabled: false             # (choice) a known object: the true radius and conductivity
  initial_radius: 0.02
  initial_conductivity: 5.8e7
  density: 8940.0
trajectory: !Regulate
  duration_s: 0.0            # a pure setpoint: hold the centre from t = 0
  initial_position: [0.0, 0.0, 0.0]   # at the centre of the sources
  initial_rotation_vector: [0.0, 0.0, 0.0]  # irrelevant: no orientation target
  initial_angular_velocity: [0.08, -0.06, 0.09]   # (choice) |omega| = 0.135 rad/s, an oblique axis
simulation:
  duration_s: 120.0
  log_period_s: 0.5
simulator_config:            # Drake's SimulatorConfig (pydrake.systems.analysis)
  integration_scheme: runge_kutta3  # error-controlled: the 6-DOF rotation is not polynomial between events
  accuracy: 1.0e-4
  max_step_size: 0.25        # (choice) s; the world's wrench is held for 0.25 s anyway
  use_error_control: true
