"""Drake's typed YAML with every variant tagged: the scenario schema's introspection and writer.

``pydrake.common.yaml.yaml_dump_typed`` omits the type tag of a Union's first type; ``dump_tagged``
adds it back (``_retag``) and writes mappings of ``{"_tag": "!Name", ...}`` as tagged YAML mappings,
so that a dump names every variant and reads back the same whatever the defaults.  ``_fields``,
``_is_struct`` and ``_union_args`` read a schema: dataclasses and Drake's bound config structs alike.
"""

import dataclasses
import types
import typing

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load


def _fields(schema) -> dict:
    """Field name -> type of a dataclass or a Drake-bound config struct (``__fields__``)."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema)}
    return {f.name: f.type for f in schema.__fields__}


def _is_struct(hint) -> bool:
    return isinstance(hint, type) and (
        dataclasses.is_dataclass(hint) or hasattr(hint, "__fields__")
    )


def _union_args(hint) -> tuple:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return typing.get_args(hint)
    return ()


class _TaggedDumper(yaml.SafeDumper):
    """Writes ``{"_tag": "!Name", ...}`` mappings as tagged YAML mappings, fields in order."""


def _represent_tagged(dumper, data):
    if "_tag" in data:
        body = {k: v for k, v in data.items() if k != "_tag"}
        return dumper.represent_mapping(data["_tag"], body)
    return dumper.represent_dict(data)


_TaggedDumper.add_representer(dict, _represent_tagged)


def _to_text(tree) -> str:
    return yaml.dump(tree, Dumper=_TaggedDumper, sort_keys=False, default_flow_style=False)


def _retag(hint, tree, value):
    """Adds the tags that ``yaml_dump_typed`` leaves out (a Union's first type)."""
    variants = [v for v in _union_args(hint) if v is not type(None)]
    if value is None or tree is None:
        return tree
    if len(variants) == 1:
        return _retag(variants[0], tree, value)
    if variants:
        tree = dict(tree)
        tree.pop("_tag", None)
        tree = _retag(type(value), tree, value)
        return {"_tag": f"!{type(value).__name__}", **tree}
    if _is_struct(hint):
        known = _fields(hint)
        return {k: _retag(known[k], v, getattr(value, k)) for k, v in tree.items()}
    if typing.get_origin(hint) is list:
        (item_hint,) = typing.get_args(hint)
        return [_retag(item_hint, t, v) for t, v in zip(tree, value, strict=True)]
    if typing.get_origin(hint) is dict:
        _, item_hint = typing.get_args(hint)
        return {k: _retag(item_hint, t, value[k]) for k, t in tree.items()}
    return tree


def dump_tagged(value) -> str:
    """``value`` (a dataclass of the schema) as YAML, every variant tagged."""
    tree = yaml_load(data=yaml_dump_typed(value))
    return _to_text(_retag(type(value), tree, value))
