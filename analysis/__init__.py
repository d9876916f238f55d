"""Analysis scripts: one per paper experiment (PNG + JSON in analysis/results/), and benchmarks.

Run from any directory, e.g. ``python -m analysis.fig3_continuous_model``; every script takes
``--quick`` and ``--out DIR`` (``analysis.experiment``), and ``eddy-drake reproduce`` runs them all.
"""
