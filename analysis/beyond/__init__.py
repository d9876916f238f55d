"""Experiments beyond the paper (detumbling, superposition, placement, authority, the near
field, faults, the exact and FEM world's validation); results in ``results/``."""
