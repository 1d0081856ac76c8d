"""Witness polylines from rest to the goal, every segment exactly valid (step 4 of
:mod:`fingerlift.hollow.certify`)."""

from __future__ import annotations

import numpy as np

from ..motion import check_segment, segments_valid
from . import kernels
from .bounds import CHILD
from .tree import CellTree


def _polyline_valid(space, pts: np.ndarray) -> bool:
    return all(check_segment(space, a, b).valid for a, b in zip(pts[:-1], pts[1:]))


def _shortcut(space, pts: np.ndarray) -> np.ndarray:
    """Greedy: from each kept point jump to the farthest later point with a valid segment."""
    out, i, n = [0], 0, len(pts)
    while i < n - 1:
        for j in range(n - 1, i, -1):
            if j == i + 1 or check_segment(space, pts[i], pts[j]).valid:
                out.append(j)
                i = j
                break
    return pts[out]


def cheap_witness(space, goal_psi: np.ndarray) -> np.ndarray | None:
    """The straight segment, then two-segment polylines through the start cone's most interior ray."""
    zero = np.zeros(4)
    if check_segment(space, zero, goal_psi).valid:
        return np.array([zero, goal_psi])
    q0, margin = space.start_cone()
    if not margin > space.rtol:
        return None
    scale = float(np.linalg.norm(space.U.T @ goal_psi))
    for s in (0.02, 0.1, 0.3, 0.6, 1.0):
        mid = space.U @ (q0 * s * scale)
        if check_segment(space, zero, mid).valid and check_segment(space, mid, goal_psi).valid:
            return np.array([zero, mid, goal_psi])
    return None


def lift_off_witness(space, tree: CellTree, T: np.ndarray, goal_psi: np.ndarray, bounded: bool = False
                      ) -> np.ndarray | None:
    """:func:`roadmap_witness` to any valid lift-off state: the roadmap searched towards the cells
    of the line whose cone constraints hold throughout, its last point joined to the line's point
    in that cell (both ends have support forces >= 0 and the cell is cone-valid, so the segment
    is valid; it is tested exactly anyway). ``bounded``: only cells meeting the line inside the
    box. The polyline, ending on the line, or None."""
    wc, d = tree.forms.line
    ids = np.flatnonzero(tree.leaf & (tree.lift_in if bounded else tree.lift))
    if not len(ids):
        return None
    m, h = tree.geometry(tree.lev[ids], tree.ijk[ids])
    # the line's point nearest each cell's centre (in w), then clipped into the cell
    beta = ((m - wc) @ d) / (d @ d)
    x = np.clip(wc + beta[:, None] * d, m - h[:, None], m + h[:, None])
    beta = ((x - wc) @ d) / (d @ d)
    ends = (wc + beta[:, None] * d) @ T.T
    ok = (space.constraints(ends) >= -space.rtol).all(axis=1)
    if not ok.any():
        return None
    target = np.full(len(tree.lev), -1, np.int64)
    target[ids[ok]] = np.flatnonzero(ok)
    return roadmap_witness(space, tree, T, goal_psi, (target, ends))


