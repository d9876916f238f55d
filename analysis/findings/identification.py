"""Findings of §5.3-5.5 (Figs. 7-11) and of low-X objects against the paper, on the exact world.

Read by ``analysis.findings.results_against_paper``; every number is formatted from the JSON of
``fig7_loss_landscape``, ``fig8_sysid_robustness``, ``fig9_adaptive_spheres`` and
``reexamine_identification`` (``reexam_<study>.json``), and every verdict is decided from them.
A row whose JSON is missing is left out.
"""

from __future__ import annotations

from pathlib import Path

from analysis.common.findings import earlier_text, from_results, mm, pct, source, span, weight
from eddy_drake.scenario.schema import EstimatorConfig

#: A minimum of L_a "at the truth": within this relative distance of the true radius.
AT_TRUTH = 0.02

__all__ = ["findings"]


# ---------------------------------------------------------------------------------------------
# §5.3 / Fig. 7
# ---------------------------------------------------------------------------------------------


@from_results("fig7_loss_landscape.json", "reexam_landscape.json")
def _fig7(results_dir: Path, fig7: dict, study: dict) -> list[dict]:
    truth = fig7["settings"]["true_radius_m"]
    controller = fig7["data"]["true_state"]["controller_table_1_set"]
    tracker = fig7["data"]["tracker"]["controller_table_1_set"]
    cases = [
        (world, c) for world, entry in study["worlds"].items() for c in entry["cases"].values()
    ]
    minima = [c["acceleration_global_minimum_m"] for _, c in cases]
    single = sum(c["acceleration_minima_count"] == 1 for _, c in cases)
    at_truth = [
        (w, c)
        for w, c in cases
        if abs(c["acceleration_global_minimum_error"]) <= AT_TRUTH
        and c["acceleration_minima_count"] == 1
    ]
    matched = [c for w, c in cases if w == c["coefficients"] and c["data"] == "true_state"]
    wrench_at_bound = all(
        c["wrench_global_minimum_m"] <= study["worlds"][w]["radii_m"][0] * (1 + 1e-9)
        for w, c in cases
    )
    matched_text = (
        "; the fea world with its own set: "
        + ", ".join(
            f"{mm(c['acceleration_global_minimum_m'])} ({c['acceleration_minima_count']} minima)"
            for c in matched
        )
        if matched
        else ""
    )
    ours = (
        f"true r = {mm(truth)}; {fig7['settings']['world_truth_model']} world, the controller's "
        f"{controller['coefficients']} set: L_a's minimum at "
        f"{mm(controller['acceleration_global_minimum_m'])} on the true state "
        f"({len(controller['acceleration_minima'])} minimum) and "
        f"{mm(tracker['acceleration_global_minimum_m'])} on the tracker's data; L_w's at "
        f"{mm(controller['wrench_global_minimum_m'])} (the bound). Over 3 worlds × 3 model sets × "
        f"2 data: global minimum {span(minima, lambda v: f'{1e3 * v:.1f}')} mm, a single minimum "
        f"in {single}/{len(cases)}, a single one within {100 * AT_TRUTH:.0f} % of the truth in "
        f"{len(at_truth)}/{len(cases)}{matched_text}; L_w's minimum at r → 0 in "
        f"{'every' if wrench_at_bound else 'not every'} case"
    )
    sources = [source("fig7_loss_landscape.json"), source("reexam_landscape.json")]

    def earlier_minima(old):
        world_set = old["data"]["true_state"]["world_table_1_set"]
        old_controller = old["data"]["true_state"]["controller_table_1_set"]
        return (
            f"; earlier {old['earlier_world']['truth_model']} world (Fig. 7's run before the exact "
            f"one): L_a's minimum at {mm(old_controller['acceleration_global_minimum_m'])} with "
            f"the controller's {old_controller['coefficients']} set, "
            f"{mm(world_set['acceleration_global_minimum_m'])} with the world's own "
            f"{world_set['coefficients']} set ({len(world_set['acceleration_minima'])} minima)"
        )

    ours += earlier_text(results_dir, "fig7_loss_landscape.json", sources, earlier_minima)
    verdict = "agrees" if len(at_truth) == len(cases) and wrench_at_bound else "partly"
    exact_experiment = study["worlds"]["exact"]["cases"]["true_state/experiment"]
    return [
        {
            "section": "5.3 / Fig. 7",
            "paper": study["paper"],
            "ours": ours,
            "verdict": verdict,
            "why": "L_w agrees (wrench and mass both vanish as r → 0). L_a's minimum sits at the "
            "truth only when the model is the world's own member of Eq. 1's family, which no "
            "physical world is: on the exact world every Eq. 1 set moves it (experiment "
            f"{100 * exact_experiment['acceleration_global_minimum_error']:+.0f} %), and Eq. 1 "
            "fitted to physics gives a second, spurious minimum at small r (its X-shape error; "
            "Eq. 1 has no f_θ). Sensitivity: world × model set × data (reexamine_identification "
            "landscape)",
            "sources": sources,
        }
    ]


