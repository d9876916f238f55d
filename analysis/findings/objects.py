"""Findings of §5.2 (Fig. 6), §5.6-5.8 (Figs. 13-21), detumbling and faults, against the paper.

Read by ``analysis.findings.results_against_paper`` (the format is in its docstring).  Every number below is
read from the result JSON named in the row's ``sources``; a row whose JSON is missing (e.g. a quick
reproduce run that did not make it) is left out.  ``earlier_world/`` of the results folders holds the same
experiments' JSON as committed before the exact world became every scenario's truth (the world was
then Table 1's "fea" set, the controller on "experiment"): the world is one of the unstated choices.
The sensitivity studies are in ``analysis/sensitivity/reexam_objects.py`` (JSON ``reexam_objects.json``).
"""

from __future__ import annotations

import math
from pathlib import Path

from analysis.common.findings import (
    earlier,
    earlier_text,
    from_results,
    load,
    mm,
    num,
    p_value,
    pct,
    source,
    study_text,
)

__all__ = ["findings"]


def _fig6_file(results_dir: Path) -> tuple[str, dict] | None:
    """The exact-world §5.2 JSON with the most poses, else the largest earlier run."""
    candidates = []
    for name in (
        "fig6_1000_exact.json",
        "fig6_1000_exact_partial.json",
        "fig6_model_comparison_partial.json",
        "fig6_model_comparison.json",
        "fig6_1000_partial.json",
    ):
        data = load(results_dir, name)
        if data is None:
            continue
        settings = data.get("settings") or {}
        exact = settings.get("truth_model") == "exact" or settings.get("world") == "exact"
        candidates.append((exact, _fig6_poses(data), name, data))
    if not candidates:
        return None
    _, _, name, data = max(candidates, key=lambda c: (c[0], c[1]))
    return name, data


def _fig6_poses(data: dict) -> int:
    if data.get("partial"):
        return int(data["complete_poses"])
    return int(data["settings"]["trials_per_configuration"])


def _fig6_unfinished(data: dict) -> bool:
    """A ``--partial`` summary is of a finished run when every planned pose is complete."""
    return bool(data.get("partial")) and data.get("complete_poses") != data.get("planned_poses")


def _fig6_world(data: dict) -> str:
    settings = data.get("settings") or {}
    truth = settings.get("truth_model") or settings.get("truth_and_controller_coefficients")
    controller = settings.get("controller_coefficients") or settings.get(
        "truth_and_controller_coefficients"
    )
    if truth is None:
        return "world not recorded in the JSON (the pre-`--world` fea run)"
    return f"{truth} world, controller on {controller}"


#: The exact-world 1000-pose run with the tracker's 20 s window (before Fig. 6 used 5 s).
FIG6_WINDOW20 = "fig6_1000_exact_window20.json"


def _fig6_parts(data: dict) -> list[str]:
    parts = []
    for key, label in (("2_sources", "2 sources"), ("4_sources", "4 sources")):
        s = data["summary"].get(key)
        if s is None:
            continue
        mw, paired = s["mann_whitney"], s["wilcoxon_paired"]
        parts.append(
            f"{label}: orientation p = {p_value(mw['orientation_path_length']['p_value'])} "
            f"(continuous shorter for {pct(paired['orientation_path_length']['share_continuous_shorter'])}"
            f" of poses), position p = {p_value(mw['position_path_length']['p_value'])}"
        )
    return parts


