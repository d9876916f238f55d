"""Bounded, strict YAML: every scenario file, override text and sweep spec is read through here.

The work a text can cause is bounded before anything builds, walks or formats its tree:

* a file is read only up to ``MAX_BYTES`` (256 KiB) and must be a regular file (a device such as
  ``/dev/zero`` is endless, a FIFO blocks).  The shipped scenarios are a few KB; the limit leaves
  room for any hand-written file and keeps parsing short, since Drake's typed loader parses every
  scenario again in pure Python;
* the text's events are streamed first (libyaml's parser when PyYAML has it): nesting deeper than
  ``MAX_DEPTH`` levels, or more than ``MAX_NODES`` nodes counting every alias as the nodes it
  stands for (a few hundred bytes of nested aliases stand for billions), is refused as soon as it
  is exceeded, and so is an alias inside its own anchor (a cyclic tree).  The tree built after
  that shares each anchor's objects, so nothing later meets more than ``MAX_NODES`` nodes;
* scalars follow YAML 1.2's core schema, stricter still: integers and floats in plain decimal
  (``5``, ``-0.05``, ``5.8e7``, ``.inf``), booleans only ``true`` / ``false``.  YAML 1.1's
  ``0_05`` (underscores), ``1:30`` (sexagesimal), ``010`` (octal), ``0x1F``, ``yes`` / ``on`` and
  dates stay text, which a number or boolean field then refuses by name;
* a key given twice in one mapping is an error (parsers silently keep the last one);
* tags: Drake's variant tags ``!Name`` on a mapping (read as Drake's ``yaml_load`` does: a
  ``_tag`` entry) and YAML's own ``!!str`` ``!!int`` ``!!float`` ``!!bool`` ``!!null`` ``!!map``
  ``!!seq``; any other tag (Python's ``!!python/...``, ``!!binary``, ``!!set``) is refused.

Errors are the caller's error class (``ScenarioError`` by default), one line naming the origin and
the line; they never quote the text (``shown`` describes long values instead of printing them).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import yaml
from yaml.constructor import SafeConstructor
from yaml.resolver import BaseResolver

from eddy_drake.scenario.schema import ScenarioError

#: Bytes of a scenario file, override text or sweep spec.
MAX_BYTES = 256 * 1024
#: Nested mappings and lists (the shipped scenarios nest six deep).
MAX_DEPTH = 32
#: Nodes of the tree with every alias expanded (a shipped scenario has a few hundred).
MAX_NODES = 20_000
#: The longest value an error message prints (longer ones are described by type and size).
SHOWN_CHARACTERS = 60

_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
_FLOAT = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|(?:0|[1-9][0-9]*)(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
_BOOL = {"true": True, "True": True, "TRUE": True, "false": False, "False": False, "FALSE": False}
_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")


def is_strict_number(text: str) -> bool:
    """Whether ``text`` is a number in the strict decimal form this module reads as one."""
    return bool(_INT.match(text) or _FLOAT.match(text))


def shown(value) -> str:
    """``value`` for an error message: its repr when short, else its type and size (an error
    never prints a whole file that parsed as one long text, list or mapping)."""
    text = repr(value)
    if len(text) <= SHOWN_CHARACTERS and "\n" not in text:
        return text
    if isinstance(value, str):
        return f"text of {len(value)} characters"
    if isinstance(value, dict):
        return f"a mapping of {len(value)} entries"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} items"
    return f"a {type(value).__name__} value"


def shown_key(key) -> str:
    """A mapping key for a field path in a message: as written when short, else ``shown``."""
    if isinstance(key, str) and len(key) <= SHOWN_CHARACTERS and "\n" not in key:
        return key
    return shown(key)


class _Refused(Exception):
    """Raised inside the loader; ``load_text`` turns it into the caller's error class."""


def _line(node_or_event) -> str:
    mark = getattr(node_or_event, "start_mark", None)
    return f"line {mark.line + 1}: " if mark is not None else ""


class _StrictResolver(BaseResolver):
    """YAML 1.2 core scalars, decimal only (the module docstring)."""

    yaml_implicit_resolvers: dict = {}


