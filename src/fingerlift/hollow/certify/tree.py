"""The octree of cells over w in [-1, 1]^3, its touching graph, the cheapest chains of kept cells and
the linear heights on the start's group (step 3 of :mod:`fingerlift.hollow.certify`)."""

from __future__ import annotations

import numpy as np

from . import kernels
from .bounds import CHILD, FULL, PAIRS, REMOVED, CellForms

_EPS = np.finfo(float).eps


def touching(lev_a, ijk_a, lev_b, ijk_b) -> np.ndarray:
    """Whether closed dyadic cells (level, ijk) a[n] and b[n] intersect (faces, edges, corners)."""
    level = np.maximum(lev_a, lev_b)
    sa, sb = (level - lev_a)[:, None], (level - lev_b)[:, None]
    alo, blo = ijk_a << sa, ijk_b << sb
    ahi, bhi = alo + (np.int64(1) << sa), blo + (np.int64(1) << sb)
    return np.all((alo <= bhi) & (blo <= ahi), axis=1)


class CellTree:
    """Leaves of an octree over w in [-1, 1]^3 and the touching graph of the kept ones.

    Cell n is the cube of level lev[n] and integer position ijk[n]: w_a in
    [-1 + 2 ijk_a / 2^lev, -1 + 2 (ijk_a + 1) / 2^lev]. Edges join kept leaves whose closed cubes
    intersect; they are kept as arrays (u < v) with an alive flag, and when a cell is split its
    children's edges are found among its siblings and its neighbours' (children), vectorized.
    """

    def __init__(self, forms: CellForms, level: int):
        self.forms = forms
        n = 1 << level
        ijk = np.array(np.meshgrid(*(np.arange(n),) * 3, indexing="ij")).reshape(3, -1).T.astype(np.int64)
        self.lev = np.full(len(ijk), level, np.int64)
        self.ijk = ijk
        self.status, self.proofs = self._classify(self.lev, ijk)
        self.edge, self.line, self.line_in, self.lift, self.lift_in, self.out = self._flags(self.lev, ijk)
        self.leaf = np.ones(len(ijk), bool)
        # the uniform grid's 13 forward neighbour offsets (of 26)
        off = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                        if (a, b, c) > (0, 0, 0)], dtype=np.int64)
        nb = ijk[:, None, :] + off[None]
        ok = np.all((nb >= 0) & (nb < n), axis=2)
        u = np.repeat(np.arange(len(ijk)), len(off)).reshape(len(ijk), len(off))[ok]
        v = (nb[..., 0] * n * n + nb[..., 1] * n + nb[..., 2])[ok]
        keep = (self.status[u] != REMOVED) & (self.status[v] != REMOVED)
        self.eu, self.ev = u[keep], v[keep]
        self.alive = np.ones(len(self.eu), bool)
        self.witness_cache = {"pt": np.zeros((0, 4)), "state": np.zeros(0, np.int8)}  # see roadmap_witness

    @property
    def created(self) -> int:
        return len(self.lev)

    def _classify(self, lev, ijk):
        m, h = self.geometry(lev, ijk)
        return self.forms.classify_cells(m, h)

    def _flags(self, lev, ijk):
        """Per cell: whether it touches the boundary of [-1, 1]^3, and whether the lift-off line may meet it."""
        top = (np.int64(1) << lev) - 1
        edge = np.any((ijk == 0) | (ijk == top[:, None]), axis=1)
        # a cell of the line whose cone constraints hold throughout holds a valid lift-off state
        # (its part with both support forces >= 0 is convex, valid, and holds the line's points)
        cone_full = self.forms.cone_full
        m, h = self.geometry(lev, ijk)
        line, line_in = self.forms.meets_line(m, h), self.forms.meets_line(m, h, bounded=True)
        return edge, line, line_in, line & cone_full, line_in & cone_full, self.forms.outside(m, h)

    @staticmethod
    def geometry(lev, ijk):
        h = np.ldexp(1.0, -lev)  # half-width 2^-level in w (the box is 2 wide)
        return -1.0 + (2 * ijk + 1) * h[:, None], h

    def kept_leaves(self) -> np.ndarray:
        return np.flatnonzero(self.leaf & (self.status != REMOVED))

    def containing(self, w: np.ndarray, slack: float = 0.0) -> np.ndarray:
        """Kept leaves whose closed cell contains w (within ``slack`` in w)."""
        ids = self.kept_leaves()
        m, h = self.geometry(self.lev[ids], self.ijk[ids])
        return ids[np.all(np.abs(w[None] - m) <= h[:, None] + slack, axis=1)]

    def graph(self, cost: np.ndarray, drop: np.ndarray | None = None):
        """The touching graph, symmetric CSR, an edge weighing the mean of its ends' costs; cells
        where ``drop`` is set have no edges."""
        from scipy.sparse import csr_matrix

        n = len(self.lev)
        if kernels.ENABLED and max(n, 2 * len(self.eu)) < 2**31 - 1:  # int32 indices, as scipy keeps them
            use = drop is not None
            indptr, indices, data = kernels.get().graph_csr(
                self.eu, self.ev, self.alive, np.asarray(cost, np.float64),
                drop if use else np.zeros(1, bool), use, n)
            return csr_matrix((data, indices, indptr), shape=(n, n))
        u, v = self.eu[self.alive], self.ev[self.alive]
        if drop is not None:
            keep = ~(drop[u] | drop[v])
            u, v = u[keep], v[keep]
        rows, cols = np.concatenate([u, v]), np.concatenate([v, u])
        order = np.argsort(rows, kind="stable")
        indptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
        data = 0.5 * (cost[rows] + cost[cols])[order]
        return csr_matrix((data, cols[order], indptr), shape=(n, n))

    def split(self, cells: np.ndarray) -> None:
        """Split kept leaves in eight; their children inherit the touching graph."""
        cells = np.asarray(cells, np.int64)
        first = len(self.lev)
        lev = np.repeat(self.lev[cells] + 1, 8)
        ijk = (2 * self.ijk[cells][:, None, :] + CHILD[None]).reshape(-1, 3)
        status, proofs = self._classify(lev, ijk)
        self.lev = np.concatenate([self.lev, lev])
        self.ijk = np.concatenate([self.ijk, ijk])
        self.status = np.concatenate([self.status, status])
        self.proofs = np.concatenate([self.proofs, proofs])
        for name, flag in zip(("edge", "line", "line_in", "lift", "lift_in", "out"), self._flags(lev, ijk)):
            setattr(self, name, np.concatenate([getattr(self, name), flag]))
        self.leaf = np.concatenate([self.leaf, np.ones(len(lev), bool)])
        self.leaf[cells] = False
        rank = np.full(len(self.lev), -1, np.int64)
        rank[cells] = np.arange(len(cells))
        # edges at the split cells die; their other ends (or those ends' children) inherit them
        if kernels.ENABLED:
            hit = kernels.get().split_hits(self.eu, self.ev, self.alive, rank)
        else:
            hit = np.flatnonzero(self.alive & ((rank[self.eu] >= 0) | (rank[self.ev] >= 0)))
        u, v = self.eu[hit], self.ev[hit]
        self.alive[hit] = False
        su, sv = rank[u] >= 0, rank[v] >= 0
        # orient one-sided edges as (split cell, other)
        a = np.where(su, u, v)[su ^ sv]
        b = np.where(su, v, u)[su ^ sv]
        ch = np.arange(8)
        kids = lambda c: first + 8 * rank[c]
        new_u, new_v = [], []
        if len(a):
            cu = (kids(a)[:, None] + ch[None]).ravel()
            cv = np.repeat(b, 8)
            new_u.append(cu)
            new_v.append(cv)
        both = su & sv
        if both.any():
            ku, kv = kids(u[both]), kids(v[both])
            cu = np.repeat(ku[:, None] + ch[None], 8, axis=1).ravel()
            cv = np.tile(kv[:, None] + ch[None], (1, 8)).ravel()
            new_u.append(cu)
            new_v.append(cv)
        jj, kk = PAIRS[:, 0], PAIRS[:, 1]
        base = first + 8 * np.arange(len(cells))
        new_u.append((base[:, None] + jj[None]).ravel())  # siblings: all share the parent's centre
        new_v.append((base[:, None] + kk[None]).ravel())
        nu, nv = np.concatenate(new_u), np.concatenate(new_v)
        ok = (self.status[nu] != REMOVED) & (self.status[nv] != REMOVED)
        nu, nv = nu[ok], nv[ok]
        if kernels.ENABLED:
            t = kernels.get().touch(self.lev, self.ijk, nu, nv)
        else:
            t = touching(self.lev[nu], self.ijk[nu], self.lev[nv], self.ijk[nv])
        nu, nv = nu[t], nv[t]
        if (~self.alive).sum() > len(self.alive) // 2:  # compact
            self.eu, self.ev = self.eu[self.alive], self.ev[self.alive]
            self.alive = self.alive[self.alive]
        self.eu = np.concatenate([self.eu, nu])
        self.ev = np.concatenate([self.ev, nv])
        self.alive = np.concatenate([self.alive, np.ones(len(nu), bool)])


