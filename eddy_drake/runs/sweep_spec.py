"""Sweeps as data: a small YAML spec expands to a list of trials; each trial has a content key.

A trial is (base scenario, one YAML override text, seed, trial function, its keyword arguments,
labels).  The override is merged onto the scenario exactly as ``--scenario-text`` is
(``loading.load_scenario``), so a sweep works with whatever the scenario schema is; the seed is merged
last as ``simulation.seed``.  A trial's key is a hash of the *resolved* scenario (the typed scenario
dumped back to YAML, so two spellings of the same scenario share a key), the seed, the function and
its arguments, floats rounded to 12 significant digits so that the key is the same on every machine;
labels (what the trial is called in a table) are not part of it.

Spec (YAML; every block but ``scenario`` optional)::

    name: models_on_the_square
    scenario: square_copper_tank        # a shipped name, or a path (relative to the spec's folder)
    scenario_text: |                    # merged onto every trial first
      simulation: {duration_s: 300}
    seeds: 3                            # 0, 1, 2; or an explicit list [0, 4, 7]
    grid:                               # Cartesian product over dotted scenario fields
      controller.model: [continuous, discrete]
    random:                             # independent draws from one seeded generator
      draws: 20
      seed: 1
      fields:
        trajectory.initial_position: {uniform: [[-0.02, -0.02, -0.02], [0.02, 0.02, 0.02]]}
        trajectory.initial_rotation_vector: {rotation: uniform}   # uniform on SO(3)
        object.shape.radius: {log_uniform: [0.01, 0.03]}
        sources.layout.count: {choice: [2, 4]}
        controller.force_weight: {normal: [1.0, 0.1]}
    trial: eddy_drake.runs.sweep:summary_trial  # module:function(scenario, **trial_kwargs) -> dict
    trial_kwargs: {}
    report: {by: [controller.model], metrics: [mean_position_error_m]}

Trials are ordered grid point x draw x seed.  Pure data: no Drake system is built here.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump, yaml_dump_typed, yaml_load

from eddy_drake.common import content_keys
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import ScenarioError

DEFAULT_TRIAL = "eddy_drake.runs.sweep:summary_trial"
SPEC_FIELDS = {
    "name",
    "scenario",
    "scenario_text",
    "seeds",
    "grid",
    "random",
    "trial",
    "trial_kwargs",
    "report",
}
DISTRIBUTIONS = ("uniform", "log_uniform", "normal", "choice", "rotation")


class SpecError(ScenarioError):
    """A sweep spec that cannot be expanded; the message names the field."""


@dataclass
class Trial:
    """One run: ``function(load_scenario(scenario, scenario_text=resolved_text()), **kwargs)``."""

    scenario: str
    overrides: str = ""
    seed: int = 0
    function: str = DEFAULT_TRIAL
    kwargs: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)

    def override_text(self) -> str:
        """The one YAML text merged onto the base: the overrides, then ``simulation.seed``."""
        return merge_texts(self.overrides, {"simulation": {"seed": int(self.seed)}})

    def resolve(self):
        """(typed scenario, its canonical YAML).  Raises ScenarioError naming the bad field."""
        scenario = load_scenario(self.scenario, scenario_text=self.override_text())
        return scenario, yaml_dump_typed(scenario)

    def key(self, resolved_yaml: str | None = None) -> str:
        if resolved_yaml is None:
            resolved_yaml = self.resolve()[1]
        return trial_key(resolved_yaml, self.seed, self.function, self.kwargs)

    def as_dict(self) -> dict:
        return {
            "scenario": self.scenario,
            "overrides": self.overrides,
            "seed": int(self.seed),
            "function": self.function,
            "kwargs": self.kwargs,
            "labels": self.labels,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Trial:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})


def trial_key(resolved_yaml: str, seed: int, function: str, kwargs: dict) -> str:
    """A short content hash (20 hex digits) of what determines a trial's result.

    Its floats are rounded first (``content_keys``): a value computed on the way into an override
    (a random rotation's vector, a pose from trigonometry) may differ in its last bits between
    machines, its key does not; a float of at most 12 significant digits keeps the key it had.
    """
    payload = json.dumps(
        {
            "scenario": content_keys.key_text(resolved_yaml),
            "seed": int(seed),
            "function": function,
            "kwargs": content_keys.key_data(kwargs),
        },
        sort_keys=True,
        default=_jsonable,
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {value!r}")


# --- YAML override texts ---------------------------------------------------------------------


def _load_mapping(text_or_mapping, where: str) -> dict:
    if isinstance(text_or_mapping, dict):
        return copy.deepcopy(text_or_mapping)
    if not text_or_mapping or not str(text_or_mapping).strip():
        return {}
    try:
        data = yaml_load(data=text_or_mapping, private=True)
    except Exception as error:  # yaml's own errors are many classes
        raise SpecError(f"{where}: not valid YAML ({str(error).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise SpecError(f"{where}: expected a YAML mapping, got {data!r}")
    return data


def deep_merge(base: dict, override: dict) -> dict:
    """``override`` merged into a copy of ``base``: mappings recursively, anything else replaced.

    A mapping whose variant tag (``_tag``, from a YAML ``!Tag``) differs replaces the old one whole.
    """
    result = copy.deepcopy(base)
    for key, value in override.items():
        old = result.get(key)
        if (
            isinstance(old, dict)
            and isinstance(value, dict)
            and old.get("_tag") == value.get("_tag", old.get("_tag"))
        ):
            result[key] = deep_merge(old, value)
        else:
            result[key] = copy.deepcopy(value)
    return result


def merge_texts(*parts) -> str:
    """Merges YAML texts / mappings in order into one YAML text (tags preserved)."""
    merged: dict = {}
    for k, part in enumerate(parts):
        merged = deep_merge(merged, _load_mapping(part, f"override {k}"))
    return yaml_dump(merged) if merged else ""


def dotted(path: str, value) -> dict:
    """``dotted("controller.model", "wrench")`` -> ``{"controller": {"model": "wrench"}}``."""
    keys = path.split(".")
    if not all(keys):
        raise SpecError(f"{path!r}: a dotted scenario field such as controller.model")
    result = value
    for key in reversed(keys):
        result = {key: result}
    return result


# --- spec expansion --------------------------------------------------------------------------


def load_spec(path: str | Path) -> dict:
    """Reads a spec file; relative scenario paths are taken from the spec's folder."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise SpecError(f"sweep spec: cannot read {str(path)!r} ({error.strerror})") from None
    spec = _load_mapping(text, str(path))
    scenario = spec.get("scenario")
    if isinstance(scenario, str) and not Path(scenario).is_absolute():
        candidate = path.parent / scenario
        if candidate.exists():
            spec["scenario"] = str(candidate.resolve())
    return spec


def _seeds(spec: dict) -> list[int]:
    seeds = spec.get("seeds", 1)
    if isinstance(seeds, bool):
        raise SpecError(f"seeds: expected a count or a list of integers, got {seeds!r}")
    if isinstance(seeds, int):
        if seeds < 1:
            raise SpecError(f"seeds: must be >= 1 (got {seeds})")
        return list(range(seeds))
    if isinstance(seeds, list) and seeds and all(isinstance(s, int) for s in seeds):
        return [int(s) for s in seeds]
    raise SpecError(f"seeds: expected a count or a list of integers, got {seeds!r}")


def _grid(spec: dict) -> list[dict]:
    grid = spec.get("grid") or {}
    if not isinstance(grid, dict):
        raise SpecError(f"grid: expected a mapping of field: [values], got {grid!r}")
    axes = []
    for path, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SpecError(f"grid.{path}: expected a non-empty list of values, got {values!r}")
        dotted(path, None)
        axes.append([(path, v) for v in values])
    return [dict(point) for point in itertools.product(*axes)]


def _draw(rng: np.random.Generator, where: str, distribution):
    if not isinstance(distribution, dict) or len(distribution) != 1:
        raise SpecError(f"{where}: expected one of {list(DISTRIBUTIONS)}: ARGS")
    ((kind, args),) = distribution.items()
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise SpecError(f"{where}.choice: expected a non-empty list")
        return copy.deepcopy(args[int(rng.integers(len(args)))])
    if kind == "rotation":
        if args != "uniform":
            raise SpecError(f"{where}.rotation: only 'uniform' (on SO(3))")
        from scipy.spatial.transform import Rotation

        return [float(v) for v in Rotation.random(random_state=rng).as_rotvec()]
    if kind not in ("uniform", "log_uniform", "normal"):
        raise SpecError(f"{where}: unknown distribution {kind!r} (known: {list(DISTRIBUTIONS)})")
    if not isinstance(args, list) or len(args) != 2:
        raise SpecError(f"{where}.{kind}: expected [low, high] (normal: [mean, std])")
    try:
        a, b = (np.asarray(v, dtype=float) for v in args)
    except (TypeError, ValueError):
        raise SpecError(f"{where}.{kind}: expected numbers, got {args!r}") from None
    if a.shape != b.shape:
        raise SpecError(f"{where}.{kind}: the two bounds differ in shape")
    if kind == "uniform":
        if np.any(b < a):
            raise SpecError(f"{where}.uniform: high < low")
        value = rng.uniform(a, b)
    elif kind == "log_uniform":
        if np.any(a <= 0) or np.any(b < a):
            raise SpecError(f"{where}.log_uniform: needs 0 < low <= high")
        value = np.exp(rng.uniform(np.log(a), np.log(b)))
    else:
        if np.any(b < 0):
            raise SpecError(f"{where}.normal: std < 0")
        value = rng.normal(a, b)
    # 12 significant digits: the YAML text round-trips and the key does not depend on repr noise.
    rounded = np.vectorize(lambda v: float(f"{v:.12g}"))(value)
    return rounded.tolist() if rounded.ndim else float(rounded)


def _random(spec: dict) -> list[dict]:
    block = spec.get("random")
    if not block:
        return [{}]
    if not isinstance(block, dict):
        raise SpecError("random: expected {draws: N, seed: S, fields: {...}}")
    unknown = set(block) - {"draws", "seed", "fields"}
    if unknown:
        raise SpecError(f"random.{sorted(unknown)[0]}: unknown field (known: draws, seed, fields)")
    draws = block.get("draws")
    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise SpecError(f"random.draws: expected an integer >= 1, got {draws!r}")
    seed = block.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise SpecError(f"random.seed: expected an integer, got {seed!r}")
    fields = block.get("fields") or {}
    if not isinstance(fields, dict) or not fields:
        raise SpecError("random.fields: expected a mapping of field: {distribution: args}")
    rng = np.random.default_rng(seed)
    return [
        {path: _draw(rng, f"random.fields.{path}", dist) for path, dist in fields.items()}
        for _ in range(draws)
    ]


def expand(spec: dict) -> list[Trial]:
    """The trials of a spec, grid point x draw x seed.  Raises SpecError naming the bad field."""
    if not isinstance(spec, dict):
        raise SpecError("sweep spec: expected a YAML mapping")
    unknown = set(spec) - SPEC_FIELDS
    if unknown:
        raise SpecError(f"{sorted(unknown)[0]}: unknown field (known: {sorted(SPEC_FIELDS)})")
    scenario = spec.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise SpecError("scenario: expected a shipped scenario name or a path")
    function = spec.get("trial", DEFAULT_TRIAL)
    if not isinstance(function, str) or ":" not in function:
        raise SpecError(f"trial: expected 'module:function', got {function!r}")
    kwargs = spec.get("trial_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise SpecError("trial_kwargs: expected a mapping")
    base = _load_mapping(spec.get("scenario_text") or "", "scenario_text")
    trials = []
    for point in _grid(spec):
        for k, draw in enumerate(_random(spec)):
            labels = dict(point) | dict(draw)
            if spec.get("random"):
                labels["draw"] = k
            text = merge_texts(base, *(dotted(p, v) for p, v in labels.items() if p != "draw"))
            for seed in _seeds(spec):
                trials.append(
                    Trial(scenario, text, seed, function, kwargs, labels | {"seed": seed})
                )
    return trials


# --- aggregation -----------------------------------------------------------------------------


def flatten(data, prefix: str = "") -> dict:
    """Scalars of a nested result as ``{"a.b": value}`` (lists of numbers are skipped)."""
    out = {}
    if isinstance(data, dict):
        for key, value in data.items():
            out.update(flatten(value, f"{prefix}{key}."))
    elif isinstance(data, (bool, int, float, str)) or data is None:
        out[prefix[:-1]] = data
    return out


def _label_text(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "[" + ", ".join(_label_text(v) for v in value) + "]"
    return str(value)


def default_by(records: list[dict], spec: dict | None = None) -> list[str]:
    """The report's groups: the spec's ``report.by``, else its grid fields (random draws and seeds
    are samples of a group), else every label but the seed and the draw index."""
    if spec:
        by = (spec.get("report") or {}).get("by")
        if by is not None:
            return list(by)
        return list((spec.get("grid") or {}).keys())
    return sorted({k for r in records for k in r.get("labels", {})} - {"seed", "draw"})


def aggregate(records: list[dict], by: list[str] | None = None, metrics=None) -> list[dict]:
    """Groups ``records`` ({"labels", "result", "error"}) by label values; per group the count,
    failures, and mean / std / min / max of every numeric result field (or only ``metrics``).

    ``by`` defaults to every label except the seed and the draw index.
    """
    if by is None:
        by = default_by(records)
    groups: dict[tuple, list[dict]] = {}
    for record in records:
        labels = record.get("labels", {})
        groups.setdefault(tuple(_label_text(labels.get(k)) for k in by), []).append(record)
    rows = []
    for values, members in groups.items():
        done = [m for m in members if m.get("error") is None and m.get("result") is not None]
        row = dict(zip(by, values, strict=True))
        row["trials"] = len(members)
        row["failed"] = len(members) - len(done)
        flat = [flatten(m["result"]) for m in done]
        names = metrics or sorted(
            {
                k
                for f in flat
                for k, v in f.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool)
            }
        )
        for name in names:
            numbers = [
                float(f[name])
                for f in flat
                if isinstance(f.get(name), (int, float)) and f.get(name) is not None
            ]
            numbers = [v for v in numbers if math.isfinite(v)]
            if numbers:
                row[f"{name}.mean"] = float(np.mean(numbers))
                row[f"{name}.std"] = float(np.std(numbers))
                row[f"{name}.min"] = float(np.min(numbers))
                row[f"{name}.max"] = float(np.max(numbers))
        rows.append(row)
    return rows
