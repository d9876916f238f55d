"""Benchmarks: they time the machine, not the method (not run by ``reproduce``); results in
``results/``."""
