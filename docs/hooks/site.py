"""MkDocs hook: the pages and files the site takes from the repository rather than from docs/.

* the API's source tree: ``systems/`` and ``diagrams/`` install as ``eddy_drake.systems`` and
  ``eddy_drake.diagrams`` (setuptools package-dir), which griffe's static loader cannot follow; the
  hook copies the three folders' Python files into one ``eddy_drake`` tree in a temporary folder
  and points mkdocstrings there, so the reference is read from the source without importing it;
* ``api/<subpackage>.md``: one reference page per subpackage of ``eddy_drake``, listing every module
  found by ``pkgutil`` (so a module added or renamed needs no page edit);
* ``figures/<name>.png``: every committed figure of the experiments (``analysis/**/*.png``), so the
  pages show the validation figures without a copy in docs/;
* ``scenarios/reference.md``: every block, tag and field of the typed scenario, read from the
  dataclasses of ``eddy_drake.scenario.config`` (type, default and the comment beside the field);
* ``changelog.md``: CHANGELOG.md;
* on the choices page, ``<!-- scenario-choices -->`` becomes the table of every value a shipped
  scenario marks ``(choice)``, with its comment.
"""

from __future__ import annotations

import atexit
import dataclasses
import importlib
import inspect
import pkgutil
import re
import shutil
import tempfile
import types
import typing
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]

#: (subpackage, title, one line on what it holds): the API pages, in the site's order.
API_PAGES = [
    ("common", "Common", "Validation ranges, port vector layouts, rotations, atomic file writes."),
    (
        "physics",
        "Physics",
        "The wrench models (Eq. 1, Eqs. 2-16), the exact and FEM worlds, objects.",
    ),
    ("rig", "Rig", "The Omnimagnet's currents and limits, phasor limits, LCM messages."),
    (
        "control",
        "Control",
        "Eqs. 17-18 solvers, superposition, trajectories, authority, placement.",
    ),
    (
        "estimation",
        "Estimation",
        "Identification: losses Eqs. 20-21, prior Eq. 25, batch and online.",
    ),
    ("sensing", "Sensing", "The ArUco camera model and detector, the spline tracker."),
    ("scenario", "Scenario", "The typed scenario, its checks, and what it builds."),
    ("systems", "Systems", "The LeafSystems; every class docstring lists its ports."),
    (
        "diagrams",
        "Diagrams",
        "The station, the control stack, simulation, hardware, emulator, replay.",
    ),
    ("runs", "Runs", "Metrics, run outputs, sweeps."),
    ("cli", "Command line", "`eddy-drake` and its subcommands."),
]


#: Where each folder of the installed ``eddy_drake`` namespace lives in the repository.
PACKAGE_DIRS = {"systems": ROOT / "systems", "diagrams": ROOT / "diagrams"}


def source_tree() -> Path:
    """A temporary folder holding ``eddy_drake/`` as installed: the Python files of the core plus
    ``systems`` and ``diagrams`` (copies, since griffe does not follow symbolic links into
    folders; removed when the build ends)."""
    tree = Path(tempfile.mkdtemp(prefix="eddy_drake_api_"))
    atexit.register(shutil.rmtree, tree, ignore_errors=True)
    only_python = shutil.ignore_patterns("__pycache__", "*.npz", "*.so", "*.yaml")
    shutil.copytree(ROOT / "eddy_drake", tree / "eddy_drake", ignore=only_python)
    for name, folder in PACKAGE_DIRS.items():
        shutil.copytree(folder, tree / "eddy_drake" / name, ignore=only_python)
    return tree


@event_priority(100)  # before mkdocstrings' own on_config, which creates the handler
def on_config(config):
    handlers = config.plugins["mkdocstrings"].config["handlers"]
    python = handlers.setdefault("python", {})
    python["paths"] = [str(source_tree())]
    return config


def api_page(subpackage: str, title: str, summary: str) -> str:
    package = importlib.import_module(f"eddy_drake.{subpackage}")
    modules = sorted(
        info.name
        for info in pkgutil.iter_modules(package.__path__)
        if not info.name.startswith("_")
    )
    lines = [f"# {title}: `eddy_drake.{subpackage}`", "", summary, ""]
    for name in modules:
        lines += [f"::: eddy_drake.{subpackage}.{name}", ""]
    return "\n".join(lines)


_FIELD_LINE = re.compile(r"^    (\w+): [^=]+?(?:=.*?)?(?:#\s*(.*))?$")


def _field_comments(cls) -> dict[str, str]:
    """The comment on each field's line (and on the comment lines just above it) in ``cls``."""
    comments, above = {}, []
    for line in inspect.getsource(cls).splitlines():
        stripped = line.strip()
        if line.startswith("    #"):
            above.append(stripped.lstrip("#: ").strip())
            continue
        match = _FIELD_LINE.match(line)
        if match and not stripped.startswith(("def ", "return", "raise")):
            parts = [*above, match.group(2) or ""]
            comments[match.group(1)] = " ".join(part for part in parts if part)
        above = []
    return comments


