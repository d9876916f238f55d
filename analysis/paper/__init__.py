"""The paper's experiments: one script per figure or table, results in ``results/``."""
