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
    trial: summary_trial                # a registered trial function (runs.trial_registry)
    trial_kwargs: {}
    report: {by: [controller.model], metrics: [mean_position_error_m]}

Trials are ordered grid point x draw x seed.  Pure data: no Drake system is built here.

A spec is checked whole before it expands (``check_spec``), each error a ``SpecError`` naming the
field: it is read as scenarios are (``bounded_yaml``: a size limit, no duplicate keys, strict
numbers), its distributions' bounds are finite, seeds are integers in the scenario's seed range,
``report`` is a mapping of field lists, ``trial`` a registered trial function (never an arbitrary
``module:function``), and the trials number at most ``MAX_TRIALS``.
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
from pydrake.common.yaml import yaml_dump, yaml_dump_typed

from eddy_drake.common import content_keys
from eddy_drake.runs.trial_registry import trial_path
from eddy_drake.scenario.bounded_yaml import load_text, read_text_file, shown, shown_key
from eddy_drake.scenario.loading import load_scenario
from eddy_drake.scenario.schema import SEED_RANGE, ScenarioError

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
#: Trials a spec may expand to: every trial is resolved (its scenario loaded and checked) before
#: any runs, so a spec of millions would stall there; larger studies are several specs.
MAX_TRIALS = 10_000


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
    if not text_or_mapping:
        return {}
    if not isinstance(text_or_mapping, str):
        raise SpecError(f"{where}: expected YAML text or a mapping, got {shown(text_or_mapping)}")
    data = load_text(text_or_mapping, where, private=True, error=SpecError)
    if data is None:
        return {}
    if not isinstance(data, dict):
        kind = {str: "text", list: "a list"}.get(type(data), f"a {type(data).__name__}")
        raise SpecError(f"{where}: expected a YAML mapping, got {kind}")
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
    spec = _load_mapping(read_text_file(path, "sweep spec", error=SpecError), str(path))
    scenario = spec.get("scenario")
    if isinstance(scenario, str) and not Path(scenario).is_absolute():
        candidate = path.parent / scenario
        if candidate.exists():
            spec["scenario"] = str(candidate.resolve())
    return spec


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _seeds(spec: dict) -> list[int]:
    seeds = spec.get("seeds", 1)
    low, high = SEED_RANGE
    if _is_int(seeds):
        if not 1 <= seeds <= MAX_TRIALS:
            raise SpecError(
                f"seeds: a count must be in [1, {MAX_TRIALS}] (got {seeds}; the cap on a spec's "
                "trials)"
            )
        return list(range(seeds))
    if isinstance(seeds, list) and 0 < len(seeds) <= MAX_TRIALS:
        for k, seed in enumerate(seeds):
            if not (_is_int(seed) and low <= seed <= high):
                raise SpecError(
                    f"seeds[{k}]: must be an integer in [{low}, {high}] (got {shown(seed)})"
                )
        return [int(s) for s in seeds]
    raise SpecError(
        f"seeds: expected a count or a list of at most {MAX_TRIALS} integers, got {shown(seeds)}"
    )


def _field_path(where: str, path) -> str:
    if not isinstance(path, str):
        raise SpecError(
            f"{where}: {shown(path)} is not a dotted scenario field such as controller.model"
        )
    dotted(path, None)
    return path


def _grid(spec: dict) -> list[dict]:
    grid = spec.get("grid") or {}
    if not isinstance(grid, dict):
        raise SpecError(f"grid: expected a mapping of field: [values], got {shown(grid)}")
    axes = []
    for path, values in grid.items():
        _field_path("grid", path)
        if not isinstance(values, list) or not values:
            raise SpecError(
                f"grid.{path}: expected a non-empty list of values, got {shown(values)}"
            )
        axes.append([(path, v) for v in values])
    _cap(math.prod(len(axis) for axis in axes), "grid")
    return [dict(point) for point in itertools.product(*axes)]


def _cap(count: int, what: str) -> None:
    if count > MAX_TRIALS:
        raise SpecError(
            f"{what}: the spec expands to {count} trials, more than the {MAX_TRIALS} a spec may "
            "hold (split it into several specs)"
        )


def _bounds(where: str, kind: str, args):
    if not isinstance(args, list) or len(args) != 2:
        raise SpecError(f"{where}.{kind}: expected [low, high] (normal: [mean, std])")
    try:
        a, b = (np.asarray(v, dtype=float) for v in args)
    except (TypeError, ValueError):
        raise SpecError(f"{where}.{kind}: expected numbers, got {shown(args)}") from None
    if a.shape != b.shape or a.ndim > 1:
        raise SpecError(f"{where}.{kind}: the two bounds must be numbers or lists of one length")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise SpecError(f"{where}.{kind}: the bounds must be finite numbers (got {shown(args)})")
    return a, b


def _check_distribution(where: str, distribution) -> None:
    """Refuses a malformed ``{kind: args}`` before anything is drawn."""
    if not isinstance(distribution, dict) or len(distribution) != 1:
        raise SpecError(f"{where}: expected one of {list(DISTRIBUTIONS)}: ARGS")
    ((kind, args),) = distribution.items()
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise SpecError(f"{where}.choice: expected a non-empty list")
        return
    if kind == "rotation":
        if args != "uniform":
            raise SpecError(f"{where}.rotation: only 'uniform' (on SO(3))")
        return
    if kind not in ("uniform", "log_uniform", "normal"):
        raise SpecError(
            f"{where}: unknown distribution {shown(kind)} (known: {list(DISTRIBUTIONS)})"
        )
    a, b = _bounds(where, kind, args)
    if kind == "uniform" and np.any(b < a):
        raise SpecError(f"{where}.uniform: high < low")
    if kind == "log_uniform" and (np.any(a <= 0) or np.any(b < a)):
        raise SpecError(f"{where}.log_uniform: needs 0 < low <= high")
    if kind == "normal" and np.any(b < 0):
        raise SpecError(f"{where}.normal: std < 0")