def _fig6(results_dir: Path) -> list[dict]:
    found = _fig6_file(results_dir)
    if found is None:
        return []
    name, data = found
    ours = (
        f"{_fig6_poses(data)} poses ({'partial run' if _fig6_unfinished(data) else 'full run'}), "
        f"{_fig6_world(data)}; " + "; ".join(_fig6_parts(data))
    )
    sources = [source(name)]
    earlier = load(results_dir, FIG6_WINDOW20)
    if earlier is not None and name != FIG6_WINDOW20:
        ours += (
            f"; the same {_fig6_poses(earlier)} poses with the tracker's earlier 20 s window "
            "(code of 20e77eb): " + "; ".join(_fig6_parts(earlier))
        )
        sources.append(source(FIG6_WINDOW20))
    reference = load(results_dir, "fig6_model_comparison.json")
    if name != "fig6_model_comparison.json" and reference is not None:
        s4 = reference["summary"].get("4_sources")
        if s4 is not None:
            ours += (
                f"; the {_fig6_poses(reference)}-pose run ({_fig6_world(reference)}), 4 sources: "
                f"orientation p = {p_value(s4['mann_whitney']['orientation_path_length']['p_value'])}, "
                f"position p = {p_value(s4['mann_whitney']['position_path_length']['p_value'])}"
            )
            sources.append(source("fig6_model_comparison.json"))
    study = load(results_dir, "reexam_objects.json")
    if study and "fig6_model_sets" in study:
        s = study["fig6_model_sets"]
        parts = [
            f"controller on {k}: continuous shorter in orientation for "
            f"{pct(v['share_continuous_shorter'])} (p = {p_value(v['orientation_p'])}), in position "
            f"for {pct(v['position_share_continuous_shorter'])} (p = {p_value(v['position_p'])})"
            for k, v in s["by_controller_set"].items()
            if v["share_continuous_shorter"] is not None
        ]
        if parts:
            ours += (
                f"; sensitivity ({s['poses']} poses, {s['sources']} sources, {s['world']} world, "
                f"{s['duration_s']:.0f} s): " + "; ".join(parts)
            )
            sources.append(source("reexam_objects.json"))
    return [
        {
            "section": "5.2 / Fig. 6",
            "paper": "1000 random 6-DOF poses, 2 and 4 sources: the continuous model gives "
            "significantly shorter paths (α = 0.05) than Pham et al. 2021",
            "ours": ours,
            "verdict": "partly",
            "why": "orientation agrees in every world and controller set tried; position does not "
            "differ when the controller's model matches the world (our Pham baseline is the same "
            "model restricted to three angles: the same force authority) and leans to the "
            "continuous model only under the mismatched experiment set, at α = 0.05 with 4 sources "
            "but not 2 in the 5 s-window run. The tracker's window (a choice) moves position's "
            "p-values across α and decides how many trials settle: the 20 s window, too long for "
            "the 10 µm sensor, left ~10x more trials unsettled",
            "sources": sources,
        }
    ]


@from_results("fig13_sources_6dof.json")
def _fig13(results_dir: Path, data: dict) -> list[dict]:
    s = data["summary"]
    counts = sorted(int(k.split("_")[0]) for k in s)
    lo, hi = s[f"{counts[0]}_sources"], s[f"{counts[-1]}_sources"]
    radii = [p[0] for p in hi["final_parameters_per_seed"]]
    ours = (
        f"{data['settings']['seeds']} seeds × {data['settings']['trial_length_s']:.0f} s: trajectory "
        f"error {mm(lo['trajectory_position_error_m']['time_mean_mean'])} ({counts[0]} sources) → "
        f"{mm(hi['trajectory_position_error_m']['time_mean_mean'])} ({counts[-1]}), "
        f"{math.degrees(hi['trajectory_orientation_error_rad']['time_mean_mean']):.1f}° with "
        f"{counts[-1]}; final radius estimates {1e3 * min(radii):.0f}–{1e3 * max(radii):.0f} mm "
        f"(true {1e3 * data['settings']['truth']['radius']:.0f})"
    )
    sources = [source("fig13_sources_6dof.json")]

    def error(summary, count):
        return mm(summary[f"{count}_sources"]["trajectory_position_error_m"]["time_mean_mean"])

    ours += earlier_text(
        results_dir,
        "fig13_sources_6dof.json",
        sources,
        lambda old: (
            f"; earlier fea world: {error(old['summary'], counts[0])}"
            f" → {error(old['summary'], counts[-1])}"
        ),
    )
    why = (
        "the trend and the 2-source task agree; six sources are not negligible because the "
        "radius estimate keeps wandering (an estimator limit, not authority)"
    )
    known = study_text(results_dir, "fig13_known", sources)
    if known is not None:
        ours += "; " + known["summary_text"]
        why = (
            "the trend and the 2-source task agree; six sources are not negligible: the "
            "estimator's wandering radius and the sensing noise (the scenarios' 0.5 mm / 5 mrad, "
            "a choice) each hold a share of the error, as the known-object and low-noise trials show"
        )
    return [
        {
            "section": "5.6 / Fig. 13",
            "paper": "6-DOF with 2–6 sources: error falls with the number of sources, negligible "
            "with six; two sources complete the task",
            "ours": ours,
            "verdict": "partly",
            "why": why,
            "sources": sources,
        }
    ]


