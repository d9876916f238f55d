# A five-sided aluminium box (a cup, open at +z; smaller than the §5.7 box) on the §5.5 square: the
# world is its FEM response (eddy_drake.physics.fem), the controller one adaptive sphere.  The body
# origin is the outer box's centre; the centre of mass lies below it (the floor).
name: square_open_box_tank
dof: 3
object:
  shape: !OpenBox
    size: [0.06, 0.06, 0.03] # (choice) m, outer
    wall_thickness: 0.002    # (choice) m
    material: aluminum       # 2.5e7 S/m (6061), 2700 kg/m^3
  in_raft: true
  truth_model: exact         # the box by its FEM response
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
  initial_radius: 0.01689        # the sphere of the conductor's volume (scenario.build.equivalent_sphere_radius): the controller models one sphere
  initial_conductivity: 2.5e7 # (choice) the material's conductivity: the material is known, the shape is not
  density: 2700.0            # (choice) the material's density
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
