"""``python -m eddy_drake.diagrams.api_docs [--out docs/api.md]``: the API reference page, from the docstrings.

One Markdown page for the three packages (``eddy_drake`` the numpy core, ``systems`` the
LeafSystems, ``diagrams`` the wiring and the CLI): per module its docstring, then its public
classes (LeafSystems with their port lists) and functions with their signatures and docstrings.

Why a small script rather than pdoc or Sphinx: it needs nothing beyond the standard library (no
new dependency for users or CI), writes Markdown that renders on GitHub and diffs in review, and
reads the docstrings as they are written here (Google style, Drake's port lists) without a theme
or a build step.  Regenerate it after changing a public docstring.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import pkgutil
import sys
from pathlib import Path

from eddy_drake.common.atomic_io import atomic_write_text

PACKAGES = ("eddy_drake", "systems", "diagrams")
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "api.md"


def _modules(package_name: str):
    package = importlib.import_module(package_name)
    yield package_name, package
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        name = f"{package_name}.{info.name}"
        try:
            yield name, importlib.import_module(name)
        except Exception as error:  # an optional dependency missing: say so on the page
            yield name, error


def _signature(obj) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):
        return "(...)"


def _public_members(module):
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isclass(obj) or inspect.isfunction(obj):
            yield name, obj


def _indent_doc(doc: str) -> str:
    return "\n".join(("    " + line) if line else "" for line in doc.splitlines())


def module_section(name: str, module) -> str:
    """The Markdown of one module."""
    lines = [f"## `{name}`", ""]
    if isinstance(module, Exception):
        return "\n".join(lines + [f"*(not importable here: {module})*", ""])
    doc = inspect.getdoc(module)
    if doc:
        lines += [_indent_doc(doc), ""]
    for member_name, obj in _public_members(module):
        if inspect.isclass(obj):
            lines.append(f"### class `{member_name}{_signature(obj)}`")
            doc = inspect.getdoc(obj)
            own_init = vars(obj).get("__init__")
            raw = getattr(own_init, "__doc__", None) if inspect.isfunction(own_init) else None
            init_doc = inspect.cleandoc(raw) if raw else None  # not the base class's
            lines.append("")
            for part in (doc, init_doc):
                if part and not part.startswith("Initialize self"):
                    lines += [_indent_doc(part), ""]
            for method_name, method in vars(obj).items():
                if method_name.startswith("_") or not inspect.isfunction(method):
                    continue
                method_doc = inspect.getdoc(method)
                lines.append(f"- `{method_name}{_signature(method)}`")
                if method_doc:
                    lines.append(f"  {method_doc.splitlines()[0]}")
            lines.append("")
        else:
            lines += [f"### `{member_name}{_signature(obj)}`", ""]
            doc = inspect.getdoc(obj)
            if doc:
                lines += [_indent_doc(doc), ""]
    return "\n".join(lines)


def api_markdown(packages=PACKAGES) -> str:
    """The whole page."""
    sections, index = [], []
    for package in packages:
        for name, module in _modules(package):
            index.append(f"- [`{name}`](#{name.replace('.', '')})")
            sections.append(module_section(name, module))
    header = [
        "# eddy_drake API",
        "",
        "Generated from the docstrings by `python -m eddy_drake.diagrams.api_docs` (do not edit by hand).",
        "",
    ]
    return "\n".join(header + index + [""] + sections) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m eddy_drake.diagrams.api_docs", description=__doc__
    )
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="the Markdown file to write")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, api_markdown())
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