#: Cost of passing a cell: mixed cells need refining; full ones count a little (fewest cells).
_COST = np.array([1e-3, 1.0, 0.0])


def cheapest_chains(tree: CellTree, starts: np.ndarray, goals: np.ndarray, drop: np.ndarray | None = None):
    """The cheapest chains of touching kept cells from a start cell to a goal cell.

    Returns (chain, on): one cheapest chain (cell ids, start first) and the mask of cells on any
    chain of that cost (those worth refining); (None, None) when no chain exists.
    """
    from scipy.sparse.csgraph import dijkstra

    # a chain's cost: its cells' costs, the two ends' halved (edges weigh the mean of their ends)
    G = tree.graph(np.where(tree.lift, _COST[FULL], _COST[tree.status]), drop)
    ds, pred, _ = dijkstra(G, indices=starts, min_only=True, return_predecessors=True)
    best_goal = goals[np.argmin(ds[goals])]
    if not np.isfinite(ds[best_goal]):
        return None, None
    dg = dijkstra(G, indices=goals, min_only=True)
    on = ds + dg <= ds[best_goal] * (1 + 1e-9) + 1e-12  # on some cheapest chain
    chain, u = [], int(best_goal)
    while u >= 0:
        chain.append(u)
        u = int(pred[u])
    return chain[::-1], on


