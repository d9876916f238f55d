# A solid copper cylinder standing on the raft (not one of the paper's objects) on the §5.5 square:
# the world is its FEM response (eddy_drake.physics.fem), the controller one adaptive sphere.
name: square_cylinder_tank
dof: 3
object:
  shape: !Cylinder
    radius: 0.015            # (choice) m
    length: 0.03             # (choice) m
    axis: z                  # (choice) standing on the raft
    material: copper         # 5.8e7 S/m, 8940 kg/m^3
  in_raft: true
  truth_model: exact         # the cylinder by its FEM response
sources:
  layout: !TankCorners
    half_spacing: 0.10         # (choice) the tank layout of the other tank scenarios
    depth: -0.08
controller:
  policy: inverse_dynamics
  model: continuous
  coefficients: experiment
  period_s: 0.5
estimator:
  enabled: true
  initial_radius: 0.01717        # the sphere of the conductor's volume (scenario.build.equivalent_sphere_radius): the controller models one sphere
  initial_conductivity: 5.8e7 # (choice) the material's conductivity: the material is known, the shape is not
  density: 8940.0            # (choice) the material's density
  batch_size: 25
  method: momentum
  use_prior: true
trajectory: !Square
  half_size: 0.05
  duration_s: 2400.0
simulation:
  duration_s: 2400.0
simulator_config:            # Drake's SimulatorConfig (pydrake.systems.analysis)
  integration_scheme: runge_kutta2  # (choice) exact here: the held forces make the planar motion piecewise quadratic (RK3 agrees to rounding; docs: Choices)
  max_step_size: 0.25        # (choice) s; the world's wrench is held for 0.25 s anyway
  use_error_control: false