def _variants(annotation) -> list[type]:
    """The dataclasses of a ``Union`` annotation (a tagged choice), else []."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return [a for a in typing.get_args(annotation) if dataclasses.is_dataclass(a)]
    return []


def _type_name(annotation) -> str:
    text = getattr(annotation, "__name__", None) if not typing.get_args(annotation) else None
    text = text or str(annotation).replace("typing.", "")
    text = re.sub(r"\b[\w.]+\.(\w+)", r"\1", text)
    return text.replace("|", "\\|")


def _default(item: dataclasses.Field) -> str:
    if item.default is not dataclasses.MISSING:
        value = item.default
    elif item.default_factory is not dataclasses.MISSING:
        value = item.default_factory()
    else:
        return ""
    if dataclasses.is_dataclass(value):
        return f"`!{type(value).__name__}`" if not _is_block(type(value)) else ""
    return f"`{value!r}`".replace("|", "\\|")


def _scenario_class() -> type:
    """``Scenario``, from the module of the typed schema."""
    for name in ("eddy_drake.scenario.schema", "eddy_drake.scenario.config"):
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError:
            continue
        if hasattr(module, "Scenario"):
            return module.Scenario
    raise ImportError("no Scenario in eddy_drake.scenario")


def _is_block(cls) -> bool:
    return cls.__module__ == _scenario_class().__module__


def scenario_reference() -> str:
    """Markdown: one table per dataclass reachable from ``Scenario``, in the order met."""
    hints_of = {}
    order, queue, where = [], [(_scenario_class(), "scenario")], {}
    while queue:
        cls, path = queue.pop(0)
        if cls in where:
            continue
        where[cls] = path
        order.append(cls)
        hints_of[cls] = typing.get_type_hints(cls)
        for item in dataclasses.fields(cls):
            annotation = hints_of[cls][item.name]
            inner = typing.get_args(annotation) if typing.get_origin(annotation) is list else ()
            for candidate in (annotation, *inner):
                for variant in _variants(candidate):
                    queue.append((variant, f"{path}.{item.name}: !{variant.__name__}"))
                if dataclasses.is_dataclass(candidate) and _is_block(candidate):
                    queue.append((candidate, f"{path}.{item.name}"))
    lines = [
        "# Scenario reference",
        "",
        f"Generated from the dataclasses of `{_scenario_class().__module__}` when the site is built:",
        "every block, every tagged variant (`!Tag`) and every field, with its type, its default",
        "and the comment the code gives it. A `(choice)` marks a value the paper does not give",
        "(the [choices](../choices.md) page says why each was taken). Drake's own",
        "`SimulatorConfig` and `DrakeLcmParams` are documented by Drake.",
        "",
    ]
    for cls in order:
        comments = _field_comments(cls)
        doc = cls.__doc__ or ""
        doc = "" if doc.startswith(f"{cls.__name__}(") else inspect.cleandoc(doc)
        doc = doc.split("\n\n")[0].replace("\n", " ")
        lines += [f"## `{where[cls]}`", "", f"`{cls.__name__}`: {doc}".rstrip(": "), ""]
        lines += ["| field | type | default | note |", "|---|---|---|---|"]
        for item in dataclasses.fields(cls):
            annotation = hints_of[cls][item.name]
            variants = _variants(annotation)
            kind = " \\| ".join(f"`!{v.__name__}`" for v in variants) or _type_name(annotation)
            if dataclasses.is_dataclass(annotation) and _is_block(annotation):
                kind = f"`{annotation.__name__}` (its own table)"
            note = comments.get(item.name, "").replace("|", "\\|")
            lines.append(f"| `{item.name}` | {kind} | {_default(item)} | {note} |")
        lines.append("")
    return "\n".join(lines)


SCENARIOS = ROOT / "eddy_drake" / "scenario" / "scenarios"
_YAML_LINE = re.compile(r"^(\s*)([\w.]+):\s*(.*?)\s*#\s*\(choice\)\s*(.*)$")


def scenario_choices() -> str:
    """Markdown: every line of the shipped scenarios whose comment says ``(choice)``."""
    rows = {}
    for path in sorted(SCENARIOS.glob("*.yaml")):
        keys: list[tuple[int, str]] = []
        for line in path.read_text().splitlines():
            key = re.match(r"^(\s*)([\w.]+):", line)
            if key:
                indent = len(key.group(1))
                keys = [(i, k) for i, k in keys if i < indent] + [(indent, key.group(2))]
            match = _YAML_LINE.match(line)
            if not match:
                continue
            field = ".".join(k for _, k in keys)
            value = match.group(3) or "(the block below)"
            row = (field, value.replace("|", "\\|"), match.group(4).replace("|", "\\|"))
            rows.setdefault(row, []).append(path.stem)
    lines = ["| field | value | scenarios | why (the file's comment) |", "|---|---|---|---|"]
    for (field, value, why), names in rows.items():
        where = "all" if len(names) == len(list(SCENARIOS.glob("*.yaml"))) else ", ".join(names)
        lines.append(f"| `{field}` | `{value}` | {where} | {why} |")
    return "\n".join(lines)


def on_page_markdown(markdown, page, config, files):
    if "<!-- scenario-choices -->" in markdown:
        markdown = markdown.replace("<!-- scenario-choices -->", scenario_choices())
    return markdown


def on_files(files, config):
    for subpackage, title, summary in API_PAGES:
        files.append(
            File.generated(
                config, f"api/{subpackage}.md", content=api_page(subpackage, title, summary)
            )
        )
    for png in sorted((ROOT / "analysis").rglob("*.png")):
        uri = f"figures/{png.name}"
        if files.get_file_from_path(uri) is None:
            files.append(File.generated(config, uri, abs_src_path=str(png)))
    files.append(File.generated(config, "scenarios/reference.md", content=scenario_reference()))
    files.append(
        File.generated(config, "changelog.md", content=(ROOT / "CHANGELOG.md").read_text())
    )
    return files
