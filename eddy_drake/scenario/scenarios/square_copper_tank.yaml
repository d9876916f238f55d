# The paper's task (§5.1, §5.5): a copper sphere (r = 0.02 m) in the raft on the water tank, four
# Omnimagnets below, 15 Hz, m_max = 40 A m^2, drawing the square counter-clockwise in 2400 s.
# Values marked (choice) are not in the paper; the docs' Choices page lists them.
name: square_copper_tank
dof: 3
object:
  shape: !Sphere         # or !Box, !Cylinder, !OpenBox, !SquareFrame, !Assembly, !Library
    material: copper
    radius: 0.02
  in_raft: true          # raft mass diag(0.15, 0.15, 0.15, 3.7e-4, 3.7e-4, 6.7e-4), §5.1
  raft_mass_scale: 1.0   # the raft's mass over §5.1's (world and controller alike); reexam_objects varies it
  truth_model: exact     # the world: the sphere's exact multipole solution (eddy_drake.physics.exact); the controller uses Table 1 "experiment"
sources:
  layout: !TankCorners   # or !Equidistant {count, distance}, !CustomPositions {positions}
    half_spacing: 0.10   # (choice) sources at (+-0.10, +-0.10, -0.08) m: >= 1.9e-4 N at the centre
    depth: -0.08         # (choice) below the water surface z = 0
  max_dipole: 40.0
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
  time_scaling:              # §6: the reference slows while the dipole is at m_max (same path, never ahead)
    enabled: false           # (choice) off: the paper's fixed-speed reference
    min_rate: 0.1            # (choice) floor on the clock rate: the task takes at most 10x its nominal time
    slow_down_s: 10.0        # (choice) time constant of the slow-down while saturated
    speed_up_s: 30.0         # (choice) time constant of the return to nominal speed (PD scale ~60 s)
  actuation: one_at_a_time   # the paper; "superposition" (§6): every source's phasor at once (docs: Control)
  superposition_model: exact # (choice) superposition's model: the exact sphere; or dipole_order
estimator:
  enabled: false             # the object is known here; the adaptive scenarios turn this on
  initial_radius: 0.02
  initial_conductivity: 5.8e7
  density: 8940.0
  estimate_density: false    # §6: density as a third adaptive parameter, started at `density`, Eq. 25 prior centre there
  density_bounds: [2000.0, 20000.0]  # (choice) kg/m^3: aluminium 2700 ... tungsten 19300
  excitation:                # §6 persistent excitation: dither the reference while the information is poor
    enabled: false           # (choice) off: the paper's reference
    threshold: 1.0           # (choice) on below this smallest eigenvalue of the relative information (a worst-direction relative std ~1)
    recover_factor: 4.0      # (choice) off at the end of the turn once above 4x the threshold
    amplitude_m: 0.003       # (choice) a 3 mm circle
    angle_rad: 0.1           # (choice) and +-0.1 rad of yaw
    period_s: 60.0           # (choice) one turn a minute, inside the PD's bandwidth
trajectory: !Square       # or !BlockU, !Regulate (6-DOF)
  half_size: 0.05            # (choice) a 0.10 m square centred between the sources
  duration_s: 2400.0         # the paper's trial length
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
