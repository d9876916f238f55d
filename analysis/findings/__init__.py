"""The findings against the paper, one module per group of sections, each a ``findings(results_dir)``
that ``results_against_paper`` renders into the docs page."""
