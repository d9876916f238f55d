# Two aluminium bars stacked face to face, the upper one turned 60 degrees about z (an assembly with a
# rotated part; the touching bars conduct into each other), on the §5.5 square: the world is the
# union's FEM response (eddy_drake.physics.fem), the controller one adaptive sphere.  The body's
# inertia has products (its principal axes are turned 30 degrees).
name: square_crossed_bars_tank
dof: 3
object:
  shape: !Assembly
    parts:
      - shape: !Box
          size: [0.06, 0.015, 0.0075]  # (choice) m, a bar
          material: aluminum           # 2.5e7 S/m (6061), 2700 kg/m^3
        offset: [0.0, 0.0, -0.00375]   # below the body's x-y plane
      - shape: !Box
          size: [0.06, 0.015, 0.0075]
          material: aluminum
        offset: [0.0, 0.0, 0.00375]    # on top of the first bar, touching it
        rpy_deg: [0.0, 0.0, 60.0]      # (choice) turned about z
  in_raft: true
  truth_model: exact         # the union by its FEM response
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
  initial_radius: 0.01477        # the sphere of the conductor's volume (scenario.build.equivalent_sphere_radius): the controller models one sphere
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