def roadmap_witness(space, tree: CellTree, T: np.ndarray, goal_psi: np.ndarray, lift=None) -> np.ndarray | None:
    """A polyline over the whole tree, every segment exactly valid, or None.

    With ``lift`` = (target (cells,) int, ends (t, 4)): a node of a cell whose target is >= 0 is
    also an end, joined to its lift-off state ``ends[target]`` when that segment is valid.

    Each kept leaf contributes its most interior valid candidate point (centre, children's
    centres, points near the corners); touching cells' points are joined when the segment between
    them is exactly valid, rest to every point it sees, every point to the goal when it sees it.
    The graph is searched breadth first from rest, testing the segments (batched exact tests)
    only as the search reaches them, one frontier at a time: the goal is found exactly when it is
    connected to rest in the whole graph, at the cost of the segments of rest's part alone (where
    no path exists, rest's part is small). The chain of hops found is shortcut.
    """
    from scipy.sparse import csr_matrix

    ids = tree.kept_leaves()
    # each cell's point and whether rest sees it never change: computed once per cell, over all tries
    cache = tree.witness_cache
    if len(cache["pt"]) < len(tree.lev):
        grow = len(tree.lev) - len(cache["pt"])
        cache["pt"] = np.concatenate([cache["pt"], np.zeros((grow, 4))])
        cache["state"] = np.concatenate([cache["state"], np.full(grow, -1, np.int8)])  # -1: not computed
    todo = ids[cache["state"][ids] < 0]
    if len(todo):
        m, h = tree.geometry(tree.lev[todo], tree.ijk[todo])
        offs = np.vstack([np.zeros(3), 0.5 * (2 * CHILD - 1), 0.9 * (2 * CHILD - 1)])
        psi, slack = kernels.witness_slack(space, m, h, offs, T)  # psi = T (m + h offs), the least constraint
        best = np.argmax(slack, axis=1)
        ok = slack[np.arange(len(todo)), best] >= 0
        cache["pt"][todo] = psi[np.arange(len(todo)), best]
        cache["state"][todo] = 0  # 0: no valid point, 1: a point rest does not see, 2: a point rest sees
        sees = np.zeros(len(todo), bool)
        sees[ok] = segments_valid(space, np.zeros((int(ok.sum()), 4)), cache["pt"][todo[ok]])
        cache["state"][todo[ok]] = np.where(sees[ok], 2, 1)
    state = cache["state"][ids]
    has = state > 0
    node = np.full(len(tree.lev), -1, np.int64)
    node[ids[has]] = np.arange(int(has.sum()))
    pts = cache["pt"][ids[has]]
    seen_rest = state[has] == 2
    n = len(pts)
    if n == 0:
        return None
    u, v = node[tree.eu[tree.alive]], node[tree.ev[tree.alive]]
    keep = (u >= 0) & (v >= 0)
    u, v = u[keep], v[keep]
    adj = csr_matrix((np.ones(2 * len(u), np.int8), (np.concatenate([u, v]), np.concatenate([v, u]))), shape=(n, n))
    adj.sum_duplicates()
    pred = np.full(n, -2, np.int64)  # -2 unseen, -1 joined to rest, else the previous node
    pred[seen_rest] = -1
    frontier = np.flatnonzero(seen_rest)
    last = -1
    end_psi = goal_psi
    cell_of = ids[has]
    while len(frontier):
        to_goal = segments_valid(space, pts[frontier], np.broadcast_to(goal_psi, (len(frontier), 4)))
        if to_goal.any():
            last = int(frontier[np.argmax(to_goal)])
            break
        if lift is not None:
            tgt = lift[0][cell_of[frontier]]
            at = np.flatnonzero(tgt >= 0)
            if len(at):
                okl = segments_valid(space, pts[frontier[at]], lift[1][tgt[at]])
                if okl.any():
                    i = int(np.argmax(okl))
                    last, end_psi = int(frontier[at[i]]), lift[1][tgt[at[i]]]
                    break
        # the frontier's touching neighbours not reached yet, each edge tested once
        starts, ends = adj.indptr[frontier], adj.indptr[frontier + 1]
        counts = ends - starts
        src = np.repeat(frontier, counts)
        dst = adj.indices[np.repeat(ends - counts.cumsum(), counts) + np.arange(counts.sum())] if len(src) else src
        new = pred[dst] == -2
        src, dst = src[new], dst[new]
        ok = segments_valid(space, pts[src], pts[dst]) if len(src) else np.zeros(0, bool)
        src, dst = src[ok], dst[ok]
        dst, first = np.unique(dst, return_index=True)  # the first valid edge reaching each new node
        pred[dst] = src[first]
        frontier = dst
    if last < 0:
        return None
    chain, i = [end_psi], last
    while i >= 0:
        chain.append(pts[i])
        i = int(pred[i])
    chain.append(np.zeros(4))
    path = np.array(chain[::-1])
    if not _polyline_valid(space, path):  # the batched and the scalar test agree; be sure
        return None
    return _shortcut(space, path)