def _object(data: dict, name: str) -> dict | None:
    return data["objects"].get(name)


def _obj_text(o: dict) -> str:
    fails = f", {o['failures']}/{o['trials']} hit the wall" if o["failures"] else ""
    return (
        f"{num(o['mean_position_error_mm']['mean'])} mm at {pct(o['saturation_fraction']['mean'])} "
        f"saturation{fails}"
    )


@from_results("fig14_nonspherical.json")
def _fig14(results_dir: Path, data: dict) -> list[dict]:
    src = [source("fig14_nonspherical.json")]
    old = earlier(results_dir, "fig14_nonspherical.json", src)
    study = load(results_dir, "reexam_objects.json")
    seeds = data["settings"]["seeds"]
    sphere = _object(data, "copper_sphere")
    rows = []
    solid = [
        n for n in ("copper_cuboid", "aluminum_cylinder", "aluminum_extrusions") if _object(data, n)
    ]
    errs = [_object(data, n)["mean_position_error_mm"]["mean"] for n in solid]
    errs = [e for e in errs if e is not None]
    if sphere is not None and errs:
        rows.append(
            {
                "section": "5.7 / Figs. 14–15",
                "paper": "solid cuboid and cylinder track like the spheres; the isolated "
                "extrusions nearly as well",
                "ours": f"exact (FEM) world, {seeds} seed{'s' if seeds != 1 else ''} × "
                f"{data['settings']['duration_s']:.0f} s: cuboid, cylinder, extrusions "
                f"{min(errs):.1f}–{max(errs):.1f} mm against the sphere's "
                f"{num(sphere['mean_position_error_mm']['mean'])} mm",
                "verdict": "agrees",
                "why": "a compact conductor's response is close to a sphere's; the adaptive "
                "radius and conductivity absorb the rest",
                "sources": src[:1],
            }
        )
    near = {n: o["nearest_two_sources_fraction"]["mean"] for n, o in data["objects"].items()}
    completed = [n for n, o in data["objects"].items() if not o["failures"]]
    if near.get("aluminum_cylinder") is not None and completed:
        rows.append(
            {
                "section": "5.7 / Fig. 17",
                "paper": "mostly the two sources nearest the object; occasionally the farthest",
                "ours": f"one of the nearest two is used {pct(near['aluminum_cylinder'])} of the "
                f"time for the cylinder, {pct(min(near[n] for n in completed if near[n] is not None))}–"
                f"{pct(max(near[n] for n in completed if near[n] is not None))} over the objects "
                "that completed",
                "verdict": "agrees",
                "why": "the wrench falls as ρ⁻⁷ (force) / ρ⁻⁶ (torque): the near sources have "
                "the authority; a far one is chosen for a direction the near ones cannot give",
                "sources": src[:1],
            }
        )
    scrap = _object(data, "copper_scrap")
    if scrap:
        ours = f"exact (FEM) world: {_obj_text(scrap)}"
        if sphere is not None:
            ours += f" (sphere {pct(sphere['saturation_fraction']['mean'])})"
        if old and "copper_scrap" in old["objects"]:
            ours += f"; earlier fea world: {_obj_text(old['objects']['copper_scrap'])}"
        sources = list(src)
        if study and "scrap" in study:
            ours += "; " + study["scrap"]["summary_text"]
            sources.append(source("reexam_objects.json"))
        rows.append(
            {
                "section": "5.7–5.8 / Figs. 14c, 18",
                "paper": "copper scrap failed all three trials (hit the wall), saturated 95 % of "
                "the time (sphere 5 %)",
                "ours": ours,
                "verdict": "differs",
                "why": (study or {})
                .get("scrap", {})
                .get(
                    "why",
                    "our scrap has the authority to track: its simulated response is far stronger "
                    "than the paper's hardware's",
                ),
                "sources": sources,
            }
        )
    frame = _object(data, "aluminum_structure")
    if frame:
        ours = f"exact (FEM) world: {_obj_text(frame)}"
        fail = [
            t for t in data["trials"] if t["object"] == "aluminum_structure" and not t["completed"]
        ]
        if fail:
            ours += f" (first at {min(t['end_time_s'] for t in fail):.0f} s)"
        if old and "aluminum_structure" in old["objects"]:
            ours += f"; earlier fea world (sphere lattice): {_obj_text(old['objects']['aluminum_structure'])}"
        rows.append(
            {
                "section": "5.7 / Fig. 14d",
                "paper": "aluminium frame: position error about double, orientation error ~10× "
                "the other objects', saturated 75 % of the time",
                "ours": ours,
                "verdict": "differs",
                "why": "on the FEM world the frame is one closed conducting loop, whose response "
                "no sphere model fits; on the sphere-lattice world it tracked",
                "sources": src,
            }
        )
    box = _object(data, "aluminum_box")
    irons = [n for n in ("aluminum_box_iron_12g", "aluminum_box_iron_40g") if _object(data, n)]
    if box:
        ours = f"exact (FEM) world: box {_obj_text(box)}" + "".join(
            f"; {n.split('_')[-1]} iron: {_obj_text(_object(data, n))}" for n in irons
        )
        box_sources = src[:1]
        why = (
            "the FEM world's iron (μr 200, non-conducting) is magnetised by the field, a "
            "time-averaged pull the controller does not model"
        )
        conducting = load(results_dir, "iron_conducting.json")
        if study and "iron_pull" in study:
            ours += "; " + study["iron_pull"]["summary_text"]
            box_sources = box_sources + [source("reexam_objects.json")]
        if conducting:
            ours += "; with a conducting insert (σ 1e7 S/m): " + conducting["summary_text"]
            box_sources = box_sources + [source("iron_conducting.json")]
            why = (
                "a soft-magnetic insert feels ∇⟨B²⟩, always toward the source: not net-zero. It "
                "grows as m² like the eddy force, so neither slower paths nor distance change the "
                "ratio; with soft iron's conductivity (skin depth ~3 mm at 15 Hz, resolved by the "
                "mesh) the pull stays, slightly larger against the box's eddy force, and the "
                "finding with it"
            )
        rows.append(
            {
                "section": "5.7 / Figs. 14f–h",
                "paper": "thin box poor only at the start; 12 g and 40 g of iron have no major "
                "effect (net-zero periodic forces)",
                "ours": ours,
                "verdict": "differs",
                "why": why,
                "sources": box_sources,
            }
        )
    return rows


