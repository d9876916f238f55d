# The near field (the paper's §6): the square of square_copper_tank with compact sources close under
# the corners of the path, so that the sphere passes at rho / r = 1.3 over each (the paper stays
# beyond 1.5 r, where Eq. 1 holds).  Only the exact world is valid there (scenario_checks refuse the
# Table 1 truths closer than 1.5 r).  analysis/beyond/near_field.py runs it with the controller on Table 1
# and on the exact sphere's magnitudes (controller.coefficients: exact).
name: square_copper_tank_near
dof: 3
object:
  shape: !Sphere         # or !Box, !Cylinder, !OpenBox, !SquareFrame, !Assembly, !Library
    material: copper
    radius: 0.02
  in_raft: true          # raft mass diag(0.15, 0.15, 0.15, 3.7e-4, 3.7e-4, 6.7e-4), §5.1
  truth_model: exact     # the world: the sphere's exact multipole solution (eddy_drake.physics.exact); the controller uses Table 1 "experiment"
sources:
  layout: !TankCorners
    half_spacing: 0.05   # (choice) under the corners of the 0.10 m square path
    depth: -0.026        # (choice) 26 mm below the sphere's centre: rho / r = 1.3 over a corner
  # (choice) compact sources: rotating NdFeB sphere magnets of radius 5 mm (m = B_r V / mu0 ~ 0.54
  # A m^2 at B_r = 1.3 T) in a 0.5 mm shell.  The sphere (r = 20 mm) must not touch the shell;
  # over a corner its surface is 6 mm from the magnet's centre.
  housing_radius: 0.0055
  max_dipole: 0.5        # (choice) A m^2, the magnet's moment (the Omnimagnets' 40 in the default layout)
  frequency_hz: 15.0
  watchdog_timeout_s: 0.5  # (choice) 2.5 control periods without a fresh command -> zero field
tank:
  half_width_x: 0.15     # (choice) a 0.30 m x 0.30 m tank
  half_width_y: 0.15
  object_clearance: 0.04 # (choice) the raft's radius
  drag: true             # Eq. 24 with the paper's fitted coefficients
sensing:
  sensor: !NoisyPose     # or !ArucoCamera (renders and detects a marker with OpenCV; docs: Scenarios)
    position_noise_m: 0.0005     # (choice) frame-to-frame jitter; the rendered ArUco path is cleaner (docs: Choices)
    orientation_noise_rad: 0.005 # (choice) ~0.3 deg
    dropout_probability: 0.02    # (choice) missed detections
  rate_hz: 10.0          # (choice) pose rate = tracker rate (the tracker sees only the newest sample)
  tracker_window_s: 20.0 # (choice) spline window: velocity noise ~0.1 mm/s (analysis/benchmarks/bench_vision.py)
  stale_timeout_s: 1.0   # (choice) no pose for 1 s: NaN estimate, invalid command, zero field
  frame_change_floor: 0.25 # (choice) rig camera: a frame within 0.25 grey levels (mean abs. difference) of one of the last 10 s is a replay, no detection; noise of std s gives 1.13 s (docs: The rig)
  frame_memory_s: 10.0   # (choice) rig camera: how long a frame is remembered
controller:
  policy: inverse_dynamics   # Eq. 18 (the paper's best); "wrench" is Eq. 17
  model: continuous          # Eqs. 2-16; "discrete" is the Pham-2021 baseline
  coefficients: experiment
  period_s: 0.5              # (choice) 2 Hz: the PD bandwidth is 0.016 Hz
  position_stiffness: 0.01   # (choice) 1/s^2: natural frequency 0.1 rad/s, critically damped;
  position_damping: 0.2      #   faster gains turn the tracker's velocity noise into saturation
  orientation_stiffness: 0.01
  orientation_damping: 0.2
  nominal_mass: 0.45         # (choice) wrench policy only: raft + sphere
  nominal_inertia: 7.2e-4
  force_weight: 1.0
  torque_weight: 100.0       # (choice) wrench policy: 1e-5 N m weighs like 1e-4 N
  angular_acceleration_weight: 1.0e-3  # (choice) inverse dynamics: (0.03 m)^2
  compensate_drag: false     # the paper uses the drag model only in identification
estimator:
  enabled: false             # the object is known here; the adaptive scenarios turn this on
  initial_radius: 0.02
  initial_conductivity: 5.8e7
  density: 8940.0
trajectory: !Square
  half_size: 0.05            # (choice) the square of square_copper_tank, its corners over the sources
  duration_s: 2400.0         # the paper's trial length
  skip_approach: true        # (choice) start at the first corner: at the centre, 0.076 m from every
                             # magnet, 0.5 A m^2 gives only ~7e-6 N
simulation:
  duration_s: 2400.0
  seed: 0
  log_period_s: 1.0
  wrench_update_period_s: 0.25 # (choice) world wrench and drag sampled and held at 4 Hz (docs: Station)
simulator_config:            # Drake's SimulatorConfig (pydrake.systems.analysis)
  integration_scheme: runge_kutta2  # (choice) exact here: the held forces make the planar motion piecewise quadratic (RK3 agrees to rounding; docs: Choices)
  accuracy: 1.0e-4           # unused by the fixed-step RK2
  max_step_size: 0.25        # (choice) s; the world's wrench is held for 0.25 s anyway
  use_error_control: false
  target_realtime_rate: 0.0  # as fast as possible
  publish_every_time_step: false
lcm_buses:                   # Drake's DrakeLcmParams per bus (pydrake.systems.lcm.ApplyLcmBusConfig)
  default:
    lcm_url: ""              # "": LCM_DEFAULT_URL or LCM's default, the rig's network (diagrams/hardware.py)
