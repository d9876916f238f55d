"""Findings of §3.1 / Fig. 3 (the continuous model over θ) against the paper, from
``fig3_continuous_model.json``; read by ``analysis.findings.results_against_paper``.

Also stand-in rows (``fallback``) for §5.3-5.5 from their scripts' JSON, dropped by the generator as
soon as the sections' own findings module (issue 13, identification) provides rows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.common.findings import load, pct, source

SOURCE = "fig3_continuous_model.json"
#: Components whose sign is compared; f_θ and τ_φ are zero in Eq. 1 up to the fits' round-off.
SIGNED = ("f_rho", "f_phi", "tau_rho", "tau_theta")

__all__ = ["findings"]


def _fallbacks(results_dir: Path) -> list[dict]:
    rows = []
    fig7 = load(results_dir, "fig7_loss_landscape.json")
    if fig7 is not None:
        w = fig7["data"]["true_state"]["world_table_1_set"]
        rows.append(
            {
                "section": "5.3 / Fig. 7",
                "paper": "L_a has one minimum, at the true radius; L_w's global minimum is r = 0, "
                "with the gradient pointing there over a substantial region",
                "ours": f"L_a's global minimum at {1e3 * w['acceleration_global_minimum_m']:.2f} mm "
                f"(true {1e3 * fig7['settings']['true_radius_m']:.0f}); L_w's at "
                f"{1e3 * w['wrench_global_minimum_m']:.0f} mm (the bound), gradient toward it up to "
                f"{1e3 * w['wrench_gradient_toward_zero_up_to_m']:.0f} mm",
                "verdict": "agrees",
                "why": "the wrench and the mass matrix both vanish as r → 0",
                "sources": [source("fig7_loss_landscape.json")],
                "fallback": True,
            }
        )
    fig8 = load(results_dir, "fig8_sysid_robustness.json")
    if fig8 is not None:
        panels = fig8["cases"]["estimator"]["panels"]
        ideal = fig8["cases"]["ideal"]["panels"]
        rows.append(
            {
                "section": "5.4 / Fig. 8",
                "paper": "all 100 random starts reach the global minimum",
                "ours": f"{pct(panels['full']['fraction_in_global_minimum_region'])} of starts "
                f"reach it ({pct(ideal['full']['fraction_in_global_minimum_region'])} with perfect "
                f"data); {pct(panels['full']['fraction_at_a_bound'])} stop at a bound; with the "
                f"prior {pct(panels['minibatch_prior']['fraction_at_a_bound'])} at a bound",
                "verdict": "differs",
                "why": "a genuine second basin of L_a at large r, low σ",
                "sources": [source("fig8_sysid_robustness.json")],
                "fallback": True,
            }
        )
    fig9 = load(results_dir, "fig9_adaptive_spheres.json")
    if fig9 is not None:
        g = fig9["groups"]

        def cell(key):
            return f"{g[key]['mean_position_error_mm']:.2f} mm / {g[key]['mean_orientation_error_deg']:.2f}°"

        rows.append(
            {
                "section": "5.5 / Figs. 9–11",
                "paper": "inverse dynamics + prior is the best adaptive controller; the no-prior "
                "wrench trials failed",
                "ours": f"copper: inverse dynamics + prior {cell('inverse_dynamics_prior/copper')}, "
                f"wrench + prior {cell('wrench_prior/copper')}, wrench without prior "
                f"{cell('wrench_no_prior/copper')} "
                f"({sum(v['failures'] for k, v in g.items() if k.startswith('wrench_no_prior'))} "
                f"failures); known object: continuous {cell('continuous_known/copper')}, Pham "
                f"{cell('pham_discrete_known/copper')}",
                "verdict": "partly",
                "why": "the best controller agrees; our no-prior wrench trials never fail",
                "sources": [source("fig9_adaptive_spheres.json")],
                "fallback": True,
            }
        )
    return rows


def findings(results_dir: Path) -> list[dict]:
    return _fig3(results_dir) + _fallbacks(results_dir)


def _fig3(results_dir: Path) -> list[dict]:
    data = load(results_dir, SOURCE)
    if data is None:
        return []
    models = data["models"]
    agree = total = 0
    for component in SIGNED:
        values = np.array([models[m][component] for m in models])
        tiny = 1e-9 * np.abs(values).max()
        signs = np.sign(np.where(np.abs(values) > tiny, values, 0.0))
        agree += int(np.all(signs == signs[0], axis=0).sum())
        total += signs.shape[1]
    ratios = data["physics_over_empirical_at_canonical_positions"]
    spans = "; ".join(
        f"first principles / {name} {min(r.values()):.2f}–{max(r.values()):.2f}"
        for name, r in ratios.items()
    )
    return [
        {
            "section": "3.1 / Fig. 3",
            "paper": "the continuous-in-position model (Eqs. 2–7) follows the FEA over θ = 0–180°",
            "ours": f"signs of f_ρ, f_φ, τ_ρ, τ_θ agree across {', '.join(models)} at "
            f"{agree}/{total} (component, θ) points; canonical magnitudes: {spans}",
            "verdict": "agrees",
            "why": "same shape over θ; the two Table-1 sets differ from first principles in "
            "magnitude (the world-vs-controller mismatch of §5.5)",
            "sources": [source(SOURCE)],
        }
    ]
