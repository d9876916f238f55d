# A thin-walled hollow aluminium sphere (b = 25 mm, 2 mm wall: thin like the paper's box walls) on the
# §5.5 square, adaptive inverse-dynamics control with the prior from the sphere of its metal volume:
# the world is the shell's closed form (eddy_drake.physics.exact, no FEM), the controller one solid
# sphere that adapts (r, sigma).
name: square_hollow_sphere_tank
dof: 3
object:
  shape: !Sphere
    material: aluminum   # 2.5e7 S/m (6061), 2700 kg/m^3
    radius: 0.025        # (choice) m, outer
    inner_radius: 0.023  # (choice) m: a 2 mm wall, t / delta ~ 0.1 at 15 Hz
  in_raft: true
  truth_model: exact     # the hollow sphere's multipole solution (eddy_drake.physics.exact)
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
  initial_radius: 0.01512      # the sphere of the shell's metal volume (scenario.build.equivalent_sphere_radius)
  initial_conductivity: 2.5e7  # (choice) the material's: the material is known, the shape is not
  density: 2700.0              # (choice) the material's density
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
