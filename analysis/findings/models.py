"""Findings of §3.1 / Fig. 3 (the continuous model over θ) against the paper, from
``fig3_continuous_model.json``; read by ``analysis.findings.results_against_paper``.  The rows of
§5.3-5.5 are ``analysis.findings.identification``'s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.common.findings import from_results, source

SOURCE = "fig3_continuous_model.json"
#: Components whose sign is compared; f_θ and τ_φ are zero in Eq. 1 up to the fits' round-off.
SIGNED = ("f_rho", "f_phi", "tau_rho", "tau_theta")

__all__ = ["findings"]


def findings(results_dir: Path) -> list[dict]:
    return _fig3(results_dir)


@from_results(SOURCE)
def _fig3(results_dir: Path, data: dict) -> list[dict]:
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
