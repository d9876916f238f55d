"""README's section "Results against the paper", generated from the result JSON alone.

Every module ``analysis/findings_*.py`` defines ``findings(results_dir: pathlib.Path) -> list[dict]``;
each dict is one row: ``section`` (e.g. ``"5.4 / Fig. 8"``), ``paper`` (the paper's claim with its
number), ``ours`` (our numbers, formatted from values read from the JSON files), ``verdict``
(``agrees`` | ``differs`` | ``partly``), ``why`` (the mechanism or the unstated choice that decides it)
and ``sources`` (the result JSON it reads, relative to the repository root, e.g.
``analysis/results/fig6_model_comparison.json``); optionally ``fallback: True``: the row is dropped
as soon as another module gives a row of the same section (a placeholder-free stand-in, also read
from JSON, until the section's owner writes its findings).  The rows are sorted by section number (rows
without one, e.g. "§6 (beyond)", come last) and rendered as one Markdown table between the markers
``<!-- results-against-paper:begin -->`` and ``<!-- results-against-paper:end -->`` of README.md.

    python -m analysis.results_against_paper            # rewrite README's section
    python -m analysis.results_against_paper --check    # exit 1 if README is out of date
    python -m analysis.results_against_paper --out DIR  # render DIR's JSON into DIR/results_against_paper.md

With ``--out`` other than the committed ``analysis/results/`` (as ``eddy-drake reproduce --out DIR``
runs it, last) the section is written next to that run's JSON and README is left alone: README
states only what the committed JSON holds.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import pkgutil
import re
import sys
from pathlib import Path

from eddy_drake.common.atomic_io import atomic_write_text

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "analysis" / "results"
README = ROOT / "README.md"
BEGIN = "<!-- results-against-paper:begin -->"
END = "<!-- results-against-paper:end -->"
KEYS = ("section", "paper", "ours", "verdict", "why", "sources")
VERDICTS = ("agrees", "partly", "differs")
PREFIX = "findings_"

__all__ = ["FindingError", "check", "collect", "render", "replace_section", "main"]


class FindingError(ValueError):
    """A findings module returned a malformed row, or a row names a source that does not exist."""


def finding_modules() -> list[str]:
    """Names of the ``analysis.findings_*`` modules, sorted."""
    package = Path(__file__).resolve().parent
    return sorted(
        f"analysis.{m.name}"
        for m in pkgutil.iter_modules([str(package)])
        if m.name.startswith(PREFIX)
    )


def _resolve_source(source: str, results_dir: Path) -> Path:
    """The file a row's source names: relative to the repository root, or (for a run whose JSON is
    elsewhere) ``analysis/results/X`` read as ``results_dir/X``."""
    path = Path(source)
    if path.is_absolute():
        return path
    committed = Path("analysis") / "results"
    if results_dir.resolve() != RESULTS.resolve() and path.parts[:2] == committed.parts:
        return results_dir / Path(*path.parts[2:])
    return ROOT / path


def _validate(row: object, module: str, results_dir: Path) -> dict:
    if not isinstance(row, dict):
        raise FindingError(f"{module}: a finding must be a dict, got {type(row).__name__}")
    missing = [k for k in KEYS if k not in row]
    if missing:
        raise FindingError(f"{module}: finding {row.get('section')!r} lacks key {missing[0]!r}")
    for key in KEYS[:5]:
        if not isinstance(row[key], str) or not row[key].strip():
            raise FindingError(
                f"{module}: finding {row['section']!r}: {key!r} must be a non-empty string"
            )
    if row["verdict"] not in VERDICTS:
        raise FindingError(
            f"{module}: finding {row['section']!r}: verdict {row['verdict']!r} not one of {VERDICTS}"
        )
    sources = row["sources"]
    if isinstance(sources, str) or not sources or not all(isinstance(s, str) for s in sources):
        raise FindingError(
            f"{module}: finding {row['section']!r}: 'sources' must be a non-empty list of paths"
        )
    for source in sources:
        if not _resolve_source(source, results_dir).is_file():
            raise FindingError(
                f"{module}: finding {row['section']!r}: source {source!r} does not exist"
            )
    return {k: row[k] for k in KEYS} | {"module": module, "fallback": bool(row.get("fallback"))}


def collect(
    results_dir: Path = RESULTS, modules: list[str] | None = None, errors: list | None = None
) -> list[dict]:
    """Every findings module's rows, validated, sorted by section number (stable within a section).

    ``errors``: if given, a module that raises is left out and ``(module, message)`` appended
    (for a run whose JSON a module cannot read, e.g. a quick one); else the error propagates.
    """
    results_dir = Path(results_dir)
    rows = []
    for name in finding_modules() if modules is None else modules:
        try:
            module = importlib.import_module(name)
            if not callable(getattr(module, "findings", None)):
                raise FindingError(f"{name}: defines no findings(results_dir)")
            rows += [_validate(row, name, results_dir) for row in module.findings(results_dir)]
        except Exception as error:
            if errors is None:
                raise
            errors.append((name, f"{type(error).__name__}: {error}"))
    owned = {_section_key(r) for r in rows if not r["fallback"]}
    rows = [r for r in rows if not (r["fallback"] and _section_key(r) in owned)]
    return sorted(rows, key=_section_key)


def _section_key(row: dict) -> tuple:
    """ "5.10 / Fig. 3" sorts after "5.9"; rows without a section number go last, in module order."""
    match = re.match(r"\s*§?\s*(\d+(?:\.\d+)*)", row["section"])
    if not match:
        return (1,)
    return (0, *(int(part) for part in match.group(1).split(".")))


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def render(rows: list[dict]) -> str:
    """The Markdown between the markers (markers excluded)."""
    lines = [
        "Generated by `python -m analysis.results_against_paper` from the committed JSON (the *source*",
        "column) through the `analysis/findings_*.py` modules; `--check` (run by the tests) fails when",
        "this table is out of date. Verdicts: **agrees**, **partly**, **differs**.",
        "",
        "| § / figure | the paper | ours | verdict | why | source |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        sources = ", ".join(f"`{s}`" for s in row["sources"])
        lines.append(
            "| "
            + " | ".join(
                [
                    _cell(row["section"]),
                    _cell(row["paper"]),
                    _cell(row["ours"]),
                    f"**{row['verdict']}**",
                    _cell(row["why"]),
                    sources,
                ]
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def replace_section(readme_text: str, section: str) -> str:
    """README with the text between the markers replaced by ``section``."""
    begin, end = readme_text.find(BEGIN), readme_text.find(END)
    if begin < 0 or end < 0 or end < begin:
        raise FindingError(f"README lacks the markers {BEGIN} ... {END} (in this order)")
    return readme_text[: begin + len(BEGIN)] + "\n" + section + readme_text[end:]


def check(readme: Path = README, results_dir: Path = RESULTS) -> list[str]:
    """The unified diff README -> generated (empty when README is up to date)."""
    current = Path(readme).read_text()
    wanted = replace_section(current, render(collect(results_dir)))
    return list(
        difflib.unified_diff(
            current.splitlines(), wanted.splitlines(), "README.md", "generated", lineterm="", n=1
        )
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if README is out of date")
    parser.add_argument(
        "--out", type=Path, default=RESULTS, help=f"results folder (default {RESULTS})"
    )
    parser.add_argument("--quick", action="store_true", help="accepted for reproduce; no effect")
    parser.add_argument("--readme", type=Path, default=README)
    args = parser.parse_args(argv)
    if args.check:
        diff = check(args.readme, args.out)
        if diff:
            print("\n".join(diff[:80]))
            print(
                f"{args.readme} is out of date: run python -m analysis.results_against_paper",
                file=sys.stderr,
            )
            return 1
        print(f"{args.readme}: results against the paper up to date")
        return 0
    if Path(args.out).resolve() == RESULTS.resolve():
        rows = collect(args.out)
        section = render(rows)
        text = args.readme.read_text()
        new = replace_section(text, section)
        if new != text:
            atomic_write_text(args.readme, new)
        print(f"{args.readme}: {len(rows)} findings ({'changed' if new != text else 'unchanged'})")
    else:
        # Another run's JSON (e.g. a quick reproduce): a module that cannot read it is named in
        # the file, and the others' rows are still written.
        errors: list = []
        rows = collect(args.out, errors=errors)
        section = render(rows)
        if errors:
            section += "\nNot rendered (the module raised on this run's JSON):\n\n" + "".join(
                f"- `{name}`: {message}\n" for name, message in errors
            )
        target = Path(args.out) / "results_against_paper.md"
        atomic_write_text(target, "# Results against the paper\n\n" + section)
        print(
            f"{target}: {len(rows)} findings"
            + (f"; {len(errors)} module(s) failed" if errors else "")
        )
        for name, message in errors:
            print(f"  {name}: {message}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
