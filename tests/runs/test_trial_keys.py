"""Trial keys are the same on every machine: floats a few ulps apart share one, typed floats keep theirs."""

import numpy as np

from eddy_drake.runs.sweep_spec import trial_key

RESOLVED = """trajectory: !Regulate
  initial_position: [-0.0095713579, -0.00254566195, -0.0146072456]
  initial_rotation_vector: [{x!r}, -1.97294114, -1.24015553]
simulation:
  duration_s: 600.0
  seed: 0
"""
FUNCTION = "analysis.fig6_model_comparison:trial"


def test_a_key_of_typed_floats_is_what_it_was_before_rounding():
    # The key the committed fig6 trials were stored under for these inputs.
    key = trial_key(RESOLVED.format(x=-1.25148239), 0, FUNCTION, {"hold_s": 100.0})
    assert key == "929b7b946397c2400b7f"


def test_computed_floats_a_few_ulps_apart_share_a_key():
    computed = float(np.arccos(-0.31531) - 3.0)  # a value a libm may round either way
    keys = {
        trial_key(RESOLVED.format(x=x), 0, FUNCTION, {"hold_s": 100.0, "scale": x})
        for x in (computed, float(np.nextafter(computed, 0.0)), float(np.nextafter(computed, -1e9)))
    }
    assert len(keys) == 1


def test_a_different_value_has_a_different_key():
    a = trial_key(RESOLVED.format(x=-1.25148239), 0, FUNCTION, {})
    assert a != trial_key(RESOLVED.format(x=-1.25148238), 0, FUNCTION, {})
    assert a != trial_key(RESOLVED.format(x=-1.25148239), 1, FUNCTION, {})
