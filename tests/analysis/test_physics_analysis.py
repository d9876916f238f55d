"""The Fig. 3 and model-comparison analysis scripts: outputs exist and hold the right numbers."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

ANALYSIS = Path(__file__).resolve().parents[2] / "analysis" / "paper"
MU0 = 4e-7 * math.pi


def load(name):
    spec = importlib.util.spec_from_file_location(name, ANALYSIS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_fig3_main_writes_png_and_json_with_13_angles(tmp_path):
    png = load("fig3_continuous_model").main(["--out", str(tmp_path)])
    assert png == tmp_path / "fig3_continuous_model.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    record = json.loads((tmp_path / "fig3_continuous_model.json").read_text())
    assert record["theta_deg"] == [15.0 * k for k in range(13)]
    fea = record["models"]["fea"]
    assert all(len(values) == 13 for values in fea.values())
    # f_rho at theta = 0 for the FEA set, Table 1 row 1 by hand: X = sigma mu0 f r^2.
    x = 5.8e7 * MU0 * 10.0 * 0.05**2
    by_hand = (430.0 * x) ** (2.95 * x**-0.101) * 10**-9.26 * MU0 * 200.0**2 / (10.0**7 * 0.05**4)
    assert math.isclose(fea["f_rho"][0], by_hand, rel_tol=1e-10)
    # Eqs. 3 and 7 in the empirical models; the physics model's tau_phi is zero too.
    assert np.allclose(fea["f_theta"], 0.0) and np.allclose(fea["tau_phi"], 0.0)
    assert np.allclose(record["models"]["physics"]["tau_phi"], 0.0, atol=1e-20)
    assert 0.5 < record["physics_over_empirical_at_canonical_positions"]["fea"]["f_phi_90"] < 2


def test_model_comparison_table_ratios_depend_on_x_only(tmp_path):
    text = load("model_comparison_table").main(["--out", str(tmp_path)])
    record = json.loads((tmp_path / "model_comparison_table.json").read_text())
    assert record["max_relative_spread_over_distance_ratio"] < 1e-12
    ratios = np.array(record["ratios"]["fea"])
    assert ratios.shape == (5, 5, 5) and np.all(ratios > 0)
    assert text.count("\n| ") == 6  # header + 5 rows of X (the separator starts with "|-")


@pytest.mark.slow
def test_exact_sphere_comparison_quick_run_and_its_limits(tmp_path):
    from analysis.beyond import exact_sphere_comparison

    record = exact_sphere_comparison.main(["--quick", "--out", str(tmp_path)])
    assert (tmp_path / "exact_sphere_comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    on_disk = json.loads((tmp_path / "exact_sphere_comparison.json").read_text())
    assert on_disk["components"] == record["components"]
    over_distance = record["over_distance_ratio"]
    ratios = np.array(over_distance["ratios"]["physics"])  # [rho/r][component]
    distance_ratios = over_distance["distance_ratios"]
    # the dipole-order model is the far-field limit of the exact sphere: within 1 % at rho/r = 20,
    # with errors shrinking monotonically outwards ...
    assert np.all(np.abs(ratios[distance_ratios.index(20.0)] - 1.0) < 0.01)
    errors = np.abs(ratios - 1.0).max(axis=1)
    assert np.all(np.diff(errors) < 0)
    # ... and under-predicts every component in the near field (§2.1)
    assert np.all(ratios[distance_ratios.index(1.5)] < 1.0)
    # the exact magnitudes are positive (the Fig. 2 directions)
    assert np.all(np.array(over_distance["exact_magnitudes"]) > 0)
