"""Findings of §6's models of the object (beyond the sphere) against the paper, from
``analysis/beyond/results/model_grid.json`` (``analysis.beyond.model_grid``); read by
``analysis.findings.results_against_paper`` (the format is in its docstring).  A grid that is not
finished says how many of its planned trials the row stands on.
"""

from __future__ import annotations

from pathlib import Path

from analysis.common.findings import from_results, source

__all__ = ["findings"]

SOURCE = "model_grid.json"
#: The objects of the row, in the order it names them.
OBJECTS = {
    "aluminum_structure": "Al frame",
    "aluminum_box": "Al thin box",
    "aluminum_box_iron_12g": "box + 12 g iron",
    "aluminum_box_iron_40g": "box + 40 g iron",
}

#: The models in the row's order: the paper's, the seeded sphere, the tensor, the known response.
MODEL_ORDER = ("sphere", "seeded", "tensor", "tensor_seeded", "response")


def findings(results_dir: Path) -> list[dict]:
    return _grid(results_dir)


def _cell_text(cell: dict) -> str:
    seeds = len(cell["seeds"])
    walls = seeds - cell["completed"]
    text = f"{cell['model']} {1e3 * cell['mean_position_error_m']:.1f} mm"
    if cell.get("error_over_copper_sphere") is not None:
        text += f" ({cell['error_over_copper_sphere']:.1f}x)"
    if walls:
        text += f", wall hit in {walls}/{seeds}"
    return text


@from_results(SOURCE)
def _grid(results_dir: Path, data: dict) -> list[dict]:
    summary = data["summary"]
    cells = summary["cells"]
    parts = []
    for name, label in OBJECTS.items():
        own = [c for c in cells if c["object"] == name and c["actuation"] == "one_at_a_time"]
        own.sort(key=lambda c: MODEL_ORDER.index(c["model"]) if c["model"] in MODEL_ORDER else 99)
        if own:
            parts.append(f"{label}: " + ", ".join(_cell_text(c) for c in own))
    if not parts:
        return []
    reference = summary.get("copper_sphere_error_m")
    scope = (
        f"{data['trials_done']} of {data['planned_trials']} planned trials "
        f"({data['settings']['duration_s']:.0f} s each)"
    )
    ours = f"{scope}, one source at a time; Cu sphere " + (
        "n/a" if reference is None else f"{1e3 * reference:.2f} mm"
    )
    ours += "; " + "; ".join(parts)
    complete = data["trials_done"] >= data["planned_trials"]
    goals = summary["goals"]
    met = [g for g in goals if g["no_wall_hit"] and g.get("within_ratio", True)]
    return [
        {
            "section": "§6 (beyond) / models of the object",
            "paper": "§5.7: objects 'very distinct from a sphere' track poorly under the "
            "equivalent sphere (the frame 'about double' the sphere's error at best; the iron "
            "boxes fail); §6 proposes empirical nonspherical models and seeded parameters "
            "(not tried)",
            "ours": ours,
            "verdict": "partly" if met else "differs",
            "why": "the known response is the world's own at the tracker's pose (the upper bound "
            "of modelling); the seeded sphere starts at the sphere that best fits a response no "
            "sphere fits (the seed's residuals) and holds it there with its prior; the identified "
            "tensor carries the anisotropic induced dipole and the iron's pull, and seeded from "
            "the shape it starts near them; the row is one source at a time (the superposed "
            "cells, and the order-2 tensor where superposed order 1 misses, are in the JSON and "
            "the results page)" + ("" if complete else "; the grid is not complete"),
            "sources": [source(SOURCE)],
        }
    ]