_StrictResolver.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile("^(?:" + "|".join(_BOOL) + ")$"), list("tTfF")
)
_StrictResolver.add_implicit_resolver("tag:yaml.org,2002:int", _INT, list("-+0123456789"))
_StrictResolver.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
_StrictResolver.add_implicit_resolver("tag:yaml.org,2002:null", _NULL, ["~", "n", "N", ""])
_StrictResolver.add_implicit_resolver("tag:yaml.org,2002:merge", re.compile(r"^<<$"), ["<"])

_KEPT_TAGS = ("null", "str", "seq", "map")


class _StrictConstructor(SafeConstructor):
    """SafeConstructor with strict numbers and booleans, no duplicate keys, Drake's variant tags."""

    yaml_constructors = {
        tag: function
        for tag, function in SafeConstructor.yaml_constructors.items()
        if tag is None or tag.rsplit(":", 1)[-1] in _KEPT_TAGS
    }
    yaml_multi_constructors: dict = {}

    def construct_strict_int(self, node):
        value = self.construct_scalar(node)
        if not _INT.match(value):
            raise _Refused(f"{_line(node)}{shown(value)} is not a decimal integer")
        return int(value)

    def construct_strict_float(self, node):
        value = self.construct_scalar(node)
        if not is_strict_number(value):
            raise _Refused(f"{_line(node)}{shown(value)} is not a decimal number")
        return strict_float(value)

    def construct_strict_bool(self, node):
        value = self.construct_scalar(node)
        if value not in _BOOL:
            raise _Refused(f"{_line(node)}{shown(value)} is not true or false")
        return _BOOL[value]

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # the keys of a merged mapping (<<: *base) may be overridden
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    raise _Refused(f"{_line(key_node)}a key must be text or a number") from None
                if first is not None:
                    raise _Refused(
                        f"{_line(key_node)}duplicate key {shown(key)} (first on line {first + 1})"
                    )
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)

    def construct_variant(self, suffix, node):
        """``!Name {...}``: the mapping with ``_tag: "!Name"``, as Drake's ``yaml_load``."""
        if not isinstance(node, yaml.MappingNode):
            tag = shown_key(node.tag)
            raise _Refused(f"{_line(node)}a type tag needs a mapping, e.g. `{tag} {{}}`")
        mapping = self.construct_mapping(node, deep=True)
        mapping["_tag"] = node.tag
        return mapping


_StrictConstructor.add_constructor("tag:yaml.org,2002:int", _StrictConstructor.construct_strict_int)
_StrictConstructor.add_constructor(
    "tag:yaml.org,2002:float", _StrictConstructor.construct_strict_float
)
_StrictConstructor.add_constructor(
    "tag:yaml.org,2002:bool", _StrictConstructor.construct_strict_bool
)
_StrictConstructor.add_multi_constructor("!", _StrictConstructor.construct_variant)


def strict_float(text: str) -> float:
    """The float of a strict decimal ``text`` (``is_strict_number``); YAML's ``.inf`` and ``.nan``
    included."""
    lowered = text.lower()
    if lowered.lstrip("+-") in (".inf", ".nan"):
        return float(lowered.replace(".", ""))
    return float(text)


if getattr(yaml, "__with_libyaml__", False):
    from yaml.cyaml import CBaseLoader as _EventLoader
    from yaml.cyaml import CParser

    class _Loader(CParser, _StrictConstructor, _StrictResolver):
        def __init__(self, stream):
            CParser.__init__(self, stream)
            _StrictConstructor.__init__(self)
            _StrictResolver.__init__(self)

else:  # pure-Python PyYAML
    _EventLoader = yaml.BaseLoader

    class _Loader(
        yaml.reader.Reader,
        yaml.scanner.Scanner,
        yaml.parser.Parser,
        yaml.composer.Composer,
        _StrictConstructor,
        _StrictResolver,
    ):
        def __init__(self, stream):
            yaml.reader.Reader.__init__(self, stream)
            yaml.scanner.Scanner.__init__(self)
            yaml.parser.Parser.__init__(self)
            yaml.composer.Composer.__init__(self)
            _StrictConstructor.__init__(self)
            _StrictResolver.__init__(self)