def _case_text(name: str, case: dict) -> str:
    o, n = case["original"], case["new"]
    fails = f", {n['failures']}/{n['trials']} hit the wall" if n["failures"] else ""
    return f"{name}: {o['position_error_mm']['mean']:.1f} → {n['position_error_mm']['mean']:.1f} mm{fails}"


#: "Drastically improved" read as: the new mean position error at most this share of the
#: original's (and no new wall hit); within +-IMPROVED of it counts as "about the same".
IMPROVED = 0.8


def _change(case: dict) -> tuple[str, float]:
    """("wall" | "better" | "same" | "worse", new / original mean position error)."""
    o, n = case["original"], case["new"]
    ratio = n["position_error_mm"]["mean"] / o["position_error_mm"]["mean"]
    if n["failures"]:
        return "wall", ratio
    if ratio <= IMPROVED:
        return "better", ratio
    return ("worse" if ratio >= 1.0 / IMPROVED else "same"), ratio


@from_results("fig21_slower.json")
def _fig21(results_dir: Path, data: dict) -> list[dict]:
    cases = data["cases"]
    parts = [_case_text(k, v) for k, v in cases.items()]
    seeds = data["settings"]["seeds"]
    ours = f"exact (FEM) world, {seeds} seed{'s' if seeds != 1 else ''}: " + "; ".join(parts)
    sources = [source("fig21_slower.json")]
    ours += earlier_text(
        results_dir,
        "fig21_slower.json",
        sources,
        lambda old: (
            f"; earlier fea world ({old['settings']['seeds']} seeds): "
            + "; ".join(_case_text(k, v) for k, v in old["cases"].items())
        ),
    )
    change = {k: _change(v) for k, v in cases.items()}
    slow = {k.split("/", 1)[1]: c for k, c in change.items() if k.startswith("slow/")}

    def names(label):
        return ", ".join(
            f"{name} ({100 * (ratio - 1):+.0f} %)"
            for name, (c, ratio) in slow.items()
            if c == label
        )

    why = (
        f"reading 'drastically improved' as the error down to ≤ {IMPROVED:.0%} of the original "
        f"with no wall hit: the slower square improves {names('better') or 'no object'}"
        + (f"; about the same (within that band): {names('same')}" if names("same") else "")
        + (f"; worse: {names('worse')}" if names("worse") else "")
        + (
            f"; {', '.join(n for n, (c, _) in slow.items() if c == 'wall')} still hit the wall "
            "(the iron's own pull, row above, which no timing changes)"
            if names("wall")
            else ""
        )
    )
    strong, weak = cases.get("block_u_strong/aluminum_box"), cases.get("block_u_weak/aluminum_box")
    if strong and weak:
        s_mm = strong["new"]["position_error_mm"]["mean"]
        w_mm = weak["new"]["position_error_mm"]["mean"]
        why += (
            f". The box's strong initialisation gives {s_mm:.1f} mm on the block U against "
            f"{w_mm:.1f} mm from the weak one (the control the paper did not run)"
            + (
                f", and {strong['new']['failures']}/{strong['new']['trials']} hit the wall"
                if strong["new"]["failures"]
                else ""
            )
            + ": the initialisation is not what limits the box. On the FEM world the objects "
            "that track poorly do so for their model (the frame's closed loop, the iron's "
            "pull), which neither a slower path nor a start nearer the fit changes (one seed "
            "per case, as the refitted Fig. 14 run it compares with)"
        )
    better = [k for k, (c, _) in change.items() if c == "better"]
    verdict = "agrees" if len(better) == len(change) else ("partly" if better else "differs")
    return [
        {
            "section": "5.8 / Figs. 18–21",
            "paper": "the slower square (no approach, 2× slower) and strong initialisation: "
            '"drastically improved performance in all cases"',
            "ours": ours,
            "verdict": verdict,
            "why": why,
            "sources": sources,
        }
    ]


