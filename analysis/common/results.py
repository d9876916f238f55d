"""The results files: where the committed ones live, and how a script writes its JSON.

Each folder of experiments keeps its committed results beside it (``analysis/paper/results/``,
``analysis/beyond/results/``, ...); a run with ``--out DIR`` (e.g. ``eddy-drake reproduce``) writes
every script's files flat into ``DIR``.  A results folder is therefore either ``ANALYSIS`` (the
committed tree: a file is looked up in ``analysis/*/results/``) or any other folder (flat).
"""

from __future__ import annotations

import json
from pathlib import Path

from eddy_drake.common.atomic_io import atomic_write_text

#: The analysis/ folder, and the checkout holding it.
ANALYSIS = Path(__file__).resolve().parents[1]
ROOT = ANALYSIS.parent
#: The folders of experiments, each with its committed ``results/``.
FOLDERS = ("paper", "beyond", "sensitivity", "findings", "benchmarks")

__all__ = [
    "ANALYSIS",
    "FOLDERS",
    "ROOT",
    "committed_path",
    "compact",
    "is_committed",
    "output_folder",
    "result_path",
    "write_json",
    "write_outputs",
]


def compact(value):
    """``value`` with every float rounded to 5 significant digits, through dicts, lists, tuples:
    it keeps the results JSON files small."""
    if isinstance(value, float):
        return float(f"{value:.5g}")
    if isinstance(value, dict):
        return {key: compact(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [compact(item) for item in value]
    return value


def committed_path(name: str) -> Path:
    """The committed results file ``name`` (e.g. ``"fig7_loss_landscape.json"`` or
    ``"earlier_world/faults.json"``) in whichever folder's ``results/`` holds it; a name that none
    holds is placed in ``analysis/results/`` (where it does not exist either)."""
    for folder in FOLDERS:
        path = ANALYSIS / folder / "results" / name
        if path.exists():
            return path
    return ANALYSIS / "results" / name


def is_committed(results_dir: Path) -> bool:
    return Path(results_dir).resolve() == ANALYSIS


def result_path(results_dir: Path, name: str) -> Path:
    """The file ``name`` of a results folder: committed (``ANALYSIS``) or flat (any other)."""
    return committed_path(name) if is_committed(results_dir) else Path(results_dir) / name


def output_folder(out) -> Path:
    """The output folder ``out``, made if missing."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_json(
    path: Path, payload, *, rounded: bool = False, indent: int | None = None, strict: bool = False
) -> Path:
    """Writes ``payload`` (``compact``-ed if ``rounded``) as JSON to ``path`` atomically, one line
    unless ``indent``; ``strict``: NaN and Inf raise instead of being written as such."""
    value = compact(payload) if rounded else payload
    text = json.dumps(value, indent=indent, allow_nan=not strict) + "\n"
    atomic_write_text(output_folder(Path(path).parent) / Path(path).name, text)
    return Path(path)


def write_outputs(out, name: str, record, plot=None, **json_options):
    """Writes ``record`` to ``OUT/NAME.json`` (``write_json`` with ``json_options``) and, given
    ``plot``, the figure ``plot(OUT/NAME.png)``; says what it wrote and returns ``record``."""
    path = write_json(Path(out) / f"{name}.json", record, **json_options)
    if plot is not None:
        plot(Path(out) / f"{name}.png")
    print(f"wrote {path}" + (f" and {name}.png" if plot is not None else ""), flush=True)
    return record