def _check_size(text: str) -> None:
    """Refuses nesting deeper than MAX_DEPTH and more than MAX_NODES expanded nodes, from the
    event stream (the tree is not built): each alias counts the nodes of its anchor."""
    depth = 0
    nodes = 0
    anchors: dict[str, int] = {}  # anchor -> nodes it stands for
    open_collections: list[tuple[str | None, int]] = []  # (anchor, nodes before it)
    for event in yaml.parse(text, Loader=_EventLoader):
        if isinstance(event, yaml.AliasEvent):
            if any(anchor == event.anchor for anchor, _ in open_collections):
                raise _Refused(f"{_line(event)}the alias *{event.anchor} is inside its own anchor")
            nodes += anchors.get(event.anchor, 1)  # undefined: the composer names it
        elif isinstance(event, yaml.ScalarEvent):
            nodes += 1
            if event.anchor is not None:
                anchors[event.anchor] = 1
        elif isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_DEPTH:
                raise _Refused(f"{_line(event)}nested deeper than {MAX_DEPTH} levels")
            open_collections.append((event.anchor, nodes))
            nodes += 1
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1
            anchor, before = open_collections.pop()
            if anchor is not None:
                anchors[anchor] = nodes - before
        if nodes > MAX_NODES:
            raise _Refused(
                f"{_line(event)}more than {MAX_NODES} values (aliases counted as what they "
                "stand for)"
            )


def _yaml_problem(error: yaml.YAMLError, text: str) -> str:
    mark = getattr(error, "problem_mark", None)
    # libyaml puts an error at the end of a text without a final newline on the line after it.
    lines = text.count("\n") + (not text.endswith("\n"))
    where = f"line {min(mark.line + 1, max(lines, 1))}: " if mark is not None else ""
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    if len(problem) > 2 * SHOWN_CHARACTERS:
        problem = problem[: 2 * SHOWN_CHARACTERS] + "..."
    return f"{where}not valid YAML ({problem})"


def load_text(text: str, origin: str, *, private: bool = False, error=ScenarioError):
    """The YAML ``text`` as Python data (Drake's variant tags as ``_tag`` entries), bounded and
    strict (module docstring); raises ``error`` naming ``origin`` and the line.

    As Drake's ``yaml_load``, top-level keys starting with ``_`` (anchors' templates) are dropped
    unless ``private``.
    """
    if not isinstance(text, str):
        raise error(f"{origin}: expected YAML text, got {type(text).__name__}")
    if len(text) > MAX_BYTES or len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise error(f"{origin}: larger than {MAX_BYTES // 1024} KiB (the limit of a YAML text)")
    try:
        _check_size(text)
        loader = _Loader(text)
        try:
            data = loader.get_single_data()
        finally:
            loader.dispose()
    except _Refused as refused:
        raise error(f"{origin}: {refused}") from None
    except yaml.YAMLError as problem:
        raise error(f"{origin}: {_yaml_problem(problem, text)}") from None
    except RecursionError:  # defensive: the depth check above keeps the tree shallow
        raise error(f"{origin}: nested too deeply") from None
    if not private and isinstance(data, dict):
        data = {k: v for k, v in data.items() if not (isinstance(k, str) and k.startswith("_"))}
    return data


def read_text_file(path: str | Path, what: str, *, error=ScenarioError) -> str:
    """The text of the regular file ``path`` (UTF-8, at most MAX_BYTES), or ``error`` naming
    ``what`` and the file, never its contents."""
    name = repr(str(path))
    try:
        # O_NONBLOCK: opening a FIFO returns at once (it is refused below) instead of waiting.
        descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as problem:
        raise error(f"{what}: cannot read {name} ({problem.strerror})") from None
    try:
        mode = os.fstat(descriptor).st_mode
        if stat.S_ISDIR(mode):
            raise error(f"{what}: {name} is a directory, not a YAML file")
        if not stat.S_ISREG(mode):
            raise error(f"{what}: {name} is not a regular file")
        with os.fdopen(os.dup(descriptor), "rb") as handle:
            data = handle.read(MAX_BYTES + 1)
    except OSError as problem:
        raise error(f"{what}: cannot read {name} ({problem.strerror})") from None
    finally:
        os.close(descriptor)
    if len(data) > MAX_BYTES:
        raise error(
            f"{what}: {name} is larger than {MAX_BYTES // 1024} KiB (the limit of a YAML file)"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as problem:
        raise error(f"{what}: cannot read {name}: not UTF-8 text (byte {problem.start})") from None
