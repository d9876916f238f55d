"""Analysis scripts: one per paper experiment (PNG + JSON in analysis/results/), and benchmarks.

Run from the repository root, e.g. ``python -m analysis.fig3_continuous_model``.
"""
