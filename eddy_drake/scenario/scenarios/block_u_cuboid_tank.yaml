# Figs. 1 and 20: a copper cuboid (nonspherical: the simulated world is the solid block by its FEM
# response, the controller one adaptive sphere) traces the block U at a fixed heading.
name: block_u_cuboid_tank
dof: 3
object:
  shape: !Box
    material: copper
    size: [0.03, 0.03, 0.03] # (choice) a 30 mm copper cube
    spheres_per_side: 2
  in_raft: true
  truth_model: exact     # the solid 30 mm copper block by its FEM response (eddy_drake.physics.fem); the controller keeps one adaptive sphere
controller:
  policy: inverse_dynamics
  period_s: 0.5
estimator:
  enabled: true
  initial_radius: 0.01
  initial_conductivity: 5.8e7
  density: 8940.0
  use_prior: true
trajectory: !BlockU
  scale: 0.05                # (choice) letter half-width
  duration_s: 4320.0         # 72 min, Fig. 1
simulation:
  duration_s: 4320.0
simulator_config:            # Drake's SimulatorConfig (pydrake.systems.analysis)
  integration_scheme: runge_kutta2  # (choice) exact here: the held forces make the planar motion piecewise quadratic (RK3 agrees to rounding; docs: Choices)
  max_step_size: 0.25        # (choice) s; the world's wrench is held for 0.25 s anyway
  use_error_control: false
