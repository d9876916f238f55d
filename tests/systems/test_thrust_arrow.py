"""The thrust arrow's length: logarithmic in |f| between the smallest and the largest force."""

import pytest

from eddy_drake.systems.thrust_arrow import THRUST_BASE_M, THRUST_SPAN_M, thrust_arrow_length


def test_the_arrow_spans_the_decades_between_the_bit_and_the_limit():
    # 2 uN (1 uN s over 0.5 s) to 20 mN: four decades; 20 uN is one quarter of the span.
    assert thrust_arrow_length(2e-6, 2e-6, 2e-2) == THRUST_BASE_M
    assert thrust_arrow_length(1e-9, 2e-6, 2e-2) == THRUST_BASE_M
    assert thrust_arrow_length(2e-5, 2e-6, 2e-2) == pytest.approx(THRUST_BASE_M + THRUST_SPAN_M / 4)
    assert thrust_arrow_length(2e-2, 2e-6, 2e-2) == pytest.approx(THRUST_BASE_M + THRUST_SPAN_M)
    assert thrust_arrow_length(1.0, 2e-6, 2e-2) == pytest.approx(THRUST_BASE_M + THRUST_SPAN_M)
