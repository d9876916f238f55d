"""What every experiment script shares: the same command-line flags, and its trials run through the
sweep runner (``diagrams.sweep``), so they are cached per trial, resumable, and can run on Dask or Ray.

Every script takes ``--quick`` (a small version, minutes), ``--out DIR`` (default: this package's
``results/``, wherever it is run from), ``--workers N``, ``--executor local|dask|ray`` and
``--address``.  The trials' result files go to ``OUT/sweeps/<script>/``; rerunning a script reuses the
trials already there (delete the folder to recompute).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from diagrams import sweep
from eddy_drake.sweep_spec import Trial

DEFAULT_OUT = Path(__file__).resolve().parent / "results"

__all__ = ["DEFAULT_OUT", "Trial", "add_arguments", "run_trials", "sweep_folder", "trial_function"]


def trial_function(module: str, name: str) -> str:
    """``"module:name"`` that any worker can import: the module's real name also when the script
    runs as ``python -m analysis.X`` (where ``__name__`` is ``"__main__"``, which a Dask or Ray
    worker would resolve to its own main module, and which would give other trial keys than the
    same trials run through ``eddy-drake reproduce``)."""
    if module == "__main__":
        spec = getattr(sys.modules.get("__main__"), "__spec__", None)
        if spec is not None and spec.name:
            module = spec.name
    return f"{module}:{name}"


def add_arguments(parser: argparse.ArgumentParser, quick_help: str, executor: bool = True) -> None:
    """Adds ``--quick`` and ``--out`` (and, for scripts with trials, the executor flags)."""
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})"
    )
    if executor:
        parser.add_argument("--workers", type=int, default=2, help="parallel trials (default 2)")
        parser.add_argument("--executor", default="local", choices=list(sweep.EXECUTORS))
        parser.add_argument("--address", default=None, help="a Dask scheduler or Ray cluster")


def sweep_folder(out: Path, name: str) -> Path:
    return Path(out) / "sweeps" / name


def run_trials(
    name: str, trials: list[Trial], args: argparse.Namespace, report: dict | None = None
) -> list[dict]:
    """The trials' ``labels | result`` in order, computed (or reused) through the sweep runner.

    ``report`` ({"by": [labels], "metrics": [fields]}) is what ``eddy-drake sweep OUT/sweeps/NAME
    --report`` tabulates, e.g. while a long run is under way.
    """
    folder = sweep_folder(args.out, name)
    try:
        return sweep.results(
            trials,
            folder,
            executor=getattr(args, "executor", "local"),
            workers=getattr(args, "workers", 1),
            address=getattr(args, "address", None),
            description=name,
            spec={"name": name, "report": report} if report else None,
        )
    except sweep.SweepInterrupted:
        print(f"{name}: interrupted; finished trials are in {folder}, rerun to resume", flush=True)
        raise SystemExit(130) from None