@from_results("detumble.json")
def _detumble(results_dir: Path, data: dict) -> list[dict]:
    st, s = data["settings"], data["summary"]
    ours = (
        f"{st['truth_model']} world, controller on {st['controller_coefficients']}, {st['trials']} "
        f"tumbles: 90 % of the spin gone in {s['6_sources']['time_to_90_percent_s']['mean']:.1f} s "
        f"(6 sources) / {s['4_sources']['time_to_90_percent_s']['mean']:.1f} s (4) against the "
        f"damping law's ln 10 / K_ω = {st['ideal_time_to_90_percent_s']:.1f} s"
    )
    sources = [source("detumble.json")]
    ours += earlier_text(
        results_dir,
        "detumble.json",
        sources,
        lambda old: (
            f"; earlier {old['settings'].get('truth_model', 'fea')} world (controller on "
            f"{old['settings'].get('controller_coefficients', 'experiment')}): "
            f"{old['summary']['6_sources']['time_to_90_percent_s']['mean']:.1f} s"
        ),
    )
    why = "the world gives more torque than the controller's model, so the commanded damping is exceeded"
    torque = study_text(results_dir, "detumble_torque", sources)
    if torque is not None:
        ours += "; " + torque["summary_text"]
        why = torque["why"]
    return [
        {
            "section": "§6 (beyond) / detumbling",
            "paper": "(not in the paper) detumbling by a commanded damping torque −K_ω ω",
            "ours": ours,
            "verdict": "partly",
            "why": why,
            "sources": sources,
        }
    ]