def chain_reaches(tree: CellTree, chain, glob: bool = True) -> str | None:
    """Whether a chain of cells (start first) suggests the start's valid set reaches a target:
    every cell after the leading mixed ones (around rest, where every cone constraint vanishes
    and the valid set may be thin at every scale) is valid throughout, and the chain ends in a
    cell of the line whose cone constraints hold throughout ("line") or on the region's boundary
    ("edge"). A decision of where to search only, never part of a proof.
    """
    status = tree.status[np.asarray(chain, np.int64)]
    full = np.flatnonzero(status == FULL)
    end = chain[-1]
    if len(chain) > 1 and (not len(full) or not np.all(status[full[0]:-1] == FULL)):
        return None
    if (tree.lift if glob else tree.lift_in)[end]:
        return "line"
    if glob and tree.edge[end] and tree.status[end] == FULL:
        return "edge"
    return None


def heights_on_start_group(space, tree: CellTree, P: np.ndarray, drop: np.ndarray | None = None):
    """The linear heights above the table of every node but the supports, and the first node whose
    height may be negative on a kept cell of the start's group (None when none).

    Height of node k: y_k + u_ky(rest) - y_table + (S Psi)_{2k+1} (m, S the response with the
    supports held), affine in q; its minimum over a cell is exact up to rounding, which is
    allowed for by 64 eps times the terms and 1e-12 of the ring's size.
    """
    from scipy.sparse.csgraph import breadth_first_order

    sup = list(space.supports)
    rest = space.nodes + space.rest_displacement
    table_y = float(np.mean(rest[sup, 1]))
    nodes = np.array([k for k in range(len(rest)) if k not in sup])
    h0 = rest[nodes, 1] - table_y
    s_q = space.response[2 * nodes + 1] @ space.U  # (m, 3): per m of q
    heights = np.column_stack([nodes, h0, s_q])
    # the start's group of kept leaves
    kept = tree.kept_leaves()
    starts = tree.containing(np.zeros(3))
    G = tree.graph(np.ones(len(tree.lev)), drop)
    group = set()
    for s0 in starts.tolist():
        if s0 not in group:
            group.update(breadth_first_order(G, s0, directed=False, return_predecessors=False).tolist())
    if drop is not None:
        kept = kept[~drop[kept]]
    ids = np.array(sorted(group & set(kept.tolist())), np.int64)
    m, h = tree.geometry(tree.lev[ids], tree.ijk[ids])
    s_w = s_q @ P  # (nodes, 3)
    low = h0[None] + m @ s_w.T - h[:, None] * np.abs(s_w).sum(axis=1)[None]
    allow = 64 * _EPS * (np.abs(h0)[None] + np.abs(s_w).sum(axis=1)[None]) + 1e-12 * space.size
    bad = np.flatnonzero((low < allow).any(axis=0))
    return heights, (None if not len(bad) else int(nodes[bad[0]]))

