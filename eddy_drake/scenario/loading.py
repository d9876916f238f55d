"""Reading scenarios: shipped names and files, YAML overrides merged by type tag, the dump.

A scenario file is a path or the name of one shipped in ``eddy_drake/scenario/scenarios/*.yaml``; a
``--scenario-text`` override is merged on top (``load_scenario``), as in Drake's
``examples/hardware_sim/hardware_sim.py``.

Merging: a tag of another type replaces the variant (fields not given take that type's defaults);
the same tag, or none, updates the variant already there (``sensing: {sensor: {height_m: 0.6}}``
keeps the file's camera).  Drake's loader alone would switch an untagged mapping to the first type;
``load_scenario`` adds the tag of the current variant before handing the text to Drake.

Every text is read by ``bounded_yaml`` (a size limit, a bound on nesting and aliases, strict numbers,
no duplicate keys).  Loading then walks the raw YAML against the schema (``_normalise``) so that a bad
field is reported with its full path and the allowed values ("controller.policy: must be one of
[...]"), then ``checks.validate`` checks ranges (each dataclass's ``check``) and physical sense.

A scenario is a file that exists or, given as a bare name (no folder, no suffix), a shipped one:
``mycnof/square_copper_tank.yaml`` is a missing file, never the shipped scenario of that stem.
"""

import typing
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed

from eddy_drake.scenario.bounded_yaml import (
    is_strict_number,
    load_text,
    read_text_file,
    shown,
    shown_key,
    strict_float,
)
from eddy_drake.scenario.checks import validate
from eddy_drake.scenario.schema import INTEGER_RANGES, Scenario, ScenarioError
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
        inner = [v for v in variants if v is not type(None)]
        if len(inner) > 1:  # an optional union of variants (None or one of the tagged types)
            return _normalise_variant(tuple(inner), value, current, where)
        return _normalise(inner[0], value, current, where)
    if variants:
        return _normalise_variant(variants, value, current, where)
    if _is_struct(hint):
        if not isinstance(value, dict):
            raise ScenarioError(f"{where or 'scenario'}: expected a mapping, got {shown(value)}")
        if "_tag" in value:
            raise ScenarioError(f"{where}: a {hint.__name__} takes no type tag ({value['_tag']})")
        known = _fields(hint)
        base = current if isinstance(current, hint) else hint()
        result = {}
        for key, item in value.items():
            item_where = f"{where}.{key}" if where else key
            if key not in known:
                item_where = f"{where}.{shown_key(key)}" if where else shown_key(key)
                raise ScenarioError(f"{item_where}: unknown field (known: {sorted(known)})")
            result[key] = _normalise(known[key], item, getattr(base, key), item_where)
        return result
    origin = typing.get_origin(hint)
    if origin is list:
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, got {shown(value)}")
        (item_hint,) = typing.get_args(hint)
        return [_normalise(item_hint, v, None, f"{where}[{k}]") for k, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: expected a mapping, got {shown(value)}")
        _, item_hint = typing.get_args(hint)
        current = current or {}
        return {
            key: _normalise(item_hint, item, current.get(key), f"{where}.{key}")
            for key, item in value.items()
        }
    if hint is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {shown(value)}")
    elif hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            bounds = INTEGER_RANGES.get(where)
            allowed = f" in [{bounds[0]}, {bounds[1]}]" if bounds else ""
            raise ScenarioError(f"{where}: expected an integer{allowed}, got {shown(value)}")
    elif hint is float:
        if isinstance(value, str):
            # A quoted number ("0.05") is read as Drake's loader does, but only in plain decimal:
            # Python's float() would take "0_05" as 5.0.
            if not is_strict_number(value):
                raise ScenarioError(f"{where}: expected a number, got {shown(value)}")
            return strict_float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {shown(value)}")
    elif hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected text, got {shown(value)}")
    return value


def _normalise_variant(variants, value, current, where: str):
    if not isinstance(value, dict):
        raise ScenarioError(
            f"{where}: expected one of {_tags(variants)} with its fields, e.g. "
            f"`!{variants[0].__name__} {{}}` (got {shown(value)})"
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
    """A scenario file: a path that exists, or the bare name (no folder, no suffix) of one shipped
    in eddy_drake/scenario/scenarios.  A missing path is an error, whatever its stem."""
    text = str(name_or_path)
    path = Path(name_or_path)
    if path.is_dir():
        raise ScenarioError(f"scenario: {text!r} is a directory, not a YAML file")
    if path.exists():
        return path
    available = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
    if path.name == text and not path.suffix:
        shipped = SCENARIO_DIR / f"{text}.yaml"
        if shipped.is_file():
            return shipped
        raise ScenarioError(
            f"scenario: no file {text!r} and no shipped scenario of that name "
            f"(shipped: {available})"
        )
    hint = ""
    if path.stem in available:
        hint = (
            f" (the shipped scenario of that name is given without folder or suffix: {path.stem})"
        )
    raise ScenarioError(f"scenario: no file {text!r}{hint}")


def _scenario_mapping(raw, origin: str) -> dict:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        # Never the value itself: a text file that is not YAML parses as one long text.
        kind = {str: "text", list: "a list"}.get(type(raw), f"a {type(raw).__name__}")
        raise ScenarioError(
            f"{origin}: expected a YAML mapping of the scenario's blocks (name, object, sources, "
            f"...), got {kind}"
        )
    return raw


def mesh_folder(path: str | Path) -> Path:
    """The folder a relative ``!Mesh`` file written in the file ``path`` is taken from: that
    file's own folder (whatever the working directory)."""
    return Path(path).resolve().parent


def _anchor_mesh_files(tree, base: Path):
    """Every ``!Mesh`` file of ``tree`` made absolute, a relative one taken relative to ``base``."""
    if isinstance(tree, list):
        return [_anchor_mesh_files(item, base) for item in tree]
    if not isinstance(tree, dict):
        return tree
    out = {key: _anchor_mesh_files(value, base) for key, value in tree.items()}
    if out.get("_tag") == "!Mesh" and isinstance(out.get("file"), str) and out["file"]:
        out["file"] = str((base / Path(out["file"]).expanduser()).resolve())
    return out


def merge_scenario_text(
    scenario: Scenario, text: str, origin: str = "--scenario-text", base_dir=None
) -> Scenario:
    """``scenario`` with the YAML ``text`` merged over it (module docstring: how variants merge);
    a ``!Mesh`` file is relative to ``base_dir`` (default: the working directory)."""
    raw = _scenario_mapping(load_text(text, origin), origin)
    try:
        tree = _normalise(Scenario, raw, scenario, "")
    except ScenarioError as error:
        raise ScenarioError(f"{origin}: {error}") from None
    tree = _anchor_mesh_files(tree, Path(base_dir) if base_dir is not None else Path.cwd())
    if not tree:
        return scenario
    return yaml_load_typed(schema=Scenario, data=_to_text(tree), defaults=scenario)


def load_scenario(
    filename: str | Path | None = None,
    *,
    scenario_text: str | list[str] | None = None,
    text_folder: str | Path | None = None,
) -> Scenario:
    """Loads a scenario file (default: the shipped default) with optional YAML text overrides
    (one text, or a list merged in order).  A relative ``!Mesh`` file of the scenario file is
    taken from that file's folder (``mesh_folder``), one of ``scenario_text`` from ``text_folder``
    (default: the working directory)."""
    sources = []
    if filename is not None or not scenario_text:
        path = scenario_path(filename if filename is not None else DEFAULT_SCENARIO)
        sources.append((read_text_file(path, "scenario"), str(path), mesh_folder(path)))
    texts = [scenario_text] if isinstance(scenario_text, str) else list(scenario_text or [])
    sources += [(text, "--scenario-text", text_folder) for text in texts]
    scenario = Scenario()
    for text, origin, base_dir in sources:
        scenario = merge_scenario_text(scenario, text, origin, base_dir)
    try:
        return validate(scenario)
    except ScenarioError as error:
        raise ScenarioError(f"{sources[-1][1]}: {error}") from None


def dump_scenario(scenario: Scenario) -> str:
    """The whole scenario as YAML, every variant tagged; ``load_scenario`` reads it back equal."""
    return dump_tagged(scenario)
