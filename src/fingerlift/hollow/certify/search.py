"""The search for a verdict: its options and the resumable :class:`Certifier` (see
:mod:`fingerlift.hollow.certify`)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..goal import least_work_goal
from .bounds import FULL, MIXED, REMOVED, CellForms, cell_coordinates, cube_beta, term_sizes, transformed_forms
from .record import (
    REACHABLE,
    TABLE_MODELS,
    UNKNOWN,
    UNREACHABLE,
    UNREACHABLE_WITHIN,
    Certificate,
    Verdict,
    reduced_model,
)
from .tree import CellTree, chain_reaches, cheapest_chains, heights_on_start_group
from .witness import cheap_witness, lift_off_witness, roadmap_witness

#: Growth of the box when the start's valid set reaches its boundary.
BOX_GROWTH = 4.0


@dataclass(frozen=True)
class CertifyOptions:
    """Options of :func:`certify`.

    Attributes
    ----------
    box : float
        Half-width R of the first box, |q_i| <= R |q_goal| (planning coordinates, a multiple of
        |q_goal|, dimensionless). The default 3 contains the planner's sampling box (centre
        q_goal / 2, half-width ``sample_scale`` = 1.5 times |q_goal|).
    max_box : float
        Where the start's valid set reaches the box's boundary, the box grows by
        :data:`BOX_GROWTH` up to this half-width (a multiple of |q_goal|); beyond it the verdict
        is at best ``unreachable_within``.
    grow_cells : int
        Budget of the larger boxes: once a bounded proof stands, at most this many more cells
        (count) are spent looking for a proof in larger boxes; then the bounded proof is final.
    max_cells : int
        Budget: cells created (count, over every box), the search stops with ``unknown`` beyond it.
    max_seconds : float
        Budget: wall-clock seconds.
    start_level : int
        The first grid has 2^start_level cells per axis.
    max_level : int
        Cells are never split below 2^-max_level of the box.
    witness_tries : int
        At most this many witness roadmaps are built (each when the cells have tripled).
    max_split : int
        At most this many cells (count) are split per round (the cheapest chain's, then the largest).
    """

    box: float = 3.0
    max_box: float = 48.0
    grow_cells: int = 16_384
    max_cells: int = 200_000
    max_seconds: float = 20.0
    start_level: int = 2
    max_level: int = 40
    witness_tries: int = 40
    max_split: int = 2048

    def __post_init__(self):
        if not self.box > 0 or self.max_cells < 1 or not self.max_seconds > 0:
            raise ValueError("box, max_cells and max_seconds must be positive")
        if not self.max_box >= self.box:
            raise ValueError("max_box must be at least box")
        if not 0 <= self.start_level <= self.max_level <= 60:
            raise ValueError("need 0 <= start_level <= max_level <= 60")



_GLOBAL, _WITHIN = "global", "within"


class Certifier:
    """A resumable :func:`certify`: :meth:`run` searches until a verdict or its cell budget, and a
    later :meth:`run` with a larger budget continues where the last one stopped.

    The search is deterministic (no random numbers, no clock unless ``max_seconds`` is finite), so
    runs with budgets n_1 < n_2 < ... of one Certifier take exactly the steps of one run with the
    last budget and end with its verdict. A sweep uses this to decide most unreachable placements
    with a small budget before any RRT trial, and to finish the others only when every trial failed.

    The search (docs/certificates.md) separates the start's kept cells from two targets: cells the
    lift-off line may meet, and cells on the boundary of the region. Separated from both: no valid
    lift-off state can be reached at all (``unreachable``). When a chain of cells proven valid
    reaches the boundary, the start's valid set leaves the region: the search then separates it
    from the line alone (``unreachable_within`` the region) and grows the box by
    :data:`BOX_GROWTH` up to ``max_box``, a fresh search in each.

    Parameters
    ----------
    space : HollowCSpace
        The placement's C-space (linear mechanics).
    goal : Goal, optional
        Its :func:`~fingerlift.hollow.goal.least_work_goal` (computed when omitted).
    options : CertifyOptions, optional
    scenario : dict, optional
        The validated scenario (:meth:`~fingerlift.scenario.Scenario.to_dict`) the placement is
        of, written into the certificate (the checker refuses certificates without one).
    table : str
        The table model (:data:`TABLE_MODELS`): ``supports`` (the paper's two support nodes) or
        ``nodes`` (every node a unilateral table contact). Under ``nodes`` a proof stands only
        when every other node's linear height stays >= 0 on every kept cell of the start's
        group (there the two models coincide); else the verdict is ``unknown``.
    """

    def __init__(self, space, goal=None, options: CertifyOptions | None = None, scenario: dict | None = None,
                 table: str = "supports"):
        if table not in TABLE_MODELS:
            raise ValueError(f"table must be one of {TABLE_MODELS}, not {table!r}")
        self.space, self.opts = space, options or CertifyOptions()
        self.scenario, self.table = scenario, table
        self.seconds = 0.0  # wall time spent in runs so far (s)
        self.verdict: Verdict | None = None  # set once final
        self.within: Verdict | None = None  # the widest unreachable_within proven so far
        self.lift_witness: str | None = None  # a witness path to a valid lift-off state beyond the box
        self.tree = None
        self.last: Verdict | None = None  # the verdict of the last run
        self.spent_cells = 0  # cells of the boxes left behind
        t0 = time.perf_counter()
        self.goal = least_work_goal(space) if goal is None else goal
        self.box = float(self.opts.box)
        self._base = dict(rtol=float(space.rtol))
        try:
            self._start()
        finally:
            self.seconds += time.perf_counter() - t0

    def _stop(self, verdict, reason, final=True, **kw) -> Verdict:
        return Verdict(verdict, reason, box=self.box, final=final, **self._base, **kw)

    def _start(self) -> None:
        space, goal = self.space, self.goal
        if not goal.feasible:
            self.verdict = self._stop(UNKNOWN, f"no goal: {goal.reason}")
            return
        goal_psi = self.goal_psi = np.asarray(goal.psi, float)
        witness = cheap_witness(space, goal_psi)
        if witness is not None:
            self.verdict = self._stop(REACHABLE, f"a witness path of {len(witness) - 1} exactly valid segment(s)",
                                      path=witness, found_by="straight" if len(witness) == 2 else "cone")
            return
        if space.lift_off_line[0] is None:
            self.verdict = self._stop(UNKNOWN, "not certifiable: C2 is rank deficient, the lift-off states are no line")
            return
        self.q_goal = space.U.T @ goal_psi
        self._new_box(self.box)

    def _new_box(self, box: float) -> None:
        """A fresh search in the box |q_i| <= box |q_goal| (its region q = P w, |w_i| <= 1)."""
        space, opts = self.space, self.opts
        if self.tree is not None:
            self.spent_cells += self.tree.created
        self.box, self.tree, self.phase = float(box), None, _GLOBAL
        try:
            self.P, self.half = cell_coordinates(space, self.q_goal, box)
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            self.verdict = self._stop(UNKNOWN, f"not certifiable: {exc}")
            return
        U = space.U
        Q, b, c = space.quadratic_forms
        self.T = U @ self.P
        forms = CellForms(*transformed_forms(Q, b, self.T, c), space.rtol)
        forms.sizes = term_sizes(space, self.T)
        psi_c, v2 = space.lift_off_line
        forms.line = (np.linalg.solve(self.P, U.T @ psi_c), np.linalg.solve(self.P, U.T @ v2))
        forms.line_slack = 1e-8 * (1.0 + np.abs(forms.line[0]).max())
        forms.cube_beta = cube_beta(U.T @ psi_c, U.T @ v2, self.half)
        forms.Pq, forms.rq = self.P, self.half
        self.w_goal = np.linalg.solve(self.P, self.q_goal)
        tree = self.tree = CellTree(forms, opts.start_level)
        self.tries, self.next_try = 0, 0
        self.lift_tries, self.next_lift = 0, 0
        self.slack = 1e-9 * (1 + np.abs(self.w_goal).max())
        # the start's own cells first: split those the line may meet while they are mixed
        while True:
            starts = tree.containing(np.zeros(3))
            hit = starts[tree.line[starts] & (tree.status[starts] == MIXED) & (tree.lev[starts] < opts.max_level)]
            if not len(hit):
                break
            tree.split(hit)

    @property
    def cells(self) -> int:
        """Cells created so far (count, every box)."""
        return self.spent_cells + (0 if self.tree is None else self.tree.created)

    def run(self, max_cells: int | None = None) -> Verdict:
        """Search on until a final verdict, ``max_cells`` cells (default: the options') or the options'
        ``max_seconds`` (counted over all runs). A final verdict is returned again unchanged."""
        if self.verdict is not None or self.tree is None:
            self.last = self.verdict
            return self._stamp(self.verdict)
        t0 = time.perf_counter()
        try:
            v = self._search(self.opts.max_cells if max_cells is None else int(max_cells), t0)
        finally:
            self.seconds += time.perf_counter() - t0
        if v.final:
            self.verdict = v
        self.last = v
        return self._stamp(v)

    def _stamp(self, v: Verdict) -> Verdict:
        v.cells, v.seconds = self.cells, self.seconds
        return v

    def _exhausted(self, why: str) -> Verdict:
        """Out of budget: the widest bounded proof so far, else unknown (not final either way)."""
        if self.within is not None:
            w = self.within
            return Verdict(w.verdict, f"{w.reason}; {why} in a box of {self.box:g} |q_goal|", certificate=w.certificate,
                           box=w.box, rtol=w.rtol, within_mm=w.within_mm, final=False)
        return self._stop(UNKNOWN, why, final=False)

    def _search(self, max_cells: int, t0: float) -> Verdict:
        space, opts = self.space, self.opts
        spent = self.seconds
        while True:
            tree = self.tree
            starts = tree.containing(np.zeros(3))
            if not len(starts):  # rest is valid: cannot happen; be honest rather than claim a proof
                return self._stop(UNKNOWN, "rest lies in no kept cell")
            kept = tree.kept_leaves()
            glob = self.phase == _GLOBAL
            aim = (tree.line[kept] | tree.edge[kept]) if glob else tree.line_in[kept] & ~tree.out[kept]
            targets = kept[aim]
            drop = None if glob else tree.out  # a path inside the box never enters a cell outside it
            chain, on = cheapest_chains(tree, starts, targets, drop) if len(targets) else (None, None)
            if chain is None:
                proven = self._proof()
                if proven is not None:
                    return proven
                continue  # a larger box
            if self.tries < opts.witness_tries and tree.created >= self.next_try:
                self.tries += 1
                self.next_try = 3 * tree.created
                path = roadmap_witness(space, tree, self.T, self.goal_psi)
                if path is not None:
                    return self._stop(REACHABLE, f"a witness path of {len(path) - 1} exactly valid segments through "
                                      f"{len(chain)} cells", path=path, found_by="cells")
            reached = chain_reaches(tree, chain, glob)
            if reached == "line" and self.lift_tries < opts.witness_tries and tree.created >= self.next_lift:
                # cells proven valid (but those near rest) join rest to a valid lift-off state: look for a witness
                self.lift_tries += 1
                self.next_lift = 2 * tree.created
                path = lift_off_witness(space, tree, self.T, self.goal_psi, bounded=not glob)
                if path is not None:
                    if np.array_equal(path[-1], self.goal_psi):
                        return self._stop(REACHABLE, f"a witness path of {len(path) - 1} exactly valid segments",
                                          path=path, found_by="cells")
                    far = 1e3 * float(np.abs(path @ space.U).max())
                    self.lift_witness = (f"a witness path of {len(path) - 1} exactly valid segments reaches a valid "
                                         f"lift-off state other than the least-work goal, the fingers moving up to "
                                         f"{far:.4g} mm ({far / (1e3 * space.size):.2g} ring sizes)")
                    if far <= 1e3 * self.half:  # inside the box: no bounded proof either
                        return self._stop(UNKNOWN, f"not unreachable: {self.lift_witness}")
                    self.phase = _WITHIN  # no global proof can exist; a bounded one may
                    continue
            if reached == "edge":  # the start's valid set reaches the boundary: no global proof in this box
                self.phase = _WITHIN
                continue
            lift = tree.lift if glob else tree.lift_in
            can = np.flatnonzero(on & tree.leaf & (tree.status == MIXED) & ~lift & (tree.lev < opts.max_level))
            if len(can) > opts.max_split:  # a plateau of equally cheap chains: the found chain and the largest cells
                chain_mixed = [u for u in chain if tree.status[u] == MIXED and tree.lev[u] < opts.max_level]
                big = can[np.argsort(tree.lev[can], kind="stable")[:opts.max_split]]
                can = np.union1d(big, np.asarray(chain_mixed, np.int64))
            if not len(can):
                return self._exhausted(f"budget exhausted: cells at the finest level ({opts.max_level}) on every chain")
            if self.cells + 8 * len(can) > max_cells:
                return self._exhausted(f"budget exhausted: {self.cells} cells (max_cells {max_cells})")
            if spent + time.perf_counter() - t0 > opts.max_seconds:
                return self._exhausted(f"budget exhausted: {opts.max_seconds:g} s")
            if self.within is not None and self.cells + 8 * len(can) > self.within_cells + opts.grow_cells:
                w = self.within
                w.reason += (f"; in a box of {self.box:g} |q_goal| the search did not decide within "
                             f"{opts.grow_cells} more cells")
                return w
            tree.split(can)

    def _proof(self) -> Verdict | None:
        """No chain to the targets of this phase: the verdict it proves (final), or None after
        recording an ``unreachable_within`` and growing the box."""
        tree, space = self.tree, self.space
        heights = None
        if self.table == "nodes":
            heights, low = heights_on_start_group(space, tree, self.P, None if self.phase == _GLOBAL else tree.out)
            if low is not None:
                return self._stop(UNKNOWN, f"not certifiable: under the 'nodes' table model node {low} may reach below "
                                  f"the table on the start's cells, where the two table models differ")
        if self.phase == _GLOBAL:
            cert = build_certificate(self, UNREACHABLE, heights)
            return self._stop(UNREACHABLE, "no path exists: the start's valid set reaches no valid lift-off state "
                              f"and does not leave a bounded region (linear model, rtol {space.rtol:g})",
                              certificate=cert)
        within_mm = 1e3 * self.half
        cert = build_certificate(self, UNREACHABLE_WITHIN, heights)
        size = space.size
        self.within = self._stop(
            UNREACHABLE_WITHIN,
            f"unreachable within {within_mm:.4g} mm: no path of valid states from rest reaches a valid lift-off "
            f"state while the fingers stay within {within_mm:.4g} mm of rest ({self.half / size:.2g} ring sizes, "
            f"{self.box:g} |q_goal|; displacements of that size are where the linear model's small-displacement "
            f"assumption fails)", certificate=cert, within_mm=within_mm)
        self.within_cells = self.cells
        if self.lift_witness is not None:  # a valid lift-off state is reachable farther: a larger box cannot help
            self.within.reason += f"; farther, {self.lift_witness}"
            return self.within
        nxt = self.box * BOX_GROWTH
        if nxt > self.opts.max_box * (1 + 1e-12):
            self.within.reason += (f"; the start's valid set reaches the boundary of the largest region tried "
                                   f"({self.box:g} |q_goal|)")
            return self.within
        self._new_box(nxt)
        if self.verdict is not None:  # the larger box is not certifiable: the bounded proof stands
            self.verdict = None
            return self.within
        return None



def certify(space, goal=None, options: CertifyOptions | None = None, scenario: dict | None = None,
            table: str = "supports") -> Verdict:
    """Decide whether a valid lift-off state of a hollow placement is reachable from rest (see
    :mod:`fingerlift.hollow.certify`).

    Parameters
    ----------
    space : HollowCSpace
        The placement's C-space (linear mechanics).
    goal : Goal, optional
        Its :func:`~fingerlift.hollow.goal.least_work_goal` (computed when omitted).
    options : CertifyOptions, optional
    scenario : dict, optional
        The validated scenario, bound into the certificate.
    table : str
        The table model, ``supports`` or ``nodes`` (:class:`Certifier`).

    Returns
    -------
    Verdict
    """
    return Certifier(space, goal, options, scenario, table).run()



def build_certificate(cz: "Certifier", verdict: str, heights) -> Certificate:
    space, tree = cz.space, cz.tree
    leaves = np.flatnonzero(tree.leaf)
    gone = tree.status[leaves] == REMOVED
    proofs = tree.proofs[leaves[gone]]
    rem = leaves[gone]
    if verdict == UNREACHABLE_WITHIN:  # cells outside the box: removed with the proof (-1, axis, sign)
        out = leaves[~gone & tree.out[leaves]]
        m, h = tree.geometry(tree.lev[out], tree.ijk[out])
        qc, qr = m @ cz.P.T, h[:, None] * np.abs(cz.P).sum(axis=1)[None]
        r = cz.half * (1 + 1e-9)
        above, below = qc - qr > r, qc + qr < -r
        axis = np.argmax(above | below, axis=1)
        sign = np.where(above[np.arange(len(out)), axis], 1.0, -1.0)
        rem = np.concatenate([rem, out])
        proofs = np.concatenate([proofs, np.column_stack([np.full(len(out), -1.0), axis, sign])])
        gone = gone | tree.out[leaves]
    kept = leaves[~gone]
    cells = lambda ids: np.column_stack([tree.lev[ids], tree.ijk[ids]])  # noqa: E731
    placement = {"fingers": [int(f) for f in space.fingers], "supports": [int(x) for x in space.supports],
                 "nodes": int(len(space.nodes))}
    return Certificate(verdict, space.U.copy(), cz.P.copy(), reduced_model(space), float(space.rtol), float(cz.box),
                       float(cz.half), cz.q_goal.copy(), cells(kept), cells(rem), proofs,
                       scenario=cz.scenario, placement=placement, table=cz.table,
                       heights=heights if cz.table == "nodes" else None, nodes=np.asarray(space.nodes, float).copy(),
                       full=tree.status[kept] == FULL)