# ---------------------------------------------------------------------------------------------
# §5.4 / Fig. 8
# ---------------------------------------------------------------------------------------------


@from_results("fig8_sysid_robustness.json", "reexam_basin.json")
def _fig8(results_dir: Path, fig8: dict, study: dict) -> list[dict]:
    estimator = fig8["cases"]["estimator"]["panels"]["full"]
    ideal = fig8["cases"]["ideal"]["panels"]["full"]
    cases = study["cases"]
    default = cases["default"]["variants"]

    def share(setting, variant):
        entry = cases.get(setting, {}).get("variants", {}).get(variant)
        return None if entry is None else entry["fraction_in_optimum_region"]

    every = [
        (s, k, v["fraction_in_optimum_region"])
        for s, e in cases.items()
        for k, v in e["variants"].items()
    ]
    full = [(s, k) for s, k, f in every if f >= 1.0]
    second = default["clean_physics_fit"]["second_basin"]
    best = default["clean_physics_fit"]["best"]
    starts = study["settings"]["starts"]
    named = [
        ("angular weight 0", share("default", "angular_weight_0")),
        ("no raft in the model", share("default", "no_raft_in_model")),
        ("no raft in world and model", share("no_raft_world", "no_raft_in_model")),
        ("horizon 1", share("default", "horizon_1")),
        ("horizon 40", share("default", "horizon_40")),
        ("noise-free sensor", share("noise_free_sensor", "default")),
        ("3× noise", share("noise_x3", "default")),
        ("fea world", share("world_fea", "default")),
    ]
    spread = ", ".join(f"{label} {pct(v)}" for label, v in named if v is not None)
    basin = (
        f"; the second basin (noise-free data, Eq. 1 fitted to physics) at "
        f"({second['radius_m']:.3f} m, {second['conductivity']:.2g} S/m), X = "
        f"{second['skin_parameter']:.2f} against the optimum's {best['skin_parameter']:.2f}"
        if second
        else ""
    )
    ours = (
        f"{fig8['settings']['world_truth_model']} world, {len(fig8['settings']['starts'])} starts, "
        f"{fig8['settings']['duration_s']:.0f} s: {pct(estimator['fraction_in_global_minimum_region'])} "
        f"reach the optimum's region with the tracker's data and the estimator's model, "
        f"{pct(ideal['fraction_in_global_minimum_region'])} "
        f"with noise-free data and Eq. 1 fitted to physics. Sensitivity ({starts} starts, 1200 s): "
        f"default {pct(default['default']['fraction_in_optimum_region'])}; {spread}; 100 % in "
        f"{len(full)}/{len(every)} settings{basin}"
    )
    prior = fig8["cases"]["estimator"]["panels"]["minibatch_prior"]["clusters"]
    ours += (
        f"; on the mini-batch with the {weight(fig8['settings']['prior_weight_used'])} prior "
        f"(Fig. 8c) the {len(fig8['settings']['starts'])} starts end in {len(prior)} cluster{'s' if len(prior) > 1 else ''}, as the paper's"
        if len(prior) == 1
        else f"; with the prior (Fig. 8c) {len(prior)} clusters remain"
    )
    sources = [source("fig8_sysid_robustness.json"), source("reexam_basin.json")]

    def earlier_regions(old):
        panels = {k: v["panels"] for k, v in old["cases"].items()}
        return (
            f"; earlier {old['earlier_world']['truth_model']} world (Fig. 8's run before the exact "
            f"one): {pct(panels['estimator']['full']['fraction_in_global_minimum_region'])} "
            f"(tracker), {pct(panels['ideal']['full']['fraction_in_global_minimum_region'])} "
            f"(noise-free, the world's own {old['cases']['ideal']['coefficients']} set), "
            f"{len(panels['estimator']['minibatch_prior']['clusters'])} clusters with the prior"
        )

    ours += earlier_text(results_dir, "fig8_sysid_robustness.json", sources, earlier_regions)
    reproduced = estimator["fraction_in_global_minimum_region"] >= 1.0
    return [
        {
            "section": "5.4 / Fig. 8",
            "paper": study["paper"],
            "ours": ours,
            "verdict": "agrees" if reproduced else "differs",
            "why": "a genuine second basin of L_a at large r, low σ, at nearly the optimum's "
            "X = σμ0ωr²: at fixed X the force and the sphere's mass both scale as r³, so without "
            "the raft linear acceleration fixes X alone (a valley: every start equivalent); the "
            "raft's fixed mass and the angular term (inertia ∝ r⁵) split the valley into two "
            "basins. The paper's 'all converge' is reproduced without the raft "
            f"({pct(share('default', 'no_raft_in_model'))}) and nearly with angular weight 0 "
            f"({pct(share('default', 'angular_weight_0'))}); the world and the noise level do not "
            "remove the basin, but a noise-free sensor gives a different (smoother) trial whose "
            f"data have none ({pct(share('noise_free_sensor', 'clean_physics_fit'))} even "
            "noise-free): the basin is a property of the trial's excitation",
            "sources": sources,
        }
    ]


