"""What the findings modules (``analysis/findings/``) share: reading a result JSON of a results
folder (the committed tree or a run's flat folder, ``analysis.common.results``) and the rows of
the files a folder lacks (none: ``from_results``), naming it as a row's source, adding the earlier
world's and a sensitivity study's numbers to a row, and writing numbers the same way in every row
(a missing value as "n/a")."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

from analysis.common.results import ROOT, committed_path, result_path

__all__ = [
    "EARLIER",
    "earlier",
    "earlier_text",
    "from_results",
    "load",
    "mm",
    "num",
    "p_value",
    "pct",
    "source",
    "span",
    "study_text",
    "weight",
]

#: The folder of the same experiments' JSON from before the exact world (Table 1's "fea" set
#: was the world then), in each results folder.
EARLIER = "earlier_world"


def load(results_dir: Path, name: str):
    """The JSON ``name`` of ``results_dir``, or None where the folder does not hold it."""
    path = result_path(results_dir, name)
    if not path.is_file():
        return None
    with open(path) as f:
        return json.load(f)


def from_results(*names: str):
    """Decorator of a findings function ``rows(results_dir, *data)`` that reads the JSON files
    ``names``: called as ``rows(results_dir)``, it is given their data, or gives no rows when the
    folder lacks one of them (e.g. a quick run that did not make it)."""

    def decorate(rows):
        @functools.wraps(rows)
        def rows_of(results_dir: Path) -> list[dict]:
            data = [load(results_dir, name) for name in names]
            if any(item is None for item in data):
                return []
            return rows(results_dir, *data)

        return rows_of

    return decorate


def earlier(results_dir: Path, name: str, sources: list[str]):
    """The earlier world's run of ``name`` (or None); its source is added to ``sources``."""
    data = load(results_dir, f"{EARLIER}/{name}")
    if data is not None:
        sources.append(source(f"{EARLIER}/{name}"))
    return data


def earlier_text(results_dir: Path, name: str, sources: list[str], describe) -> str:
    """``describe(data)`` of the earlier world's run of ``name``, its source added to ``sources``;
    "" where the folder holds none."""
    data = earlier(results_dir, name, sources)
    return "" if data is None else describe(data)


def study_text(results_dir: Path, part: str, sources: list[str]) -> dict | None:
    """The part ``part`` of the object sensitivity study (``reexam_objects.json``), its source
    added to ``sources``; None where the folder or the study lacks it."""
    study = load(results_dir, "reexam_objects.json")
    if not study or part not in study:
        return None
    sources.append(source("reexam_objects.json"))
    return study[part]


def source(name: str) -> str:
    """A row's source: the committed file ``name`` relative to the repository root."""
    return str(committed_path(name).relative_to(ROOT))


# None (e.g. a setting or a settled trial that a --quick run does not have) is written "n/a".
def mm(value_m: float | None) -> str:
    return "n/a" if value_m is None else f"{1e3 * value_m:.1f} mm"


def p_value(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2g}"


def pct(fraction: float | None) -> str:
    return "n/a" if fraction is None else f"{100 * fraction:.0f} %"


def num(value: float | None, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def weight(value) -> str:
    """A prior weight: 0 as "none", a power of ten as 1eN."""
    value = float(value)
    if value == 0.0:
        return "none"
    exponent = round(math.log10(value))
    return f"1e{exponent}" if math.isclose(value, 10.0**exponent) else f"{value:g}"


def span(values, fmt) -> str:
    """``min–max`` of the values that are not None, each written by ``fmt``."""
    values = [v for v in values if v is not None]
    return f"{fmt(min(values))}–{fmt(max(values))}"
