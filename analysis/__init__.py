"""The experiments and benchmarks, outside the installed package (which never imports them).

- ``paper/``: the paper's figures and tables, one script each (Figs. 3, 6-9, 13, 14, 21, Table 1).
- ``beyond/``: what the paper proposes or leaves out: detumbling, superposition, placement,
  authority, the near field, faults, the exact and FEM world's validation.
- ``sensitivity/``: how the results move with the unstated choices (world, model set, tracker
  window, time scaling, identifiability, the frame loop).
- ``findings/``: the rows of the docs page "Results against the paper", read from the JSON.
- ``benchmarks/``: timings of the machine, not results of the method.
- ``common/``: the shared runner (command line, trials through the sweep runner, JSON, figures,
  the findings' helpers).

Each folder keeps its committed results in its ``results/``.  Run a script from the checkout root,
e.g. ``python -m analysis.paper.fig3_continuous_model [--quick] [--out DIR]`` (without ``--out`` a
run writes to the scratch folder ``out/<script>/``, ``out/<script>-quick/`` with ``--quick``: only
``--out analysis/paper/results`` writes over the committed results); ``eddy-drake reproduce --out
DIR`` runs every experiment (``analysis.reproduce``).
"""
