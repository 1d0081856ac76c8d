"""Post-processing of planned paths: fewer turns (Section III-D).

Both functions take the planner's states and a segment test ``valid(a, b) -> bool`` and
return indices into the states, always keeping the first and the last, so the result is
a subsequence of the input.
"""

from __future__ import annotations

import heapq
from typing import Callable

import numpy as np

SegmentTest = Callable[[np.ndarray, np.ndarray], bool]


def sequential_drop(states: np.ndarray, valid: SegmentTest) -> list[int]:
    """The paper's pass: drop state i when the segment from the last kept state to i+1 is valid.

    Linear in the number of states (one segment test per interior state).
    """
    keep = [0]
    for i in range(1, len(states) - 1):
        if not valid(states[keep[-1]], states[i + 1]):
            keep.append(i)
    if len(states) > 1:
        keep.append(len(states) - 1)
    return keep


def minimum_turns(states: np.ndarray, valid: SegmentTest) -> list[int]:
    """The fewest segments through the states: a shortest path on their visibility graph.

    States i < j are joined when the segment between them is valid; among the paths with
    the fewest segments, the shortest in Euclidean length is returned. Quadratic in the
    number of states (the planner's paths are short).
    """
    k = len(states)
    if k <= 2:
        return list(range(k))
    best = {0: (0, 0.0)}
    prev = {0: -1}
    heap = [(0, 0.0, 0)]
    while heap:
        hops, length, i = heapq.heappop(heap)
        if best.get(i, (np.inf, np.inf)) < (hops, length):
            continue
        if i == k - 1:
            break
        for j in range(i + 1, k):
            cand = (hops + 1, length + float(np.linalg.norm(states[j] - states[i])))
            if cand < best.get(j, (np.inf, np.inf)) and (j == i + 1 or valid(states[i], states[j])):
                best[j] = cand
                prev[j] = i
                heapq.heappush(heap, (*cand, j))
    out, i = [], k - 1
    while i >= 0:
        out.append(i)
        i = prev[i]
    return out[::-1]
