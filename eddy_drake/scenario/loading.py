"""Reading scenarios: shipped names and files, YAML overrides merged by type tag, the dump.

A scenario file is a path or the name of one shipped in ``eddy_drake/scenario/scenarios/*.yaml``; a
``--scenario-text`` override is merged on top (``load_scenario``), as in Drake's
``examples/hardware_sim/hardware_sim.py``.

Merging: a tag of another type replaces the variant (fields not given take that type's defaults);
the same tag, or none, updates the variant already there (``sensing: {sensor: {height_m: 0.6}}``
keeps the file's camera).  Drake's loader alone would switch an untagged mapping to the first type;
``load_scenario`` adds the tag of the current variant before handing the text to Drake.

Loading first walks the raw YAML against the schema (``_normalise``) so that a bad field is reported
with its full path and the allowed values ("controller.policy: must be one of [...]"), then
``checks.validate`` checks ranges (each dataclass's ``check``) and physical sense.
"""

import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load, yaml_load_typed

from eddy_drake.scenario.checks import check_yaml_text, validate
from eddy_drake.scenario.schema import Scenario, ScenarioError
from eddy_drake.scenario.tagged_yaml import _fields, _is_struct, _to_text, _union_args, dump_tagged

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


DEFAULT_SCENARIO = "square_copper_tank"


def _tags(variants) -> str:
    return ", ".join(f"!{v.__name__}" for v in variants)


def _normalise(hint, value, current, where: str):
    """``value`` (raw YAML) checked against ``hint``; returns it with numbers as numbers and every
    variant mapping tagged (untagged: the variant of ``current``)."""
    variants = _union_args(hint)
    if type(None) in variants:
        if value is None:
            return None
        (inner,) = [v for v in variants if v is not type(None)]
        return _normalise(inner, value, current, where)
    if variants:
        return _normalise_variant(variants, value, current, where)
    if _is_struct(hint):
        if not isinstance(value, dict):
            raise ScenarioError(f"{where or 'scenario'}: expected a mapping, got {value!r}")
        if "_tag" in value:
            raise ScenarioError(f"{where}: a {hint.__name__} takes no type tag ({value['_tag']})")
        known = _fields(hint)
        base = current if isinstance(current, hint) else hint()
        result = {}
        for key, item in value.items():
            item_where = f"{where}.{key}" if where else key
            if key not in known:
                raise ScenarioError(f"{item_where}: unknown field (known: {sorted(known)})")
            result[key] = _normalise(known[key], item, getattr(base, key), item_where)
        return result
    origin = typing.get_origin(hint)
    if origin is list:
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, got {value!r}")
        (item_hint,) = typing.get_args(hint)
        return [_normalise(item_hint, v, None, f"{where}[{k}]") for k, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: expected a mapping, got {value!r}")
        _, item_hint = typing.get_args(hint)
        current = current or {}
        return {
            key: _normalise(item_hint, item, current.get(key), f"{where}.{key}")
            for key, item in value.items()
        }
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {value!r}")
    elif hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer, got {value!r}")
    elif hint is float:
        if isinstance(value, str):
            # YAML 1.1 reads "5.8e7" (no sign in the exponent) as text; Drake's loader accepts it.
            try:
                return float(value)
            except ValueError:
                raise ScenarioError(f"{where}: expected a number, got {value!r}") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {value!r}")
    elif hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected text, got {value!r}")
    return value


def _normalise_variant(variants, value, current, where: str):
    if not isinstance(value, dict):
        raise ScenarioError(
            f"{where}: expected one of {_tags(variants)} with its fields, e.g. "
            f"`!{variants[0].__name__} {{}}` (got {value!r})"
        )
    body = dict(value)
    tag = body.pop("_tag", None)
    if tag is None and "kind" in body:
        raise ScenarioError(
            f"{where}.kind: the alternatives are YAML type tags, not `kind`: write "
            f"`{where.rsplit('.', 1)[-1]}: !{variants[0].__name__} {{...}}` "
            f"(allowed: {_tags(variants)})"
        )
    if tag is None:
        variant = type(current) if isinstance(current, variants) else variants[0]
    else:
        matches = [v for v in variants if f"!{v.__name__}" == tag]
        if not matches:
            raise ScenarioError(f"{where}: unknown type {tag} (allowed: {_tags(variants)})")
        (variant,) = matches
    base = current if isinstance(current, variant) else variant()
    result = _normalise(variant, body, base, where)
    result["_tag"] = f"!{variant.__name__}"
    return result


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file: a path, or the name of one shipped in eddy_drake/scenario/scenarios."""
    path = Path(name_or_path)
    if path.is_dir():
        raise ScenarioError(f"scenario: {str(name_or_path)!r} is a directory, not a YAML file")
    if path.exists():
        return path
    shipped = SCENARIO_DIR / f"{Path(name_or_path).stem}.yaml"
    if shipped.exists():
        return shipped
    available = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
    raise ScenarioError(
        f"scenario: no file {name_or_path!r} and no shipped scenario of that name "
        f"(shipped: {available})"
    )


def merge_scenario_text(scenario: Scenario, text: str, origin: str = "--scenario-text") -> Scenario:
    """``scenario`` with the YAML ``text`` merged over it (module docstring: how variants merge)."""
    check_yaml_text(text, origin)  # syntax and duplicate keys
    try:
        raw = yaml_load(data=text) if text.strip() else {}
    except yaml.YAMLError as error:
        raise ScenarioError(
            f"{origin}: not valid YAML ({error}); a type tag needs a mapping, e.g. `!ArucoCamera {{}}`"
        ) from None
    raw = raw or {}
    try:
        tree = _normalise(Scenario, raw, scenario, "")
    except ScenarioError as error:
        raise ScenarioError(f"{origin}: {error}") from None
    if not tree:
        return scenario
    return yaml_load_typed(schema=Scenario, data=_to_text(tree), defaults=scenario)


def load_scenario(
    filename: str | Path | None = None, *, scenario_text: str | list[str] | None = None
) -> Scenario:
    """Loads a scenario file (default: the shipped default) with optional YAML text overrides
    (one text, or a list merged in order)."""
    sources = []
    if filename is not None or not scenario_text:
        path = scenario_path(filename if filename is not None else DEFAULT_SCENARIO)
        try:
            sources.append((path.read_text(), str(path)))
        except (OSError, UnicodeDecodeError) as error:
            raise ScenarioError(f"scenario: cannot read {str(path)!r} ({error})") from None
    texts = [scenario_text] if isinstance(scenario_text, str) else list(scenario_text or [])
    sources += [(text, "--scenario-text") for text in texts]
    scenario = Scenario()
    for text, origin in sources:
        scenario = merge_scenario_text(scenario, text, origin)
    try:
        return validate(scenario)
    except ScenarioError as error:
        raise ScenarioError(f"{sources[-1][1]}: {error}") from None


def dump_scenario(scenario: Scenario) -> str:
    """The whole scenario as YAML, every variant tagged; ``load_scenario`` reads it back equal."""
    return dump_tagged(scenario)
