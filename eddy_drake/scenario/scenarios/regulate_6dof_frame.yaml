# 6-DOF microgravity (no gravity, no drag) with a shape: the closed copper square frame of
# square_frame_tank (one conducting loop) regulated from an offset pose to the workspace frame by 6
# sources equidistant from the centre; the world is the frame's FEM response (shipped), and so is the
# controller's model (controller.object_model: response; the estimator off).
name: regulate_6dof_frame
dof: 6
object:
  shape: !SquareFrame
    side: 0.05               # (choice) m, centre-line square: square_frame_tank's frame
    bar_width: 0.008         # (choice) m, in the frame's plane
    bar_height: 0.006        # (choice) m, along body z
    material: copper         # 5.8e7 S/m, 8940 kg/m^3
  in_raft: false
  truth_model: exact         # the frame by its FEM response (the loop current included)
sources:
  layout: !Equidistant
    count: 6
    distance: 0.10           # (choice) the 6-DOF scenarios' distance: 2.4 of the frame's bounding radii
sensing:
  sensor: !NoisyPose
    position_noise_m: 0.0005   # (choice)
    orientation_noise_rad: 0.005
controller:
  policy: inverse_dynamics
  object_model: response     # (choice) the frame's own FEM response (a sphere model cannot describe its loop)
  period_s: 0.5
  position_stiffness: 0.01
  position_damping: 0.2
  orientation_stiffness: 0.01
  orientation_damping: 0.2
  nominal_mass: 0.086        # wrench policy only: the frame's mass
  nominal_inertia: 4.8e-5    # wrench policy only (about the frame's moments)
estimator:
  enabled: false             # the controller knows the shape: nothing to identify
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
