# An aluminium L-bracket given as a mesh file (not one of the paper's objects) on the §5.5 square:
# the world is its FEM response (eddy_drake.physics.fem, the mesh sewn into a solid), the
# controller one adaptive sphere.  The bracket is written by analysis/beyond/make_bracket_mesh.py.
name: mesh_bracket_tank
dof: 3
object:
  shape: !Mesh
    file: ../meshes/bracket.stl  # relative to this file; 45 + 30 mm legs, a 6 mm bend, 30 mm wide, 4 mm thick (choice)
    scale: 1.0               # the file is in metres
    material: aluminum       # 2.5e7 S/m, 2700 kg/m^3 (choice: a bracket's usual alloy)
  in_raft: true
  truth_model: exact         # the bracket by its FEM response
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
  initial_radius: 0.01342        # the sphere of the conductor's volume (scenario.build.equivalent_sphere_radius): the controller models one sphere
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
