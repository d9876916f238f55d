"""The docs page "Results against the paper" (``docs/results/against_the_paper.md``), generated
from the result JSON alone.

Every module of ``analysis/findings/`` (this one aside) defines
``findings(results_dir: pathlib.Path) -> list[dict]``; each dict is one row: ``section`` (e.g.
``"5.4 / Fig. 8"``), ``paper`` (the paper's claim with its number), ``ours`` (our numbers, formatted
from values read from the JSON files), ``verdict`` (``agrees`` | ``differs`` | ``partly``), ``why``
(the mechanism or the unstated choice that decides it) and ``sources`` (the committed result JSON it
reads, relative to the repository root, e.g. ``analysis/paper/results/fig6_model_comparison.json``);
optionally ``fallback: True``: the row is dropped as soon as another module gives a row of the same
section (a placeholder-free stand-in, also read from JSON, until the section's owner writes its
findings).  The rows are sorted by section number (rows without one, e.g. "§6 (beyond)", come last)
and rendered as one Markdown table, the whole page.

    python -m analysis.findings.results_against_paper            # rewrite the docs page
    python -m analysis.findings.results_against_paper --check    # exit 1 if the page is out of date
    python -m analysis.findings.results_against_paper --out DIR  # DIR's JSON into DIR/results_against_paper.md

The results folder is the committed tree (``analysis/*/results/``, the default) or, with ``--out``,
a run's flat folder (as ``eddy-drake reproduce --out DIR`` runs it, last): then the table is written
next to that run's JSON, and the docs page is regenerated from the committed JSON as well (it
changes only when the committed JSON has), since the page states only what the committed JSON holds.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import pkgutil
import re
import sys
from pathlib import Path

from analysis.common.results import ANALYSIS, ROOT, is_committed
from eddy_drake.common.atomic_io import atomic_write_text

#: The default results folder: the committed tree (``analysis/*/results/``).
RESULTS = ANALYSIS
PAGE = ROOT / "docs" / "results" / "against_the_paper.md"
COMMAND = "python -m analysis.findings.results_against_paper"
KEYS = ("section", "paper", "ours", "verdict", "why", "sources")
VERDICTS = ("agrees", "partly", "differs")
#: Modules of analysis/findings/ that hold no findings.
NOT_FINDINGS = ("results_against_paper",)

__all__ = ["FindingError", "check", "collect", "page", "render", "main"]


class FindingError(ValueError):
    """A findings module returned a malformed row, or a row names a source that does not exist."""


def finding_modules() -> list[str]:
    """Names of the findings modules (``analysis.findings.*``), sorted."""
    package = Path(__file__).resolve().parent
    return sorted(
        f"analysis.findings.{m.name}"
        for m in pkgutil.iter_modules([str(package)])
        if m.name not in NOT_FINDINGS and not m.name.startswith("_")
    )


def _resolve_source(source: str, results_dir: Path) -> Path:
    """The file a row's source names: relative to the repository root, or (for a run whose JSON is
    elsewhere) ``analysis/<folder>/results/X`` read as ``results_dir/X``."""
    path = Path(source)
    if path.is_absolute():
        return path
    committed = path.parts[:1] == ("analysis",) and path.parts[2:3] == ("results",)
    if committed and not is_committed(results_dir):
        return results_dir / Path(*path.parts[3:])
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
    """The table with the lines that say how it is made."""
    lines = [
        f"Generated by `{COMMAND}` from the committed JSON (the *source* column) through",
        "the `analysis/findings/` modules; do not edit by hand: `--check` (run by the tests) fails",
        "when this page is out of date. Verdicts: **agrees**, **partly**, **differs**.",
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


def page(section: str) -> str:
    """The whole page around ``section`` (``render``'s table)."""
    return "# Results against the paper\n\n" + section


def check(target: Path = PAGE, results_dir: Path = RESULTS) -> list[str]:
    """The unified diff page -> generated (empty when the page is up to date)."""
    target = Path(target)
    current = target.read_text() if target.is_file() else ""
    wanted = page(render(collect(results_dir)))
    return list(
        difflib.unified_diff(
            current.splitlines(), wanted.splitlines(), str(target), "generated", lineterm="", n=1
        )
    )


def write_page(target: Path = PAGE) -> tuple[int, bool]:
    """Regenerates the docs page from the committed JSON; (rows, whether the page changed)."""
    rows = collect(RESULTS)
    text = page(render(rows))
    target = Path(target)
    changed = not target.is_file() or target.read_text() != text
    if changed:
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(target, text)
    return len(rows), changed


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is out of date")
    parser.add_argument(
        "--out",
        type=Path,
        default=RESULTS,
        help="a run's results folder (default: the committed analysis/*/results/)",
    )
    parser.add_argument("--quick", action="store_true", help="accepted for reproduce; no effect")
    parser.add_argument("--page", type=Path, default=PAGE, help=f"the page (default {PAGE})")
    args = parser.parse_args(argv)
    if args.check:
        diff = check(args.page)
        if diff:
            print("\n".join(diff[:80]))
            print(f"{args.page} is out of date: run {COMMAND}", file=sys.stderr)
            return 1
        print(f"{args.page}: results against the paper up to date")
        return 0
    try:
        count, changed = write_page(args.page)
        print(f"{args.page}: {count} findings ({'changed' if changed else 'unchanged'})")
    except Exception as error:
        if is_committed(args.out):
            raise
        # Another run's table is still written; the tests' --check names the committed JSON's fault.
        print(f"{args.page}: not regenerated ({type(error).__name__}: {error})", file=sys.stderr)
    if not is_committed(args.out):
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
        atomic_write_text(target, page(section))
        print(
            f"{target}: {len(rows)} findings"
            + (f"; {len(errors)} module(s) failed" if errors else "")
        )
        for name, message in errors:
            print(f"  {name}: {message}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
