"""Findings of the §6 capabilities the paper proposes but did not try: slowing down when saturating
(§5.7's remark), the density as a third adaptive parameter and persistent excitation (§6).

Read by ``analysis.findings.results_against_paper`` (the format is in its docstring).  Every number is read
from ``analysis/sensitivity/results/time_scaling.json`` and ``analysis/sensitivity/results/identifiability.json``; a row
whose JSON is missing is left out.
"""

from __future__ import annotations

from pathlib import Path

from analysis.common.findings import load, source

__all__ = ["findings"]


def _adaptive(data: dict, name: str, config: str) -> dict:
    for row in data["adaptive"]:
        if row["object"] == name and row["config"] == config:
            return row
    raise KeyError(f"identifiability.json: no adaptive trial {name} / {config}")


def _time_scaling_row(data: dict) -> dict:
    cuboid = data["summary"]["copper_cuboid"]
    box = data["summary"]["aluminum_box"]
    speed = 2400.0 / data["settings"]["square_duration_s"]

    def done(row):
        value = row["completion_time_s"]
        return "not done" if value is None else f"done in {value:.0f} s"

    return {
        "section": "§6 (beyond) / slowing down when saturating",
        "paper": "§5.7: a trajectory the hardware cannot follow 'could be automatically accounted "
        "for by adjusting the time-parameterized trajectory online ... slowing down when "
        "saturating' (not tried; §5.8 slowed it by hand, x2)",
        "ours": f"square at {speed:.0f}x the paper's speed, exact world, adaptive: Cu cuboid path "
        f"error {cuboid['fixed']['mean_path_error_mm']:.1f} mm fixed ({done(cuboid['fixed'])}), "
        f"{cuboid['time_scaled']['mean_path_error_mm']:.1f} mm time-scaled "
        f"({done(cuboid['time_scaled'])}), {cuboid['hand_slowed']['mean_path_error_mm']:.1f} mm "
        f"hand-slowed ({done(cuboid['hand_slowed'])}); Al box saturated "
        f"{100 * box['time_scaled']['saturation_fraction']:.0f} % even slowed: "
        f"{box['time_scaled']['mean_path_error_mm']:.1f} mm, "
        f"{100 * box['time_scaled']['reference_progress']:.0f} % of the path in "
        f"{data['settings']['time_scaled_allowance']:g}x the time",
        "verdict": "partly",
        "why": "slowing clears saturation caused by speed (the cuboid: most of the hand-slowed gain "
        "for a fraction of its time) but not saturation caused by a wrong model or too little "
        "authority (the box from the weak initialisation, the 10 mm titanium sphere), where the "
        "clock sits at its floor (min_rate, a choice)",
    }


def _density_row(data: dict) -> dict:
    fixed = _adaptive(data, "aluminum_box", "fixed")
    free = _adaptive(data, "aluminum_box", "density")
    sphere = _adaptive(data, "copper_sphere", "density")
    return {
        "section": "§6 (beyond) / density as a third adaptive parameter",
        "paper": "§6: 'We could decouple these effects by including the spherical-object's density "
        "as a third adaptive parameter' (not tried)",
        "ours": f"thin-walled Al box, weak initialisation: saturation "
        f"{100 * fixed['saturation_fraction']:.0f} % -> {100 * free['saturation_fraction']:.0f} %, "
        f"mass error {100 * fixed['mass_error']:.0f} % -> {100 * free['mass_error']:.0f} %, "
        f"tracking {1e3 * fixed['mean_position_error_m']:.1f} -> "
        f"{1e3 * free['mean_position_error_m']:.1f} mm (density to "
        f"{free['median_parameters']['density']:.0f} kg/m^3); Cu sphere: density within "
        f"{100 * sphere['parameter_error']['density']:.0f} % of its prior",
        "verdict": "partly",
        "why": "it helps a hollow object whose equivalent density is no metal's (and depends on the "
        "density bounds, a choice); for the sphere a mini-batch pins the density down only to "
        "tens of percent (its Cramer-Rao relative std), looser than Eq. 25's prior, which keeps it",
    }


def _excitation_row(data: dict) -> dict:
    off = _adaptive(data, "copper_sphere", "fixed")
    on = _adaptive(data, "copper_sphere", "fixed+excitation")
    basins = {b["dither"]: b["models"]["fixed"] for b in data["basins"]}
    return {
        "section": "§6 (beyond) / persistent excitation",
        "paper": "§6: 'active learning, making control decisions specifically to help improve our "
        "understanding of the dynamics, might be helpful. This ties into ideas of persistent "
        "excitation' (not tried)",
        "ours": f"Cu sphere, weak initialisation, 3 mm / 0.1 rad dither: radius error "
        f"{100 * off['parameter_error']['radius']:.0f} % -> "
        f"{100 * on['parameter_error']['radius']:.0f} %, mass error "
        f"{100 * off['mass_error']:.0f} % -> {100 * on['mass_error']:.0f} % (tracking "
        f"{1e3 * off['mean_position_error_m']:.1f} -> {1e3 * on['mean_position_error_m']:.1f} mm "
        f"against the dithered reference); mini-batch information x"
        f"{basins[True]['information_minibatch']['smallest_eigenvalue'] / basins[False]['information_minibatch']['smallest_eigenvalue']:.1f}",
        "verdict": "agrees",
        "why": "the acceleration loss's information grows with the commands the dither makes the "
        "controller give; the estimate stops sliding along the (r, sigma) ridge",
    }


def findings(results_dir: Path) -> list[dict]:
    rows = []
    scaling = load(results_dir, "time_scaling.json")
    if scaling is not None and "copper_cuboid" in scaling["summary"]:
        rows.append(_time_scaling_row(scaling) | {"sources": [source("time_scaling.json")]})
    identifiability = load(results_dir, "identifiability.json")
    if identifiability is not None and len(identifiability["adaptive"]) >= 8:
        rows += [
            row(identifiability) | {"sources": [source("identifiability.json")]}
            for row in (_density_row, _excitation_row)
        ]
    return rows
