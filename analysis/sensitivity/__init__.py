"""Sensitivity studies: how the results move with the choices the paper leaves open; results
in ``results/``."""