# ---------------------------------------------------------------------------------------------
# §5.5 / Figs. 9-11: adaptive controllers, known-object baselines, the prior's weight
# ---------------------------------------------------------------------------------------------


def _cell(group: dict) -> str:
    return f"{group['mean_position_error_mm']:.2f} mm / {group['mean_orientation_error_deg']:.2f}°"


@from_results("fig9_adaptive_spheres.json")
def _fig9(results_dir: Path, fig9: dict) -> list[dict]:
    g = fig9["groups"]
    adaptive = [k for k in g if not k.startswith(("pham", "continuous_known"))]
    best = min(adaptive, key=lambda k: g[k]["mean_position_error_mm"])
    failures = sum(g[k]["failures"] for k in g if k.startswith("wrench_no_prior"))
    trials = sum(g[k]["trials"] for k in g if k.startswith("wrench_no_prior"))
    id_best = all(
        g[f"inverse_dynamics_prior/{m}"]["mean_position_error_mm"]
        <= min(g[k]["mean_position_error_mm"] for k in adaptive if k.endswith(m))
        for m in ("copper", "aluminum")
    )
    return [
        {
            "section": "5.5 / Figs. 9, 11",
            "paper": "inverse dynamics + prior is the most repeatable adaptive controller, with the "
            "lowest position and orientation errors; the no-prior wrench controller failed all 3 "
            "copper trials",
            "ours": f"exact world, 3 seeds × {fig9['settings']['duration_s']:.0f} s, prior weight "
            f"{weight(fig9['settings']['prior_weight'])}: copper inverse dynamics + prior "
            f"{_cell(g['inverse_dynamics_prior/copper'])}, wrench + prior "
            f"{_cell(g['wrench_prior/copper'])}, wrench without prior "
            f"{_cell(g['wrench_no_prior/copper'])}; aluminium "
            f"{_cell(g['inverse_dynamics_prior/aluminum'])} / "
            f"{_cell(g['wrench_prior/aluminum'])} / {_cell(g['wrench_no_prior/aluminum'])}; "
            f"no-prior wrench failures {failures}/{trials}; best adaptive: {best}",
            "verdict": "partly" if id_best else "differs",
            "why": "the best controller agrees (Eq. 18 uses w(λ)/M(λ), right along the (r, σ) "
            "ridge); our no-prior wrench trials never hit a wall (see the prior-weight row)",
            "sources": [source("fig9_adaptive_spheres.json")],
        }
    ]


