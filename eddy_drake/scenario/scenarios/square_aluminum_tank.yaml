# §5.5: an aluminium sphere (r = 0.02 m) on the same square, adaptive inverse-dynamics control with the
# prior, initialised as in the paper: r = 0.01 m, sigma and density of copper (even for aluminium).
name: square_aluminum_tank
dof: 3
object:
  shape: !Sphere
    material: aluminum   # 2.5e7 S/m (6061), 2700 kg/m^3
    radius: 0.02
  in_raft: true
  truth_model: exact     # the multipole solution of the sphere (eddy_drake.physics.exact); the controller keeps Table 1
sources:
  layout: !TankCorners
    half_spacing: 0.10
    depth: -0.08
controller:
  policy: inverse_dynamics
  model: continuous
  coefficients: experiment
  period_s: 0.5
estimator:
  enabled: true
  initial_radius: 0.01
  initial_conductivity: 5.8e7
  density: 8940.0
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