def _draw(rng: np.random.Generator, where: str, distribution):
    _check_distribution(where, distribution)
    ((kind, args),) = distribution.items()
    if kind == "choice":
        return copy.deepcopy(args[int(rng.integers(len(args)))])
    if kind == "rotation":
        from scipy.spatial.transform import Rotation

        return [float(v) for v in Rotation.random(random_state=rng).as_rotvec()]
    a, b = _bounds(where, kind, args)
    if kind == "uniform":
        value = rng.uniform(a, b)
    elif kind == "log_uniform":
        value = np.exp(rng.uniform(np.log(a), np.log(b)))
    else:
        value = rng.normal(a, b)
    # 12 significant digits: the YAML text round-trips and the key does not depend on repr noise.
    rounded = np.vectorize(lambda v: float(f"{v:.12g}"))(value)
    return rounded.tolist() if rounded.ndim else float(rounded)


def _random_block(spec: dict) -> dict | None:
    """The checked ``random`` block ({draws, seed, fields}), or None."""
    block = spec.get("random")
    if not block:
        return None
    if not isinstance(block, dict):
        raise SpecError("random: expected {draws: N, seed: S, fields: {...}}")
    unknown = set(block) - {"draws", "seed", "fields"}
    if unknown:
        raise SpecError(
            f"random.{shown_key(sorted(map(str, unknown))[0])}: unknown field (known: draws, seed, fields)"
        )
    draws = block.get("draws")
    if not (_is_int(draws) and 1 <= draws <= MAX_TRIALS):
        raise SpecError(
            f"random.draws: expected an integer in [1, {MAX_TRIALS}], got {shown(draws)}"
        )
    seed = block.get("seed", 0)
    low, high = SEED_RANGE
    if not (_is_int(seed) and low <= seed <= high):
        raise SpecError(f"random.seed: must be an integer in [{low}, {high}] (got {shown(seed)})")
    fields = block.get("fields") or {}
    if not isinstance(fields, dict) or not fields:
        raise SpecError("random.fields: expected a mapping of field: {distribution: args}")
    for path, distribution in fields.items():
        _field_path("random.fields", path)
        _check_distribution(f"random.fields.{path}", distribution)
    return block


def _random(spec: dict) -> list[dict]:
    block = _random_block(spec)
    if block is None:
        return [{}]
    rng = np.random.default_rng(block.get("seed", 0))
    fields = block["fields"]
    return [
        {path: _draw(rng, f"random.fields.{path}", dist) for path, dist in fields.items()}
        for _ in range(block["draws"])
    ]


def _names(where: str, value) -> None:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise SpecError(f"{where}: expected a list of field names, got {shown(value)}")


def check_report(report) -> None:
    """``report``: {by: [labels], metrics: [result fields]} (either optional)."""
    if report is None:
        return
    if not isinstance(report, dict):
        raise SpecError(
            f"report: expected a mapping {{by: [...], metrics: [...]}}, got {shown(report)}"
        )
    unknown = set(report) - {"by", "metrics"}
    if unknown:
        raise SpecError(
            f"report.{shown_key(sorted(map(str, unknown))[0])}: unknown field (known: by, metrics)"
        )
    for name in ("by", "metrics"):
        if report.get(name) is not None:
            _names(f"report.{name}", report[name])


def check_spec(spec) -> None:
    """The spec's fields and the number of its trials (at most MAX_TRIALS), before expansion;
    SpecError names the field."""
    if not isinstance(spec, dict):
        raise SpecError("sweep spec: expected a YAML mapping")
    unknown = set(spec) - SPEC_FIELDS
    if unknown:
        first = shown_key(sorted(map(str, unknown))[0])
        raise SpecError(f"{first}: unknown field (known: {sorted(SPEC_FIELDS)})")
    if spec.get("name") is not None and not isinstance(spec["name"], str):
        raise SpecError(f"name: expected text, got {shown(spec['name'])}")
    scenario = spec.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise SpecError("scenario: expected a shipped scenario name or a path")
    text = spec.get("scenario_text")
    if text is not None and not isinstance(text, (str, dict)):
        raise SpecError(f"scenario_text: expected YAML text or a mapping, got {shown(text)}")
    trial_path(spec.get("trial", DEFAULT_TRIAL), SpecError)
    kwargs = spec.get("trial_kwargs") or {}
    if not isinstance(kwargs, dict) or not all(
        isinstance(k, str) and k.isidentifier() for k in kwargs
    ):
        raise SpecError("trial_kwargs: expected a mapping of argument names to values")
    check_report(spec.get("report"))
    seeds = len(_seeds(spec))
    block = _random_block(spec)
    draws = block["draws"] if block else 1
    points = len(_grid(spec)) if spec.get("grid") else 1
    _cap(points * draws * seeds, "sweep spec")


def expand(spec: dict) -> list[Trial]:
    """The trials of a spec, grid point x draw x seed.  Raises SpecError naming the bad field."""
    check_spec(spec)
    scenario = spec["scenario"]
    function = trial_path(spec.get("trial", DEFAULT_TRIAL), SpecError)
    kwargs = spec.get("trial_kwargs") or {}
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