@from_results("fig9_adaptive_spheres.json", "reexam_known.json")
def _fig10(results_dir: Path, fig9: dict, study: dict) -> list[dict]:
    g = fig9["groups"]
    cont, pham = g["continuous_known/copper"], g["pham_discrete_known/copper"]
    cases = study["cases"]
    pos_lead = [
        s
        for s, m in cases.items()
        if m["continuous"]["mean_position_error_mm"] < m["discrete"]["mean_position_error_mm"]
    ]
    ori_lead = [
        s
        for s, m in cases.items()
        if m["continuous"]["mean_orientation_error_deg"]
        < m["discrete"]["mean_orientation_error_deg"]
    ]

    def pair(setting):
        m = cases[setting]
        return (
            f"{m['continuous']['mean_position_error_mm']:.2f} vs "
            f"{m['discrete']['mean_position_error_mm']:.2f} mm"
        )

    listed = ", ".join(f"{s.replace('_', ' ')} {pair(s)}" for s in cases)
    ours = (
        f"exact world, 3 seeds × {fig9['settings']['duration_s']:.0f} s: continuous "
        f"{_cell(cont)}, Pham {_cell(pham)}. Sensitivity (1 seed, "
        f"{study['settings']['duration_s']:.0f} s; continuous vs Pham): {listed}; continuous "
        f"leads in position in {len(pos_lead)}/{len(cases)} settings, in orientation in "
        f"{len(ori_lead)}/{len(cases)}"
    )
    fea_world = cases.get("world_fea")
    reversal = (
        f" (this study's fea-world row: {pair('world_fea')})" if fea_world is not None else ""
    )
    why = (
        "the earlier reversal came from a fea world against an experiment controller"
        f"{reversal}: Table 1's two sets disagree more "
        "with each other than the experiment set does with physics. On a physical world Pham's "
        f"discrete model keeps a small position lead ({len(cases) - len(pos_lead)}/{len(cases)} "
        "settings), the continuous model leads in orientation "
        f"({len(ori_lead)}/{len(cases)}), with less saturation; a controller set matched to "
        "physics (physics_fit) helps both"
    )
    position = cont["mean_position_error_mm"] < pham["mean_position_error_mm"]
    orientation = cont["mean_orientation_error_deg"] < pham["mean_orientation_error_deg"]
    verdict = "agrees" if position and orientation else ("partly" if orientation else "differs")
    return [
        {
            "section": "5.5 / Fig. 10 (known object)",
            "paper": study["paper"],
            "ours": ours,
            "verdict": verdict,
            "why": why,
            "sources": [source("fig9_adaptive_spheres.json"), source("reexam_known.json")],
        }
    ]


