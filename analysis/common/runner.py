"""What every experiment script shares: the same command line (``experiment_parser``), and its
trials run through the sweep runner (``eddy_drake.runs.sweep``), so they are cached per trial,
resumable, and can run on Dask or Ray.

Every script takes ``--quick`` (a small version, minutes), ``--out DIR``, ``--workers N``,
``--executor local|dask|ray`` and ``--address``.  Without ``--out`` a run writes into a scratch
folder of the checkout (git-ignored): ``out/<script>/`` for a full run, ``out/<script>-quick/`` for a
``--quick`` one, so that no run overwrites the committed results unless ``--out`` names their folder
(``--out analysis/paper/results`` regenerates them).  The trials' result files go to ``OUT/sweeps/<script>/``; rerunning a script reuses the
trials already there (delete the folder to recompute), and a trial that another script of the same
``OUT`` has already run (the same key: resolved scenario, seed, function and arguments) is copied
from that script's folder instead of being run again.

Scripts whose trials all analyse one closed-loop run (Figs. 7 and 8: a landscape or 100 random
identification starts on one logged trial) run that trial through the runner too (``trial_logs``:
a one-trial sweep ``OUT/sweeps/<script>_trial/`` whose record carries the logs, so a rerun does
not simulate again) and their analysis trials read the logs with ``cached_logs``: from this
machine's cache (``$XDG_CACHE_HOME/eddy_drake/trial_logs/<key>.npz``, written by ``trial_logs``
with its key and digest, checked on load: a bad file is recomputed), else, on a worker that lacks
it (another machine), by running the trial once there.
"""

from __future__ import annotations

import argparse
import base64
import gc
import io
import json
import os
import re
import sys
import warnings
from pathlib import Path

import numpy as np

from analysis.common.results import ROOT
from eddy_drake.common import content_keys
from eddy_drake.common.atomic_io import atomic_save_npz
from eddy_drake.runs import sweep
from eddy_drake.runs.sweep_spec import Trial, trial_key
from eddy_drake.runs.trial_registry import function_path, register_path

__all__ = [
    "Trial",
    "add_arguments",
    "ERRORS",
    "closed_loop",
    "default_out",
    "experiment_parser",
    "module_trial",
    "print_table",
    "cached_logs",
    "run_in_tree",
    "run_trials",
    "scenario_trial",
    "scenario_trials",
    "summary_record",
    "sweep_folder",
    "trial_function",
    "trial_logs",
]
LOGGED_TRIAL = "analysis.common.runner:logged_trial"


def trial_function(module: str, name: str) -> str:
    """``"module:name"`` that any worker can import: the module's real name also when the script
    runs as ``python -m analysis.X`` (where ``__name__`` is ``"__main__"``, which a Dask or Ray
    worker would resolve to its own main module, and which would give other trial keys than the
    same trials run through ``eddy-drake reproduce``).  The function is registered as a trial
    function (``eddy_drake.runs.trial_registry``), so a spec expanded here may name it."""
    return register_path(function_path(module, name))


def run_in_tree(tree, code: str, *arguments: str, what: str = "run") -> str:
    """Runs ``python -c code arguments`` in another checkout ``tree`` (its code first on the path:
    the benchmarks' before/after comparisons); its standard output, or RuntimeError with the end
    of its error output."""
    import subprocess

    done = subprocess.run(
        [sys.executable, "-c", code, *arguments],
        env=dict(os.environ, PYTHONPATH=str(tree)),
        cwd=tree,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"{what} in {tree} failed:\n{done.stderr[-3000:]}")
    return done.stdout


def default_out(script: str | Path, quick: bool) -> Path:
    """Where a script writes without ``--out``: the scratch folder ``out/<script>/`` of the
    checkout, or ``out/<script>-quick/`` for a ``--quick`` run; never the committed ``results/``."""
    script = Path(script).resolve()
    return ROOT / "out" / (f"{script.stem}-quick" if quick else script.stem)


def _shown(value) -> str:
    if value is None:
        return "the scenario's"
    if isinstance(value, list | tuple):
        return " ".join(str(item) for item in value)
    return str(value)


class ExperimentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose defaults may depend on ``--quick``: ``--out`` (``default_out``
    of its script) and the options added by ``add_size``."""

    def __init__(self, script: str | Path, **kwargs):
        super().__init__(**kwargs)
        self.script = Path(script)
        self.sizes: dict[str, tuple] = {}

    def add_size(self, flag: str, quick, full, help: str, **kwargs) -> argparse.Action:
        """An option that sizes the run (a trial length, a count, what it covers): when not given,
        ``quick`` with ``--quick`` and ``full`` without (None: e.g. the scenario's own length).
        A number's type is the defaults' unless ``type`` or ``nargs`` is given."""
        example = quick if full is None else full
        if "type" not in kwargs and "nargs" not in kwargs and isinstance(example, int | float):
            kwargs["type"] = type(example)
        shown = f"default {_shown(full)}; with --quick {_shown(quick)}".replace("%", "%%")
        action = self.add_argument(flag, default=None, help=f"{help} ({shown})", **kwargs)
        self.sizes[action.dest] = (quick, full)
        return action

    def parse_known_args(self, args=None, namespace=None):
        namespace, extra = super().parse_known_args(args, namespace)
        quick = bool(getattr(namespace, "quick", False))
        if getattr(namespace, "out", False) is None:
            namespace.out = default_out(self.script, quick)
        for dest, (small, full) in self.sizes.items():
            if getattr(namespace, dest, None) is None:
                value = small if quick else full
                setattr(namespace, dest, list(value) if isinstance(value, list | tuple) else value)
        return namespace, extra


def experiment_parser(
    script: str | Path, doc: str, quick_help: str | None, executor: bool = True
) -> ExperimentParser:
    """The parser of an experiment script (``script``: its ``__file__``; ``doc``: its docstring,
    whose first paragraph is the description) with ``--quick`` (unless ``quick_help`` is None) and
    ``--out``, and, for scripts with trials, the executor flags."""
    parser = ExperimentParser(script, description=doc.splitlines()[0])
    if quick_help is not None:
        parser.add_argument("--quick", action="store_true", help=quick_help)
    add_arguments(parser, executor)
    return parser


def add_arguments(parser: ExperimentParser, executor: bool = True) -> None:
    """Adds ``--out`` (and, for scripts with trials, the executor flags)."""
    scratch = default_out(parser.script, quick=False).relative_to(ROOT)
    quick = default_out(parser.script, quick=True).relative_to(ROOT)
    committed = (Path(parser.script).resolve().parent / "results").relative_to(ROOT)
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"output folder (default the scratch folder {scratch}/, with --quick {quick}/; "
        f"--out {committed} regenerates the committed results)",
    )
    if executor:
        parser.add_argument("--workers", type=int, default=2, help="parallel trials (default 2)")
        parser.add_argument("--executor", default="local", choices=list(sweep.EXECUTORS))
        parser.add_argument("--address", default=None, help="a Dask scheduler or Ray cluster")


def print_table(columns: list[tuple[str, str]], rows) -> None:
    """Prints ``rows`` (each a sequence of values) as a table after a blank line: ``columns`` are
    (header, format spec), e.g. ("map", "8s") (text: the header left-aligned) or
    ("force ratio", "11.3g") (a number: the header right-aligned to the spec's width)."""

    def header(title: str, spec: str) -> str:
        if spec.endswith("s"):
            return f"{title:{spec}}"
        return f"{title:>{re.match(r'[0-9]*', spec).group()}s}"

    print("\n" + " ".join(header(title, spec) for title, spec in columns))
    for row in rows:
        print(" ".join(f"{value:{spec}}" for value, (_, spec) in zip(row, columns, strict=True)))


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
    # The other scripts' sweeps in this OUT: their trials of the same key are copied, not rerun.
    siblings = sorted(p for p in folder.parent.glob("*") if p.is_dir() and p != folder)
    try:
        return sweep.results(
            trials,
            folder,
            executor=getattr(args, "executor", "local"),
            workers=getattr(args, "workers", 1),
            address=getattr(args, "address", None),
            description=name,
            spec={"name": name, "report": report} if report else None,
            reuse_from=siblings,
        )
    except sweep.SweepInterrupted:
        print(f"{name}: interrupted; finished trials are in {folder}, rerun to resume", flush=True)
        raise SystemExit(130) from None


def encode_arrays(arrays: dict) -> str:
    """Arrays as text for a JSON record: a compressed ``.npz``, base64 (exact, NaN-safe)."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def decode_arrays(text: str) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(base64.b64decode(text))) as data:
        return {name: data[name] for name in data.files}


def log_cache_folder() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "eddy_drake" / "trial_logs"


def logs_key(scenario) -> str:
    """The key of ``scenario``'s logged trial (the runner's key of a ``logged_trial`` trial)."""
    from pydrake.common.yaml import yaml_dump_typed

    return trial_key(yaml_dump_typed(scenario), scenario.simulation.seed, LOGGED_TRIAL, {})


#: The errors a trial's record carries from ``eddy_drake.runs.summary.summarize``'s summary.
ERRORS = ("mean_position_error_m", "max_position_error_m", "mean_orientation_error_rad")


def summary_record(summary: dict, fields: tuple[str, ...] = ERRORS) -> dict:
    """The standard trial summary: whether the trial completed (else why not), its end time and
    ``fields`` of ``summarize``'s summary."""
    record = {
        "completed": summary["completed"],
        "failure_reason": summary["failure_reason"],
        "end_time_s": summary["duration_s"],
    }
    return record | {field: summary[field] for field in fields}


def closed_loop(scenario):
    """``(run, logs)``: one closed-loop simulation of ``scenario`` and its logs (a trial function's
    first step; the run holds the diagram, so a trial drops it before it returns)."""
    from eddy_drake.diagrams.simulation import run_simulation
    from eddy_drake.runs.summary import collect_logs

    run = run_simulation(scenario)
    return run, collect_logs(run)


def module_trial(
    module: str, scenario: str, overrides: str, seed: int, labels: dict, kwargs: dict | None = None
) -> Trial:
    """The Trial of ``module``'s ``run_trial`` on the base scenario file ``scenario`` with the YAML
    text ``overrides`` (any worker can import the function: ``trial_function``)."""
    function = trial_function(module, "run_trial")
    return Trial(
        scenario, overrides, seed=seed, function=function, kwargs=kwargs or {}, labels=labels
    )


def scenario_trials(
    name: str,
    module: str,
    jobs: list[dict],
    args: argparse.Namespace,
    scenario: str | None = None,
    labels: tuple[str, ...] = (),
    kwargs=None,
    report: dict | None = None,
) -> list[dict]:
    """``run_trials`` of one trial of ``module``'s ``run_trial`` per job, a dict with the trial's
    ``"seed"``, its ``"overrides"`` of the base scenario file (YAML text, or a mapping written as
    JSON) and, unless ``scenario`` names the base for all, its ``"scenario"``; ``labels`` are the
    job's keys that label the trial, ``kwargs(job)`` the trial function's keyword arguments."""
    trials = []
    for job in jobs:
        overrides = job["overrides"]
        trials.append(
            module_trial(
                module,
                job["scenario"] if scenario is None else scenario,
                overrides if isinstance(overrides, str) else json.dumps(overrides),
                job["seed"],
                {key: job[key] for key in labels},
                None if kwargs is None else kwargs(job),
            )
        )
    return run_trials(name, trials, args, report)


def _simulate_logs(scenario):
    from eddy_drake.runs.files import _json_safe
    from eddy_drake.runs.summary import summarize

    # The FITPACK smoothing of the tracker warns when a window is nearly a straight line; that
    # is expected on slow motion.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        run, logs = closed_loop(scenario)
    summary = _json_safe(summarize(scenario, run, logs))
    summary["simulated_s"] = float(run.end_time)
    wall = run.wall_time_s
    del run
    gc.collect()  # Drake objects are invisible to the GC's heuristics
    return logs, summary, wall


def logged_trial(scenario) -> dict:
    """Trial function: the closed-loop trial's logs (``encode_arrays``) and its summary."""
    logs, summary, wall = _simulate_logs(scenario)
    return {"logs": encode_arrays(logs), "summary": summary, "timing": {"trial_wall_s": wall}}


def scenario_trial(base: str, scenario) -> Trial:
    """A Trial that resolves to ``scenario`` exactly: its whole typed YAML as the override of the
    base scenario file ``base`` (so a script's own scenario builder stays as it is)."""
    from pydrake.common.yaml import yaml_dump_typed

    return Trial(base, yaml_dump_typed(scenario), seed=int(scenario.simulation.seed))


def trial_logs(name: str, trial: Trial, args: argparse.Namespace) -> tuple[dict, dict]:
    """(logs, summary) of one closed-loop trial run through the runner as the sweep
    ``OUT/sweeps/<name>_trial/`` (a rerun reuses it), also put in this machine's log cache for
    the analysis trials (``cached_logs``).  ``trial.function`` is set to ``logged_trial``."""
    trial = Trial(trial.scenario, trial.overrides, trial.seed, LOGGED_TRIAL, {}, trial.labels)
    (record,) = run_trials(f"{name}_trial", [trial], args)
    logs = decode_arrays(record["logs"])
    key = logs_key(trial.resolve()[0])
    path = log_cache_folder() / f"{key}.npz"
    if _cached_arrays(path, key) is None:
        _save_logs(path, logs, key)
    return logs, record["summary"]


def _save_logs(path: Path, logs: dict, key: str) -> None:
    """Caches ``logs`` sealed with their key and digest (``content_keys.seal_arrays``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save_npz(path, **content_keys.seal_arrays(logs, key))


def _cached_arrays(path: Path, key: str) -> dict | None:
    """The cached logs of ``key`` at ``path`` if the file is there and checks (key and digest),
    else None (a bad file is named in a warning and will be replaced)."""
    if not path.exists():
        return None
    arrays, problem = content_keys.read_sealed_npz(path, key)
    if problem is not None:
        warnings.warn(f"trial log cache {path}: {problem}; recomputing it", stacklevel=3)
        return None
    return {
        name: value
        for name, value in arrays.items()
        if name not in (content_keys.KEY_FIELD, content_keys.DIGEST_FIELD)
    }


_LOGS: dict[str, dict] = {}


def cached_logs(scenario) -> dict[str, np.ndarray]:
    """For an analysis trial function: ``scenario``'s logs from this machine's cache (kept in
    the process for the next trials), or simulated once here if the cache lacks them."""
    key = logs_key(scenario)
    logs = _LOGS.get(key)
    if logs is None:
        path = log_cache_folder() / f"{key}.npz"
        logs = _cached_arrays(path, key)
        if logs is None:
            logs, _, _ = _simulate_logs(scenario)
            _save_logs(path, logs, key)
        _LOGS.clear()  # one trial's logs at a time (they are MBs)
        _LOGS[key] = logs
    return logs
