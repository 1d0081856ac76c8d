"""The trust report of a 3-D plan: every replayed state re-checked by the independent checker.

The replay of a 3-D plan tracks its path once more from the start
(:func:`fingerlift.solid3d.plan.replay_path`); this module hands every tracked state of it, in the
plain form of plan.json (:meth:`~fingerlift.solid3d.contact.State3D.to_json`), to
:mod:`fingerlift.solid3d.checker`, which shares no code with the contact solver: equilibrium,
non-penetration, the contact points on their fingertips, pushing, inside their Coulomb cones,
stick and slip against the state before (within a segment), and each finger's aggregate force
inside the cone narrowed by kappa. Besides the verdict, it re-computes from the same plain
states, as the checker does, the worst cone margin over the path, atan(kappa mu) - atan(|F_t| / F_n)
of each finger's aggregate force about its patch normal (the 3-D eqs. 29, 30; degrees), and the
table's upward force (N, largest and at the goal), as the 2-D trust check reports its worst state.
"""

from __future__ import annotations

import math

import numpy as np

from . import checker

#: At most this many failures are listed (all are counted).
LISTED_FAILURES = 5


def state_margins(state: dict, nodes: np.ndarray, mu: float, kappa: float, axes) -> list[float | None]:
    """Each finger's cone margin (rad) in a plain state of the object with reference ``nodes``
    (n, 3): atan(kappa mu) - atan(|F_t| / F_n) of its aggregate force about its patch normal
    N = sum f_n n / |.| (n the unit offset of each contact point from the fingertip's core, into
    the object); None for a finger touching nothing."""
    c = np.asarray(state["centres"], float)
    X = np.asarray(nodes, float) + np.asarray(state["displacement"], float)
    out = []
    for j in range(len(c)):
        pts = [ct for ct in state["contacts"] if ct["finger"] == j]
        if not pts:
            out.append(None)
            continue
        x = np.array([sum(w * X[i] for i, w in zip(ct["nodes"], ct["weights"])) for ct in pts])
        q = x - c[j]
        if axes[j] is not None:
            a = np.asarray(axes[j], float) / np.linalg.norm(axes[j])
            q = q - np.outer(q @ a, a)
        n = q / np.linalg.norm(q, axis=1, keepdims=True)
        f = np.array([ct["force"] for ct in pts], float)
        N = (np.einsum("ki,ki->k", f, n)[:, None] * n).sum(axis=0)
        if np.linalg.norm(N) == 0:
            out.append(None)
            continue
        N /= np.linalg.norm(N)
        F = f.sum(axis=0)
        Fn = float(F @ N)
        Ft = float(np.linalg.norm(F - Fn * N))
        out.append(math.atan(kappa * mu) - math.atan2(Ft, Fn))
    return out


def trust_report(plan) -> dict | None:
    """The trust report (module docstring) of a :class:`~fingerlift.solid3d.plan.Plan3D`, or None
    when nothing was replayed.

    Returns
    -------
    dict
        ``checker`` (the module), ``states`` (tracked states checked), ``passed``, ``failures``
        (their count) and ``failed`` (up to LISTED_FAILURES: ``segment``, ``state``, ``error``),
        ``ok`` (every state passed), ``worst_margin_deg`` with ``worst_margin_at`` (``segment``,
        ``state``, ``finger`` 1 or 2, ``psi`` in m), ``table_force_max`` and ``table_force_goal``
        (N) with ``weight`` (N).
    """
    if plan.space is None or not plan.traces:
        return None
    space = plan.space
    model, obj = space.model, space.obj
    mu, kappa = float(model.mu), float(space.kappa)
    radii = [t.radius for t in model.tips]
    axes = [t.axis for t in model.tips]
    K, G = obj.stiffness(), obj.gravity()
    X = np.asarray(obj.nodes, float)
    checked = passed = 0
    failed = []
    worst, where = math.inf, None
    table_max, table_goal = 0.0, None
    for seg, trace in enumerate(plan.traces):
        previous = None
        for k, st in enumerate(trace):
            data = st.to_json()
            checked += 1
            try:
                checker.check_state(data, obj, mu, radii, axes, previous, kappa, K, G)
                passed += 1
            except AssertionError as exc:
                if len(failed) < LISTED_FAILURES:
                    failed.append({"segment": seg, "state": k, "error": str(exc)})
            previous = data
            for j, m in enumerate(state_margins(data, X, mu, kappa, axes)):
                if m is not None and sum(np.linalg.norm(ct["force"]) for ct in data["contacts"]
                                         if ct["finger"] == j) > model.tol_f and m < worst:
                    worst = m
                    where = {"segment": seg, "state": k, "finger": j + 1,
                             "psi": (np.asarray(data["centres"], float) - space.c0).ravel().tolist()}
            table = float(sum(ct["force"][1] for ct in data["contacts"] if ct["finger"] < 0))
            table_max = max(table_max, table)
            table_goal = table
    return {"checker": checker.__name__, "states": checked, "passed": passed, "failures": checked - passed,
            "failed": failed, "ok": passed == checked,
            "worst_margin_deg": None if where is None else math.degrees(worst), "worst_margin_at": where,
            "table_force_max": table_max, "table_force_goal": table_goal, "weight": float(model.weight)}
