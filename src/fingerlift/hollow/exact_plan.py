"""The least-work lift-off state under geometrically exact mechanics (the exact analogue of
eqs. 19-23) and a path to it that holds under exact mechanics.

Lift-off: the object hangs from the fingers with both supports touching the table at zero
force. A hanging equilibrium depends only on where the fingers are relative to each other (the
energy is translation invariant and gravity a dead load), so with the x translation removed
(alpha = 0 in eq. 20: psi_3x + psi_4x = 0) the lift-off states are a one-parameter family in
the squeeze s = psi_3x = -psi_4x:

    Psi(s) = (s, b, -s, b + tau(s)),

tau(s) levelling the two supports of the hanging ring (equal heights) and b putting them on
y = 0. The work the fingers do from rest is the change of the total potential,
W(s) = Pi(u(s)) - Pi(u_rest), Pi = U - G . u (the supports do no work). The goal minimizes
W(s) subject to both finger forces inside their kappa-narrowed cones at the lift-off state
(eq. 14 with the deformed normals): W is scanned on a grid of s (continuation from state to
state); when the best feasible grid point borders an infeasible one, the constrained minimum
is refined by bisection on the cone margin between them (else it is the grid point). The family
is followed outward from s = 0; where a state cannot be found (the levelling fails near a fold
of the family, or the hanging continuation stops), the scan ends there and the goal is the
least-work valid state among those followed, each an exact lift-off state reached continuously.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fem.exact_ring import ExactGrasp, ExactSolveError, ExactState
from .exact_edge import check_edge

#: Most continuation steps from one lift-off state to the next. Following the family takes at
#: most 86 on the stride-6 placements of examples/ellipse_hollow.toml whose exact goal exists; a
#: family that needs far more is not being followed (the search used to grind through 2000 steps
#: there before giving up, most of the slowest placements' time).
HANG_STEPS = 400
#: Scan of the squeeze: this many states up to SCAN_FACTOR times the linear goal's squeeze.
SCAN_STATES = 24
SCAN_FACTOR = 2.0
#: The levelling secant (:func:`_level`) moves tau by at most this fraction of the object's size
#: per step. Where the support heights barely depend on tau (near a fold of the lift-off family)
#: the secant's slope is a difference of nearly equal numbers and its step can be many times the
#: object's size; the hanging continuation over such a finger motion crosses snap-throughs, and
#: which equilibrium it lands on is decided by round-off (the NumPy and the compiled kernels then
#: found different goals on the same placement). The cap is continuous in the step, so it is not
#: itself a decision that round-off can flip.
LEVEL_STEP_RTOL = 0.25


@dataclass(frozen=True)
class ExactGoal:
    """The least-work lift-off state of the exact model.

    Attributes
    ----------
    feasible : bool
    psi : (4,) ndarray or None
        The goal (m), finger displacement from the exact rest state.
    work : float or None
        W (J), the fingers' work from rest.
    margin_deg : float or None
        Smallest narrowed-cone margin at the goal (degrees).
    reason : str or None
    """

    feasible: bool
    psi: np.ndarray | None
    work: float | None
    margin_deg: float | None
    reason: str | None


def _hang_at(grasp: ExactGrasp, start: ExactState, s: float, tau: float) -> ExactState:
    """Hanging equilibrium with finger 1 at rest + (s, 0) and finger 2 at rest + (-s, tau),
    by continuation from the hanging state ``start``."""
    return grasp.hang(np.array([s, 0.0, -s, tau]), start, max_steps=HANG_STEPS)


def _gaps(grasp: ExactGrasp, state: ExactState) -> np.ndarray:
    return state.positions[list(grasp.supports), 1]


def _margin(grasp: ExactGrasp, state: ExactState, k: float) -> float:
    """Smallest narrowed-cone margin (rad) of a state with finger forces."""
    f, a = state.finger_forces, state.normals
    th = np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))
    return float(math.atan(k) - th.max())


def _level(grasp: ExactGrasp, start: ExactState, s: float, tau0: float, size: float):
    """The hanging state at squeeze s with tau solving gap_1 = gap_2 (secant from tau0)."""
    t0, st0 = tau0, _hang_at(grasp, start, s, tau0)
    d0 = float(np.diff(_gaps(grasp, st0))[0])
    t1 = tau0 + (1e-4 * size if d0 > 0 else -1e-4 * size)
    st1 = _hang_at(grasp, st0, s, t1)
    d1 = float(np.diff(_gaps(grasp, st1))[0])
    for _ in range(30):
        if abs(d1) <= 1e-12 * size:
            return st1, t1
        if d1 == d0:
            break
        t2 = t1 - d1 * (t1 - t0) / (d1 - d0)
        cap = LEVEL_STEP_RTOL * size
        if abs(t2 - t1) > cap:  # a trust region: never further than a quarter of the size per step
            t2 = t1 + math.copysign(cap, t2 - t1)
        t0, d0, st0 = t1, d1, st1
        t1, st1 = t2, _hang_at(grasp, st1, s, t2)
        d1 = float(np.diff(_gaps(grasp, st1))[0])
    if abs(d1) <= 1e-9 * size:
        return st1, t1
    raise ExactSolveError(f"the hanging ring could not be levelled at squeeze {1e3 * s:.3g} mm")


def lift_off_family(grasp: ExactGrasp, s_values, space, start=None, failures: list | None = None):
    """The exact lift-off states along the squeezes ``s_values`` (m), in order (continuation
    from ``start`` = (hanging state, tau), the hanging ring at the rest finger positions by default).

    Returns a list of (s, Psi (4,), work W (J), narrowed margin (rad), hanging state, tau).
    Raises ExactSolveError where a state cannot be found, unless ``failures`` is a list: then the
    states followed up to there are returned and the error is appended to ``failures``.
    """
    ring = grasp.ring
    size, k = ring.size, space.kappa * space.mu
    pi_rest = ring.potential(grasp.rest.displacement.ravel())
    out = []
    try:
        state, tau = start if start is not None else (grasp.hang(np.zeros(4)), 0.0)
    except ExactSolveError as exc:
        if failures is None:
            raise
        failures.append(exc)
        return out
    for s in s_values:
        try:
            state, tau = _level(grasp, state, float(s), tau, size)
        except ExactSolveError as exc:
            if failures is None:
                raise
            failures.append(exc)
            break
        b = -float(_gaps(grasp, state)[0])  # lift both supports onto y = 0
        psi = np.array([s, b, -s, b + tau])
        u = state.displacement.ravel().copy()
        u[1::2] += b
        out.append((float(s), psi, ring.potential(u) - pi_rest, _margin(grasp, state, k), state, tau))
    return out


def exact_goal(grasp: ExactGrasp, space, s_hint: float) -> ExactGoal:
    """The least-work exact lift-off state with both finger forces in their narrowed cones.

    ``s_hint`` (m, > 0 squeezes): the scale of the squeeze to scan (the linear goal's psi_3x).
    """
    size = grasp.ring.size
    s_max = SCAN_FACTOR * abs(s_hint) if s_hint else 0.05 * size
    sign = 1.0 if s_hint >= 0 else -1.0
    grid = sign * np.linspace(0.0, s_max, SCAN_STATES + 1)
    failures: list = []
    fam = lift_off_family(grasp, grid, space, failures=failures)
    ok = [i for i, f in enumerate(fam) if f[3] >= 0]
    if failures:  # the family is followed continuously up to where a state could not be found
        where = f"followed up to the squeeze {1e3 * abs(fam[-1][0]):.3g} mm" if fam else "not followed from rest"
        if not ok:
            return ExactGoal(False, None, None, None, f"the exact lift-off states could not be followed ({where}, "
                                                      f"none of them valid): {failures[0]}")
    if not ok:
        best = max(f[3] for f in fam)
        return ExactGoal(False, None, None, None, "no exact lift-off state keeps both forces in their narrowed cones "
                                                  f"(best margin {math.degrees(best):.2g} degrees)")
    i = min(ok, key=lambda j: fam[j][2])
    j = i - 1 if i > 0 and fam[i - 1][3] < 0 else (i + 1 if i + 1 < len(fam) and fam[i + 1][3] < 0 else None)
    best = fam[i]
    if j is not None:  # regula falsi (Illinois) on the margin between the infeasible j and the feasible i
        a, b = fam[j], fam[i]
        fa, fb = a[3], b[3]
        side = 0
        for _ in range(60):
            s = (a[0] * fb - b[0] * fa) / (fb - fa)
            try:
                c = lift_off_family(grasp, [s], space, start=(b[4], b[5]))[0]
            except ExactSolveError:  # the feasible end b stands
                break
            if c[3] >= 0:
                b, fb = c, c[3]
                if side == 1:
                    fa *= 0.5
                side = 1
            else:
                a, fa = c, c[3]
                if side == -1:
                    fb *= 0.5
                side = -1
            if abs(b[0] - a[0]) <= 1e-9 * size or 0 <= b[3] <= 1e-9:
                break
        best = b
    return ExactGoal(True, best[1], best[2], math.degrees(best[3]), None)


def plan_exact(obj, space, linear_goal, linear_path, states_per_segment: int = 20, *, rng=None, options=None,
               max_iterations: int = 0):
    """A plan under exact mechanics: unless the rest state is proven isolated
    (:func:`~fingerlift.hollow.exact_tree.exact_start_isolated`: no path leaves it, and no goal is
    searched for), the exact goal (:func:`exact_goal`), then the first
    candidate path whose every edge :func:`~fingerlift.hollow.exact_edge.check_edge` accepts:
    the straight squeeze from rest, then the linear plan's path with its goal replaced by the
    exact one; when neither holds and ``max_iterations`` > 0, the tree search under exact
    mechanics (:func:`~fingerlift.hollow.exact_tree.tree_search`, drawing from ``rng`` with the
    ``[planner]`` ``options``).

    Returns
    -------
    dict with ``grasp``, ``goal`` (ExactGoal), ``path`` ((k, 4) ndarray or None), ``rrt_path``
    (the tree's path before shortening, or ``path``), ``straight`` (EdgeCheck of the straight
    squeeze or None), ``found_by`` ("straight": the straight squeeze, "retargeted": the linear
    plan's path with its goal replaced, "tree": the tree search), ``tree`` (TreeResult
    or None) and ``reason`` (None when a path was found).
    """
    from .exact import exact_grasp
    from .exact_tree import exact_start_isolated, tree_search

    none = ExactGoal(False, None, None, None, None)
    base = {"grasp": None, "goal": none, "path": None, "rrt_path": None, "straight": None, "found_by": None,
            "tree": None}
    try:
        grasp = exact_grasp(obj, space)
    except ExactSolveError as exc:
        return {**base, "reason": f"under exact mechanics no rest state was found: {exc}"}
    rest = grasp.rest
    if not rest.stable or rest.self_intersecting:
        why = "crosses itself" if rest.self_intersecting else (
            f"is not stable on its supports (lowest constrained stiffness {rest.stability:.2g} of the undeformed ring's)")
        return {**base, "grasp": grasp,
                "reason": f"under exact mechanics the ring at rest {why}: it cannot be lifted from this rest state"}
    isolated, weight = exact_start_isolated(grasp, space)
    if isolated:  # a proven bound: no path leaves rest, so no goal is searched for
        return {**base, "grasp": grasp,
                "reason": "under exact mechanics every finger motion from rest pushes a finger force out of its "
                          "narrowed friction cone at once: no path leaves the resting state (proven to first order "
                          f"at rest by a positive combination of the start cone's rows that vanishes, least weight "
                          f"{weight:.2g}); the exact goal was not searched for"}
    hint = float(linear_goal.psi[0]) if linear_goal is not None and linear_goal.feasible else 0.0
    goal = exact_goal(grasp, space, hint)
    out = {**base, "grasp": grasp, "goal": goal, "reason": goal.reason}
    if not goal.feasible:
        return out
    candidates = [("straight", np.array([np.zeros(4), goal.psi]))]
    if linear_path is not None and len(linear_path) > 2:
        p = np.array(linear_path, float)
        p[-1] = goal.psi
        candidates.append(("retargeted", p))
    start = grasp.rest_state()
    failed = None
    for name, path in candidates:
        state, good = start, True
        for a, b in zip(path[:-1], path[1:]):
            try:
                edge = check_edge(grasp, space, a, b, state)
            except ExactSolveError as exc:
                failed = f"exact mechanics failed along a path: {exc}"
                good = False
                break
            if name == "straight":
                out["straight"] = edge
            if not edge.valid:
                good = False
                break
            state = edge.states[-1]
        if good:
            out.update(path=path, rrt_path=path, found_by=name, reason=None)
            return out
    st = out["straight"]
    what = ("the straight squeeze leaves the narrowed cone at t = " + f"{st.t_exit:.3g}" if st is not None
            else failed or "the straight squeeze could not be followed")
    if len(candidates) > 1:
        what += "; the linear plan's path re-targeted fails too"
    if max_iterations > 0 and rng is not None and options is not None:
        tree = tree_search(grasp, space, goal.psi, options, rng, max_iterations, known={"rest": start, "straight": st})
        out["tree"] = tree
        if tree.success:
            out.update(path=tree.path, rrt_path=tree.rrt_path, found_by="tree", reason=None)
            return out
        what += f"; the tree search under exact mechanics found none in {max_iterations} iterations"
    out["reason"] = f"no path valid under exact mechanics found ({what})"
    return out
