"""Content keys round computed floats and leave typed ones alone (``eddy_drake.common.content_keys``)."""

import numpy as np

from eddy_drake.common import content_keys


def test_a_float_with_few_digits_is_kept_exactly():
    for value in (0.02, -0.08, 5.8e7, 1e-9, 15.0, 0.123456789012, float("inf")):
        assert content_keys.key_float(value) == value


def test_floats_a_few_ulps_apart_share_a_key():
    value = -0.019913018243507982  # a scrap offset: one BLAS kernel's last bits
    neighbours = [value, np.nextafter(value, 1.0), np.nextafter(value, -1.0)]
    assert len({content_keys.key_float(v) for v in neighbours}) == 1


def test_key_data_rounds_nested_floats_and_keeps_the_rest():
    data = {"a": [0.1 + 0.2, np.float64(1.0) / 3.0], "b": ("x", 3, True), "c": np.array([0.5])}
    assert content_keys.key_data(data) == {
        "a": [0.3, 0.333333333333],
        "b": ["x", 3, True],
        "c": [0.5],
    }


def test_key_text_rewrites_only_long_float_literals():
    text = "offset: [0.30000000000000004, -0.08, 1e-09]\nname: v1.2 seed: 12345678901234567\n"
    assert content_keys.key_text(text) == (
        "offset: [0.3, -0.08, 1e-09]\nname: v1.2 seed: 12345678901234567\n"
    )
    assert content_keys.key_text("x: 2.0000000000000004e-05") == "x: 2e-05"