@from_results("faults.json")
def _faults(results_dir: Path, data: dict) -> list[dict]:
    s = data["summary"]
    knows = [v["mean_position_error_mm"] for k, v in s.items() if k.endswith("controller knows")]
    unaware = [
        v["mean_position_error_mm"] for k, v in s.items() if k.endswith("controller unaware")
    ]
    ours = (
        f"{data['settings']['seeds']} seeds × {data['settings']['duration_s']:.0f} s: one dead "
        f"source {min(knows):.1f}–{max(knows):.1f} mm if the controller knows (no fault "
        f"{s['no fault']['mean_position_error_mm']:.1f} mm), {min(unaware):.0f}–{max(unaware):.0f} mm if not"
    )
    sources = [source("faults.json")]
    blackouts = study_text(results_dir, "blackout_recovery", sources)
    if blackouts is not None:
        ours += "; camera blackouts: " + blackouts["summary_text"]
    else:
        ours += "; camera blackouts: mean recovery " + ", ".join(
            f"{v['recovery_time_s']:.0f} s ({k.split(': ')[1]})"
            for k, v in s.items()
            if k.startswith("camera") and v["recovery_time_s"] is not None
        )
    return [
        {
            "section": "beyond / faults",
            "paper": "(not in the paper) expected: a known dead source costs little; a blackout "
            "turns the field off (interlock) and the loop recovers",
            "ours": ours,
            "verdict": "agrees",
            "why": "a dead source costs little only when the controller leaves it out of Eq. 18; "
            "after a blackout the field is off and the raft coasts, so recovery scales with the "
            "drift; a 90 % dropout burst barely leaves the normal band, so its 'recovery time' "
            "measures noise (hence the single long seed)",
            "sources": sources,
        }
    ]


# The "choices" sensitivity study (reexam_objects): per README row, the section, the paper's claim,
# and the findings it reports, each with what the finding says in words.
_CHOICE_ROWS = (
    (
        "5.6 / Fig. 13: noise, gains",
        "error negligible with six sources; two sources complete the task, 'very similar' to six",
        (
            ("six_sources", "six sources are not negligible"),
            ("two_sources", "two sources complete the task (as the paper)"),
        ),
    ),
    (
        "5.7 / Fig. 14c: raft, noise, gains",
        "copper scrap failed all three trials at 95 % saturation",
        (("scrap", "the scrap tracks with low saturation"),),
    ),
    (
        "5.7 / Fig. 14d: raft, noise, gains",
        "aluminium frame: position error about double the other objects'",
        (("structure", "the frame's error is far more than double the sphere's"),),
    ),
    (
        "5.7 / Fig. 14g: noise, gains",
        "12 g of iron has no major effect",
        (("iron_12g", "the iron pulls the box into the wall"),),
    ),
    (
        "5.8 / Fig. 21: raft, noise, gains",
        "the slower square: drastically improved performance",
        (
            ("slower_copper_cuboid", "slowing down does not drastically improve the cuboid"),
            ("slower_aluminum_structure", "nor does it improve the frame"),
        ),
    ),
    (
        "beyond / low X: raft, noise, gains",
        "(no low-X object in the paper)",
        (("titanium", "a known titanium sphere saturates > 90 % yet tracks on the exact world"),),
    ),
)


_CHOICE_LABELS = {
    "6dof_6_sources": "6-DOF regulation",
    "copper_scrap": "Cu scrap",
    "aluminum_structure": "Al structure",
    "aluminum_box_iron_12g": "Al box + 12 g iron",
    "copper_cuboid": "Cu cuboid",
    "titanium_sphere": "known Ti sphere (r 20 mm)",
}


