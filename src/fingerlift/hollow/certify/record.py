"""The certifier's records: its verdicts, the certificate an independent checker re-checks, and the
reduced model a certificate's constraints are built from (see :mod:`fingerlift.hollow.certify`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...certcheck import claim_text, digest

#: The verdicts of :func:`certify`. ``unreachable``: no valid lift-off state can be reached from rest
#: at all (under the linear model); ``unreachable_within``: none can be reached without the fingers
#: moving farther than ``within_mm`` from rest (a weaker, bounded claim).
REACHABLE, UNREACHABLE, UNREACHABLE_WITHIN, UNKNOWN = "reachable", "unreachable", "unreachable_within", "unknown"
#: Certificate file format (``format`` key).
FORMAT = "fingerlift-certificate/2"
#: The table models the certifier accepts: the paper's two supports, or every ring node a
#: unilateral table contact (certified only where both models coincide).
TABLE_MODELS = ("supports", "nodes")


@dataclass
class Certificate:
    """What an ``unreachable`` or ``unreachable_within`` verdict rests on, for an independent checker.

    Attributes
    ----------
    verdict : str
        ``unreachable`` (the start's kept cells reach neither the region's boundary nor the
        lift-off line) or ``unreachable_within`` (they may reach the boundary, not the line).
    U : (4, 3) ndarray
        Psi = U q (planning coordinates).
    P : (3, 3) ndarray
        q = P w: the cells are dyadic cubes of w in [-1, 1]^3.
    model : dict
        The reduced model the constraints are built from (eqs. 4, 15, 16, 19): ``C1`` (4, 4) N/m,
        ``C2`` (2, 4) N/m, ``J`` (2,) N, ``n`` (2, 2) m, ``L`` (4, 4) (rows: the normals' x, y of
        finger 1, then finger 2), ``weight`` W (N), ``mu``, ``kappa``, and ``scale`` (2,): the
        floats 1 / (|n_i| W) (1/(m N)) that scale the cone constraints.
    rtol : float
        A state is valid when every scaled constraint is >= -rtol.
    box : float
        R: the cube |q_i| <= R |q_goal| lies inside the region q = P w, |w_i| <= 1.
    half_width : float
        R |q_goal| (m), rounded up.
    q_goal : (3,) ndarray
        The least-work goal in planning coordinates (m); the start is q = 0.
    kept : (k, 4) int ndarray
        Kept cells (level, i, j, k): w_a in [-1 + 2 i_a / 2^level, -1 + 2 (i_a + 1) / 2^level].
        :func:`cell_boxes` gives their centres and half-widths.
    removed : (r, 4) int ndarray
        Removed cells.
    proofs : (r, 3) ndarray
        Per removed cell (j, k, lambda): lambda g_j + (1 - lambda) g_k < -rtol on the whole
        cell (k = j, lambda = 1 for a single constraint).
    scenario : dict or None
        The validated scenario (:meth:`fingerlift.scenario.Scenario.to_dict`) the placement is of.
    placement : dict
        ``fingers``, ``supports`` (node indices) and ``nodes`` (the ring's node count).
    nodes : (n, 2) ndarray
        The ring's nodes as placed on the table (m): what the checker derives the model from.
    table : str
        The table model (:data:`TABLE_MODELS`).
    heights : (m, 5) ndarray or None
        For the ``nodes`` table model: per node that is no support, (node, h0, s) with its linear
        height above the table h0 + s . q (m, s (3,) per m of q), >= 0 on every kept cell of the
        start's group (then both table models coincide there).
    """

    verdict: str
    U: np.ndarray
    P: np.ndarray
    model: dict
    rtol: float
    box: float
    half_width: float
    q_goal: np.ndarray
    kept: np.ndarray
    removed: np.ndarray
    proofs: np.ndarray
    scenario: dict | None = None
    placement: dict | None = None
    table: str = "supports"
    heights: np.ndarray | None = None
    nodes: np.ndarray | None = None
    mechanics: str = "linear"
    full: np.ndarray | None = None  # (k,) bool: kept cells proven valid everywhere (not needed by the checker)

    def to_json(self) -> dict:
        """The compact certificate file's content (floats are exact binary64 values), with its digest."""
        f = lambda a: np.asarray(a, float).tolist()  # noqa: E731
        data = {
            "format": FORMAT, "kind": "hollow", "mechanics": self.mechanics, "table": self.table,
            "verdict": self.verdict,
            "claim": claim_text(self.verdict, self.half_width, self.box),
            "scenario": self.scenario, "placement": self.placement,
            "nodes": None if self.nodes is None else f(self.nodes),
            "model": {k: (f(v) if k not in ("mu", "kappa", "weight") else float(v)) for k, v in self.model.items()},
            "U": f(self.U), "P": f(self.P),
            "rtol": float(self.rtol), "box": float(self.box), "half_width": float(self.half_width),
            "q_goal": f(self.q_goal),
            "kept": np.asarray(self.kept, int).tolist(),
            "kept_full": None if self.full is None else np.flatnonzero(self.full).tolist(),
            "removed": removed_rows(self.removed, self.proofs),
            "heights": None if self.heights is None else [[int(r[0]), *map(float, r[1:])] for r in self.heights],
        }
        data["digest"] = digest(data)
        return data


def removed_rows(removed, proofs) -> list:
    """Rows [level, i, j, k, j_proof, k_proof, lambda] of the removed cells (ints, ints, a float):
    the proof's two constraint indices are whole numbers stored as floats, truncated to ints."""
    removed, proofs = np.asarray(removed), np.asarray(proofs, float)
    if not len(removed):
        return []
    rows = np.column_stack([np.asarray(removed, np.int64).reshape(-1, 4),
                            proofs[:, :2].astype(np.int64)]).tolist()
    for row, lam in zip(rows, proofs[:, 2].tolist()):
        row.append(lam)
    return rows


@dataclass
class Verdict:
    """The result of :func:`certify`.

    Attributes
    ----------
    verdict : str
        ``reachable``, ``unreachable``, ``unreachable_within`` or ``unknown``.
    reason : str
        One sentence: what was found or proven, or why unknown.
    path : (k, 4) ndarray or None
        For ``reachable``: the witness polyline in Psi (m), rest first, the exact goal last.
    certificate : Certificate or None
        For ``unreachable`` and ``unreachable_within``.
    box : float
        R, the (last) box half-width in |q_goal|.
    cells : int
        Cells created by the search (count).
    seconds : float
        Wall-clock time (s).
    rtol : float
    within_mm : float or None
        For ``unreachable_within``: the fingers' travel (mm; the Euclidean norm of the finger
        displacements with the common x-translation removed, |q|) within which no valid lift-off
        state can be reached.
    final : bool
        Whether a larger budget could change the verdict (False: it could).
    """

    verdict: str
    reason: str
    path: np.ndarray | None = None
    certificate: Certificate | None = None
    box: float = 0.0
    cells: int = 0
    seconds: float = 0.0
    rtol: float = 0.0
    found_by: str | None = None
    within_mm: float | None = None
    final: bool = True

    def summary(self) -> dict:
        """The plan.json ``certificate`` entry: verdict, box, cells, seconds (and the reason)."""
        return {"verdict": self.verdict, "box": float(self.box), "cells": int(self.cells),
                "seconds": float(self.seconds), "rtol": float(self.rtol), "reason": self.reason,
                "within_mm": None if self.within_mm is None else float(self.within_mm),
                "witness_segments": None if self.path is None else int(len(self.path) - 1)}



def reduced_model(space) -> dict:
    """The reduced model a certificate's constraints are built from (see :class:`Certificate`)."""
    return {"C1": space.C1.copy(), "C2": space.C2.copy(), "J": space.J.copy(), "n": space.n.copy(),
            "L": space.L.reshape(4, 4).copy(), "weight": float(space.weight), "mu": float(space.mu),
            "kappa": float(space.kappa), "scale": 1.0 / (space.normal_scale * space.weight)}