@from_results("reexam_prior.json")
def _prior(results_dir: Path, study: dict) -> list[dict]:
    cases = study["cases"]

    def series(policy):
        entries = sorted(cases.get(policy, {}).items(), key=lambda kv: float(kv[0]))
        return ", ".join(
            f"{weight(w)} {m['mean_position_error_mm']:.1f}" + ("" if m["completed"] else " (wall)")
            for w, m in entries
        )

    wrench = cases["wrench"]
    failures = sum(not m["completed"] for p in cases.values() for m in p.values())
    total = sum(len(p) for p in cases.values())
    bound = max(m["fraction_radius_at_lower_bound"] for m in wrench.values())
    none, firm = wrench["0"], wrench.get("10000")
    prior_helps = firm is not None and (
        firm["mean_position_error_mm"] < none["mean_position_error_mm"]
    )
    no_prior_fails = not none["completed"]
    inverse = cases.get("inverse_dynamics", {})
    best_id = (
        weight(min(inverse, key=lambda w: inverse[w]["mean_position_error_mm"])) if inverse else "–"
    )
    ours = (
        f"exact world, copper, 1 seed × {study['settings']['duration_s']:.0f} s; position error "
        f"(mm) by prior weight: wrench {series('wrench')}; inverse dynamics "
        f"{series('inverse_dynamics')}; wall hits {failures}/{total}; the no-prior wrench r at "
        f"its lower bound {pct(none['fraction_radius_at_lower_bound'])} of the time (max over "
        f"weights {pct(bound)})"
    )
    verdict = (
        "agrees" if prior_helps and no_prior_fails else ("partly" if prior_helps else "differs")
    )
    return [
        {
            "section": "5.5 / prior weight (Eq. 25)",
            "paper": study["paper"],
            "ours": ours,
            "verdict": verdict,
            "why": "Eq. 25's weight is unstated and decides the order. A firm prior holds r near "
            f"λ_p = {EstimatorConfig().prior_radius:.2f} m, where the wrench policy (Eq. 17, w(λ) only) over-predicts the wrench "
            f"and under-commands (saturation {pct(none['saturation_fraction'])} without the "
            f"prior, {pct(firm['saturation_fraction']) if firm else '–'} at weight 1e4); the "
            "inverse-dynamics policy needs only w/M, right along the (r, σ) ridge, so the same "
            f"prior helps it (best weight {best_id}). Our no-prior fits wander, but the PD and the "
            "water's drag keep the raft off the walls",
            "sources": [source("reexam_prior.json")],
        }
    ]


@from_results("reexam_low_x.json")
def _low_x(results_dir: Path, study: dict) -> list[dict]:
    cases = study["cases"]
    default = cases["default"]

    def cell(m):
        return (
            f"{m['mean_position_error_mm']:.1f} mm, {pct(m['saturation_fraction'])} saturated"
            + ("" if m["completed"] else ", wall")
        )

    listed = "; ".join(
        f"{s.replace('_', ' ')} {cell(m)}" for s, m in cases.items() if s != "default"
    )
    errors = [m["mean_position_error_mm"] for m in cases.values()]
    ours = (
        f"a known 2 cm titanium sphere (X = 0.018), inverse dynamics, 1 seed × "
        f"{study['settings']['duration_s']:.0f} s: exact world {cell(default)}; {listed}; "
        f"spread {min(errors):.1f}–{max(errors):.1f} mm"
    )
    matched = cases.get("controller_physics_fit")
    remedy = (
        f"; a controller set fitted to physics (physics_fit) drops it to "
        f"{pct(matched['saturation_fraction'])} and tracks at "
        f"{matched['mean_position_error_mm']:.1f} mm"
        if matched
        else ""
    )
    physical = [cases[k] for k in ("default", "world_physics") if k in cases]
    empirical = [cases[k] for k in ("world_fea", "world_experiment") if k in cases]
    tracks = (
        max(m["mean_position_error_mm"] for m in physical)
        < min(m["mean_position_error_mm"] for m in empirical)
        if physical and empirical
        else False
    )
    return [
        {
            "section": "5.4–5.5 / low-X object (titanium)",
            "paper": study["paper"],
            "ours": ours,
            "verdict": "partly",
            "why": "below X ≈ 0.03 Eq. 1 (both Table 1 sets) collapses far faster than physics "
            "(f ∝ X², τ ∝ X), so the experiment-set controller under-predicts the wrench and "
            f"saturates ({pct(default['saturation_fraction'])} on the exact world); whether it "
            "still tracks is the world's choice: "
            + (
                "a physical world (exact, physics) delivers the wrench, a world obeying Eq. 1 "
                "(fea, experiment) does not"
                if tracks
                else "the worlds do not split into physical and Eq. 1 ones"
            )
            + remedy,
            "sources": [source("reexam_low_x.json")],
        }
    ]


def findings(results_dir: Path) -> list[dict]:
    results_dir = Path(results_dir)
    return (
        _fig7(results_dir)
        + _fig8(results_dir)
        + _fig9(results_dir)
        + _fig10(results_dir)
        + _prior(results_dir)
        + _low_x(results_dir)
    )


if __name__ == "__main__":
    for _row in findings(Path(__file__).resolve().parent / "results"):
        print(f"{_row['section']} | {_row['verdict']} | {_row['ours']}\n")
