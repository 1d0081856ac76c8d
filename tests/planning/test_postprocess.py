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


def test_the_papers_pass_keeps_every_other_state_when_segments_span_two_states():
    """valid(i, j) iff j - i <= 2: the pass drops state i when the last kept state sees i + 1, so it
    keeps 0, 2, 4, ... and the last state, ceil((k - 1) / 2) segments, which is the fewest."""
    for k in range(2, 12):
        states = np.column_stack([np.arange(k, dtype=float), np.zeros(k)])
        valid = lambda a, b: b[0] - a[0] <= 2  # noqa: E731
        keep = sequential_drop(states, valid)
        assert keep == sorted(set(list(range(0, k - 1, 2)) + [k - 1]))
        assert len(minimum_turns(states, valid)) == len(keep) == -(-(k - 1) // 2) + 1


def test_one_valid_segment_keeps_only_the_ends_and_short_paths_are_kept_whole():
    states = np.random.default_rng(3).uniform(0, 1, (7, 2))
    always = lambda a, b: True  # noqa: E731
    assert sequential_drop(states, always) == minimum_turns(states, always) == [0, 6]
    assert sequential_drop(states[:1], always) == minimum_turns(states[:1], always) == [0]
    assert minimum_turns(states[:2], lambda a, b: False) == [0, 1]


def test_among_the_fewest_segments_the_shortest_path_is_kept():
    """Two paths of two segments, 0-1-3 (about 10.2 long) and 0-2-3 (about 2.01): the shorter wins."""
    states = np.array([[0.0, 0.0], [1.0, 5.0], [1.0, 0.1], [2.0, 0.0]])
    blocked = {(0, 3)}
    index = {tuple(p): i for i, p in enumerate(states)}
    valid = lambda a, b: (index[tuple(a)], index[tuple(b)]) not in blocked  # noqa: E731
    assert minimum_turns(states, valid) == [0, 2, 3]