def _choice_metric(finding: str, study: dict, level: str) -> str:
    cases = study["cases"]
    entry = study["findings"][finding]
    row = cases[entry["case"]][level]
    ref = cases[entry["reference"]][level] if entry.get("reference") else None
    if finding in ("six_sources", "two_sources"):
        six, two = (row, ref) if finding == "six_sources" else (ref, row)
        return (
            f"{six['trajectory_position_error_mm']:.1f} mm (6 sources), "
            f"{two['trajectory_position_error_mm']:.1f} mm (2)"
        )
    text = f"{row['mean_position_error_mm']:.1f} mm at {pct(row['saturation_fraction'])}"
    if finding.startswith("slower_"):
        text = (
            f"{ref['mean_position_error_mm']:.1f} → {row['mean_position_error_mm']:.1f} mm "
            f"(×{row['mean_position_error_mm'] / ref['mean_position_error_mm']:.2f})"
        )
    if finding == "structure":
        text += (
            f", {row['mean_position_error_mm'] / ref['mean_position_error_mm']:.1f}× the sphere's"
        )
    if not row["completed"]:
        text += f", wall at {row['end_time_s']:.0f} s"
    return text


def _choices(results_dir: Path) -> list[dict]:
    study = (load(results_dir, "reexam_objects.json") or {}).get("choices")
    if not study:
        return []
    rows = []
    for section, paper, parts in _CHOICE_ROWS:
        parts = [(f, claim) for f, claim in parts if f in study["findings"]]
        if not parts:
            continue
        ours, why, failed = [], [], False
        for finding, claim in parts:
            entry = study["findings"][finding]
            levels = list(entry["survives_at"])
            if finding.startswith("slower_"):
                length = (
                    f"{study['slow_durations_s']['square']:.0f} s square vs "
                    f"{study['slow_durations_s']['slow']:.0f} s slower"
                )
            elif finding in ("six_sources", "two_sources"):
                length = f"{study['six_dof_duration_s']:.0f} s"
            else:
                length = f"{study['duration_s']:.0f} s"
            name = _CHOICE_LABELS.get(entry["case"].split("/")[0], entry["case"])
            text = f"{name}, 1 seed × {length}: " + "; ".join(
                f"{level}: {_choice_metric(finding, study, level)}" for level in levels
            )
            # Six- and two-source errors are listed once (under six_sources).
            if not (finding == "two_sources" and "six_sources" in dict(parts)):
                ours.append(text)
            fails = entry["fails_at"]
            failed = failed or bool(fails)
            # A finding that differs from the paper fails toward it; one that agrees (or has
            # no paper claim) just fails.
            one = len(fails) == 1
            toward = (
                f"break{'s' if one else ''} it (and the paper's claim)"
                if finding == "two_sources"
                else f"break{'s' if one else ''} it"
                if finding == "titanium"
                else f"move{'s' if one else ''} it toward the paper"
            )
            why.append(
                f"{claim} at every level"
                if not fails
                else f"{claim} except at {', '.join(fails)}, which {toward}"
            )
        tests = "; ".join(study["findings"][f]["test"] for f, _ in parts)
        # The low-X row has no paper claim: "partly" as findings_identification's low-X row.
        low_x = parts[0][0] == "titanium"
        verdict = "partly" if failed or low_x else "differs"
        rows.append(
            {
                "section": section,
                "paper": paper,
                "ours": " / ".join(ours),
                "verdict": verdict,
                "why": "; ".join(why)
                + (
                    ": the raft's mass, the sensing noise and the PD gains do not decide it"
                    if not failed
                    else ""
                )
                + f" (tests: {tests})",
                "sources": [source("reexam_objects.json")],
            }
        )
    return rows


def findings(results_dir: Path) -> list[dict]:
    """The rows of README's "Results against the paper" that this module owns."""
    results_dir = Path(results_dir)
    rows = []
    for part in (_fig6, _fig13, _fig14, _fig21, _choices, _detumble, _faults):
        rows += part(results_dir)
    return rows
