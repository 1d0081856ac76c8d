"""The edge check's least margin over a step (exact_edge._step_minimum) in scalar arithmetic
against the array expression it replaced: the same floats."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerlift.hollow.exact_edge import _step_minimum


def array_minimum(m0, dm0, m1, h):
    """The least value over [0, h] of m0 + dm0 s + c s^2 through m(h) = m1, as NumPy arrays."""
    c = (m1 - m0 - dm0 * h) / (h * h)
    low = np.minimum(m0, m1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(c > 0, -dm0 / (2 * c), np.nan)
        inside = (s > 0) & (s < h)
        vertex = m0 + dm0 * s + c * s * s
    return np.where(inside, np.minimum(low, vertex), low)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_step_minimum_is_the_array_expression(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        m0 = rng.normal(size=2) * 10.0 ** rng.integers(-8, 1)
        m1 = m0 + rng.normal(size=2) * 10.0 ** rng.integers(-10, 0)
        dm0 = rng.normal(size=2) * 10.0 ** rng.integers(-6, 2)
        if rng.random() < 0.1:
            m0[rng.integers(2)] = np.nan  # a finger without force
        if rng.random() < 0.05:
            dm0[:] = 0.0
        if rng.random() < 0.05:
            m1 = m0.copy()
        h = 2.0 ** -int(rng.integers(2, 13))
        got, want = _step_minimum(m0, dm0, m1, h), array_minimum(m0, dm0, m1, h)
        assert np.array_equal(got, want, equal_nan=True)
    # an interior minimum below both ends is found
    assert _step_minimum(np.array([1.0]), np.array([-6.0]), np.array([1.0]), 1.0)[0] == -0.5  # q = 1 - 6 s + 6 s^2
