"""Pure-numpy core of eddy_drake: physics, solvers, identification, trajectories, configs.

Nothing here imports `systems` or `diagrams`.
"""
