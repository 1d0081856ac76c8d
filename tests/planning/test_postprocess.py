"""The path post-processing (fingerlift.planning.postprocess), on toy problems with known answers."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerlift.planning.postprocess import minimum_turns, sequential_drop


def brute_force_min_segments(states, valid):
    k = len(states)
    best = {0: 0}
    for j in range(1, k):
        best[j] = min(best[i] + 1 for i in range(j) if (i == j - 1 or valid(states[i], states[j])))
    return best[k - 1]


@settings(max_examples=60, deadline=None)
@given(st.integers(3, 12), st.integers(0, 2**31))
def test_minimum_turns_is_optimal_and_a_subsequence(k, seed):
    rng = np.random.default_rng(seed)
    states = rng.uniform(0, 1, (k, 2))
    blocked = {(i, j) for i in range(k) for j in range(i + 2, k) if rng.random() < 0.5}
    valid = lambda a, b: (int(np.flatnonzero((states == a).all(1))[0]), int(np.flatnonzero((states == b).all(1))[0])) not in blocked  # noqa: E731
    mt = minimum_turns(states, valid)
    seq = sequential_drop(states, valid)
    for idx in (mt, seq):
        assert idx[0] == 0 and idx[-1] == k - 1 and idx == sorted(set(idx))
        assert all(j == i + 1 or valid(states[i], states[j]) for i, j in zip(idx[:-1], idx[1:]))
    assert len(mt) - 1 == brute_force_min_segments(states, valid)
    assert len(mt) <= len(seq)
