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

Every node on the table (``[mechanics] table = "nodes"``,
:func:`~fingerlift.fem.exact_grasp.exact_table_grasp`): the object lifts off when the last
table node leaves, and a lift-off state is the hanging ring lowered until its lowest node
touches the table at zero force. At the squeeze s the hanging
state is still set by the tilt tau of the finger pair, and the lift b = -min_j y_j(s, tau)
puts the lowest node on y = 0, so the work is

    W(s, tau) = Pi(u(s, tau)) + W_g b(s, tau) - Pi(u_rest) = max_j W_j(s, tau),
    W_j = Pi(u(s, tau)) - W_g y_j(s, tau) - Pi(u_rest),

(W_g the weight: lifting the hanging ring by b raises Pi by W_g b), a maximum of smooth
functions, one per node, with kinks where two nodes are equally low. The lift-off states are
two-dimensional (squeeze and tilt); the goal search (:func:`exact_table_goal`) scans and refines
W and the cone margin, as for the two supports, along one-dimensional families of them and keeps
the least-work valid state over all families:

* a pair's family (the analogue of a lift-off line of the linear table model): two nodes i, j
  levelled on the table (the two-support family with i, j as the supports), valid where every
  other node is above the table. The pairs tried are the two supports and the linear table
  model's goal pair. When only the two supports come near the table, their family is the
  two-support family above (the same states up to round-off), and so is the goal;
* the balanced family (:func:`balanced_tilt`): at each squeeze, from the previous squeeze's
  tilt, a one-dimensional walk down W to a stationary point with one node touching
  (dW_j/dtau = F_2y - W_g dy_j/dtau = 0, F_2y the y force of finger 2 on the ring, from the
  tangent of the hanging equilibrium) or to a kink where two nodes touch (y_i = y_j, by regula
  falsi) whose one-sided slopes straddle zero. Its touching node(s) change with the squeeze:
  the soft box hangs on the two ends of its flat bottom without squeeze and on the middle of its
  bulging bottom when squeezed (a goal the pairs' families miss: there the cones, not a second
  node, fix the tilt).

What the goal guarantees: it is an exact lift-off state (a hanging equilibrium, Newton to 1e-9
of the weight, lowered until its lowest table node touches: no node below the table, no table
force) with both finger forces in their narrowed cones, and the least-work such state of the
families searched (to the scan and the margin's refinement). It is not proven the least-work
lift-off state over every squeeze and tilt: a balanced state may be a maximum of W in the tilt
(a symmetric ring balanced on a bulge of its bottom), where tilting does less work at the same
squeeze but tilts one finger force out of its cone; on the soft box and the soft example
ellipse no nearby lift-off state holding both cones needs less work
(tests/hollow/test_exact_table_plan.py). A lift-off state with a finger node below the table is
refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ExactSolveError
from ..fem.exact_grasp import ExactGrasp, ExactState
from .exact_edge import check_edge

#: Most continuation steps from one lift-off state to the next. Following the family takes at
#: most 86 on the stride-6 placements of examples/ellipse_hollow.toml whose exact goal exists; a
#: family that needs far more is not being followed (the search used to grind through 2000 steps
#: there before giving up, most of the slowest placements' time).
HANG_STEPS = 400
#: Scan of the squeeze: this many states up to SCAN_FACTOR times the linear goal's squeeze.
SCAN_STATES = 24
SCAN_FACTOR = 2.0
#: Most steps of the balanced tilt search at one squeeze (every node on the table).
TILT_ITERATIONS = 80
#: The tilt search stops where |dW/dtau| is below this fraction of the weight, or its step below
#: TILT_STEP_RTOL of the size; kinks are levelled to KINK_RTOL of the size.
TILT_FORCE_RTOL = 1e-10
TILT_STEP_RTOL = 1e-13
KINK_RTOL = 1e-12
#: Largest tilt step (fraction of the size) and the finite-difference probe of the first one.
TILT_MAX_STEP = 0.02
TILT_PROBE = 1e-6
#: A finger node of a lift-off state below the table by more than this fraction of the size refuses it.
FINGER_GAP_RTOL = 1e-9
_TILT = np.array([0.0, 0.0, 0.0, 1.0])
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
    touching : tuple of int or None
        The nodes touching the table at the goal (every node on the table: one or two that
        change with the squeeze; the two supports otherwise).
    """

    feasible: bool
    psi: np.ndarray | None
    work: float | None
    margin_deg: float | None
    reason: str | None
    touching: tuple | None = None


def _hang_at(grasp: ExactGrasp, start: ExactState, s: float, tau: float) -> ExactState:
    """Hanging equilibrium with finger 1 at rest + (s, 0) and finger 2 at rest + (-s, tau),
    by continuation from the hanging state ``start``."""
    return grasp.hang(np.array([s, 0.0, -s, tau]), start, max_steps=HANG_STEPS)


def _gaps(grasp: ExactGrasp, state: ExactState, nodes=None) -> np.ndarray:
    """Heights (m) of the supports (or of ``nodes``)."""
    return state.positions[list(grasp.supports if nodes is None else nodes), 1]


def _margin(grasp: ExactGrasp, state: ExactState, k: float) -> float:
    """Smallest narrowed-cone margin (rad) of a state with finger forces."""
    f, a = state.finger_forces, state.normals
    th = np.abs(np.arctan2(f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0], (f * a).sum(axis=1)))
    return float(math.atan(k) - th.max())


def _level(grasp: ExactGrasp, start: ExactState, s: float, tau0: float, size: float, pair=None):
    """The hanging state at squeeze s with tau solving gap_1 = gap_2 (secant from tau0): the two
    supports' heights, or those of the two nodes ``pair``."""
    t0, st0 = tau0, _hang_at(grasp, start, s, tau0)
    d0 = float(np.diff(_gaps(grasp, st0, pair))[0])
    t1 = tau0 + (1e-4 * size if d0 > 0 else -1e-4 * size)
    st1 = _hang_at(grasp, st0, s, t1)
    d1 = float(np.diff(_gaps(grasp, st1, pair))[0])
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
        d1 = float(np.diff(_gaps(grasp, st1, pair))[0])
    if abs(d1) <= 1e-9 * size:
        return st1, t1
    raise ExactSolveError(f"the hanging ring could not be levelled at squeeze {1e3 * s:.3g} mm")


def every_node_on_table(grasp: ExactGrasp) -> bool:
    """Whether ``grasp`` has every node but the fingers on the table (:func:`exact_table_grasp`)."""
    return len(grasp.supports) > 2


def _tilt_slopes(grasp: ExactGrasp, state: ExactState) -> tuple[np.ndarray, np.ndarray]:
    """At a hanging state: dW_j/dtau (N) for every table node j as the lowest one, and the
    nodes' height rates dy_j/dtau (m per m of tilt), from the tangent of the hanging equilibrium.

    W_j = Pi(u) - W_g y_j - Pi_rest; dPi/dtau is the y force of finger 2 on the ring (the held
    dof's reaction), so dW_j/dtau = F_2y - W_g dy_j/dtau."""
    cand = list(grasp.supports)
    dy = grasp.rates(state, _TILT)["displacement"][cand, 1]
    return state.finger_forces[1, 1] - grasp.ring.weight * dy, dy


def _kink(grasp: ExactGrasp, s: float, a, b, i: int, j: int, size: float):
    """The tilt between a = (tau_a, state_a) and b = (tau_b, state_b), where y_i - y_j changes sign,
    at which the table nodes i and j (indices into ``grasp.supports``) are equally low
    (regula falsi, Illinois). Returns (tau, hanging state)."""
    nodes = list(grasp.supports)
    ni, nj = nodes[i], nodes[j]
    d = lambda st: float(st.positions[ni, 1] - st.positions[nj, 1])  # noqa: E731
    (ta, sa), (tb, sb) = a, b
    da, db = d(sa), d(sb)
    side = 0
    for _ in range(60):
        if db == da:
            break
        t = (ta * db - tb * da) / (db - da)
        st = _hang_at(grasp, sa if abs(t - ta) <= abs(t - tb) else sb, s, t)
        dt = d(st)
        if abs(dt) <= KINK_RTOL * size:
            return t, st
        if (dt > 0) == (da > 0):
            ta, sa, da = t, st, dt
            if side == -1:
                db *= 0.5
            side = -1
        else:
            tb, sb, db = t, st, dt
            if side == 1:
                da *= 0.5
            side = 1
        if abs(tb - ta) <= TILT_STEP_RTOL * size:
            return t, st
    raise ExactSolveError(f"two table nodes could not be levelled at squeeze {1e3 * s:.3g} mm")


def balanced_tilt(grasp: ExactGrasp, start: ExactState, s: float, tau0: float):
    """The tilt of the hanging ring at squeeze ``s`` (m) where the work is stationary, every node
    on the table (module docstring): a walk from ``tau0`` down the work W(s, tau) = max_j W_j.

    On the side where node k is lowest, Newton steps on dW_k/dtau = 0 (the curvature from a
    finite-difference probe, then secant; uphill or on a concave stretch a bounded step
    downhill); a step after which another node j is lower crosses a kink, located by
    :func:`_kink`. The walk stops at a stationary point with one node touching (|dW_k/dtau|
    below TILT_FORCE_RTOL of the weight) or at a kink whose one-sided slopes have opposite signs
    (or vanish: two nodes touch); at a kink with both slopes of one sign it goes on along the
    descending side's lowest node. A stationary point need not be a minimum in tau: a ring
    balanced on a bulge of its bottom at zero tilt (a symmetric squeeze) stays there, and
    tilting it would do less work at this squeeze but tilt one finger force out of its cone
    too (the family is the balanced one; docs/table-contact.md).

    Returns (hanging state, tau, touching nodes (1 or 2 node indices)); the state is not
    lifted (its lowest table node is the touching one).

    Raises ExactSolveError when the walk does not settle in TILT_ITERATIONS steps.
    """
    size, W = grasp.ring.size, grasp.ring.weight
    cand = list(grasp.supports)
    gtol = TILT_FORCE_RTOL * W
    tau, st = float(tau0), _hang_at(grasp, start, s, float(tau0))
    forced, prev = None, None  # the node followed off a kink; (tau, slope, node) of the last step
    for _ in range(TILT_ITERATIONS):
        y = st.positions[cand, 1]
        k = int(np.argmin(y)) if forced is None else forced
        slopes, _ = _tilt_slopes(grasp, st)
        g = float(slopes[k])
        if abs(g) <= gtol:
            return st, tau, (cand[k],)
        if prev is not None and prev[2] == k and prev[1] != g:
            c = (g - prev[1]) / (tau - prev[0])
        else:
            h = -math.copysign(TILT_PROBE * size, g)
            probe = _hang_at(grasp, st, s, tau + h)
            c = (float(_tilt_slopes(grasp, probe)[0][k]) - g) / h
        step = -g / c if c > 0 else -math.copysign(TILT_MAX_STEP * size, g)
        step = math.copysign(min(abs(step), TILT_MAX_STEP * size), step)
        if abs(step) <= TILT_STEP_RTOL * size:
            return st, tau, (cand[k],)
        tn = tau + step
        sn = _hang_at(grasp, st, s, tn)
        yn = sn.positions[cand, 1]
        kn = int(np.argmin(yn))
        if yn[kn] >= yn[k] - KINK_RTOL * size:  # k is still the lowest: a plain step
            prev, tau, st, forced = (tau, g, k), tn, sn, None
            continue
        tk, sk = _kink(grasp, s, (tau, st), (tn, sn), k, kn, size)
        yk = sk.positions[cand, 1]
        low = int(np.argmin(yk))
        if yk[low] < min(yk[k], yk[kn]) - KINK_RTOL * size:  # a third node is lower there: walk on
            prev, tau, st, forced = None, tk, sk, None
            continue
        sl, dy = _tilt_slopes(grasp, sk)
        gk, gj = float(sl[k]), float(sl[kn])
        if min(gk, gj) <= gtol and max(gk, gj) >= -gtol:  # the one-sided slopes straddle zero
            return sk, tk, tuple(sorted((cand[k], cand[kn])))
        # both slopes of one sign: descend along the side's lowest node (right: the one falling faster)
        pair = (k, kn)
        forced = pair[int(np.argmax(dy[list(pair)]))] if gk > 0 else pair[int(np.argmin(dy[list(pair)]))]
        prev, tau, st = None, tk, sk
    raise ExactSolveError(f"the balanced tilt of the hanging ring was not found at squeeze {1e3 * s:.3g} mm")


def lift_off_family(grasp: ExactGrasp, s_values, space, start=None, pair=None, failures: list | None = None):
    """The exact lift-off states along the squeezes ``s_values`` (m), in order (continuation
    from ``start`` = (hanging state, tau), the hanging ring at the rest finger positions by default).

    Two supports: the two levelled and on the table. Every node on the table
    (:func:`every_node_on_table`): with ``pair`` (two node indices) those two levelled and on the
    table (the pair's family: valid where every other node is above the table); without, the
    balanced tilt (:func:`balanced_tilt`) with the lowest node(s) on the table.

    Returns a list of (s, Psi (4,), work W (J), feasibility value, hanging state, tau, touching
    nodes, narrowed margin (rad)). The feasibility value is the narrowed margin, except in a
    pair's family where another node is below the table: there it is the smaller of the margin
    and that node's height over the size (negative: the state is no lift-off state).
    Raises ExactSolveError where a state cannot be found, unless ``failures`` is a list: then the
    states followed up to there are returned and the error is appended to ``failures``.
    """
    ring = grasp.ring
    size, k = ring.size, space.kappa * space.mu
    pi_rest = ring.potential(grasp.rest.displacement.ravel())
    table = every_node_on_table(grasp)
    others = None
    if table and pair is not None:
        others = [n for n in grasp.supports if n not in pair] + list(grasp.fingers)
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
            if table and pair is None:
                state, tau, touching = balanced_tilt(grasp, state, float(s), tau)
                b = -float(state.positions[list(grasp.supports), 1].min())  # the lowest node onto y = 0
            else:
                state, tau = _level(grasp, state, float(s), tau, size, pair)
                b = -float(_gaps(grasp, state, pair)[0])  # lift both supports (the pair) onto y = 0
                touching = grasp.supports if pair is None else tuple(sorted(int(n) for n in pair))
        except ExactSolveError as exc:
            if failures is None:
                raise
            failures.append(exc)
            break
        psi = np.array([s, b, -s, b + tau])
        u = state.displacement.ravel().copy()
        u[1::2] += b
        margin = _margin(grasp, state, k)
        value = margin
        if others is not None:
            low = float(state.positions[others, 1].min()) + b
            if low < 0:
                value = min(margin, low / size)
        out.append((float(s), psi, ring.potential(u) - pi_rest, value, state, tau, touching, margin))
    return out


def exact_goal(grasp: ExactGrasp, space, s_hint: float, pair=None) -> ExactGoal:
    """The least-work exact lift-off state with both finger forces in their narrowed cones, on
    one family of :func:`lift_off_family` (``pair``: every node on the table, that pair's family).

    ``s_hint`` (m, > 0 squeezes): the scale of the squeeze to scan (the linear goal's psi_3x).
    """
    size = grasp.ring.size
    s_max = SCAN_FACTOR * abs(s_hint) if s_hint else 0.05 * size
    sign = 1.0 if s_hint >= 0 else -1.0
    grid = sign * np.linspace(0.0, s_max, SCAN_STATES + 1)
    failures: list = []
    fam = lift_off_family(grasp, grid, space, pair=pair, failures=failures)
    ok = [i for i, f in enumerate(fam) if f[3] >= 0]
    if failures:  # the family is followed continuously up to where a state could not be found
        where = f"followed up to the squeeze {1e3 * abs(fam[-1][0]):.3g} mm" if fam else "not followed from rest"
        if not ok:
            return ExactGoal(False, None, None, None, f"the exact lift-off states could not be followed ({where}, "
                                                      f"none of them valid): {failures[0]}")
    if not ok:
        best = max(f[7] for f in fam if f[3] == f[7]) if any(f[3] == f[7] for f in fam) else None
        if best is None:
            return ExactGoal(False, None, None, None, "no exact lift-off state of the family keeps every other node "
                                                      "above the table")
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
                c = lift_off_family(grasp, [s], space, start=(b[4], b[5]), pair=pair)[0]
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
    touching = tuple(int(n) for n in best[6])
    if every_node_on_table(grasp):
        low = float(best[4].positions[list(grasp.fingers), 1].min()) + float(best[1][1])
        if low < -FINGER_GAP_RTOL * size:
            return ExactGoal(False, None, None, None, f"at the least-work exact lift-off state a finger node is "
                                                      f"{-1e3 * low:.3g} mm below the table", touching)
        heights = best[4].positions[list(grasp.supports), 1] + float(best[1][1])
        near = [int(n) for n, h in zip(grasp.supports, heights) if h <= 1e-9 * size]
        touching = tuple(sorted(set(touching) | set(near)))
    return ExactGoal(True, best[1], best[2], math.degrees(best[7]), None, touching)


def exact_table_goal(grasp: ExactGrasp, space, s_hint: float, pairs=()) -> ExactGoal:
    """Every node on the table: the least-work exact goal over several families of lift-off
    states (:func:`exact_goal` on each): the families of the node pairs ``pairs`` (two nodes
    levelled on the table, the rest above it: the two supports, the linear table model's goal
    pair) and the balanced family (:func:`balanced_tilt`). On a stiff ring resting on its two
    supports the supports' family is the two-support model's, and so is the goal (up to round-off).

    The families are one-dimensional slices of the two-dimensional set of lift-off states
    (squeeze and tilt); the goal is the least-work valid state over them, not proven least over
    the whole set (module docstring).
    """
    seen, families = set(), []
    for pr in pairs:
        key = frozenset(int(n) for n in pr)
        if len(key) == 2 and key.issubset(grasp.supports) and key not in seen:
            seen.add(key)
            families.append(tuple(int(n) for n in pr))
    families.append(None)
    best, reasons = None, []
    for pr in families:
        g = exact_goal(grasp, space, s_hint, pair=pr)
        if g.feasible:
            if best is None or g.work < best.work:
                best = g
        else:
            label = "balanced family" if pr is None else f"nodes {pr[0]} and {pr[1]} on the table"
            reasons.append(f"{label}: {g.reason}")
    if best is not None:
        return best
    return ExactGoal(False, None, None, None, "no exact lift-off state with every node on the table was found ("
                                              + "; ".join(reasons) + ")")


def plan_exact(obj, space, linear_goal, linear_path, states_per_segment: int = 20, *, rng=None, options=None,
               max_iterations: int = 0, table_contacts=None):
    """A plan under exact mechanics: unless the rest state is proven isolated
    (:func:`~fingerlift.hollow.exact_tree.exact_start_isolated`: no path leaves it, and no goal is
    searched for), the exact goal (:func:`exact_goal`), then the first
    candidate path whose every edge :func:`~fingerlift.hollow.exact_edge.check_edge` accepts:
    the straight squeeze from rest, then the linear plan's path with its goal replaced by the
    exact one; when neither holds and ``max_iterations`` > 0, the tree search under exact
    mechanics (:func:`~fingerlift.hollow.exact_tree.tree_search`, drawing from ``rng`` with the
    ``[planner]`` ``options``).

    With ``table_contacts`` (``[mechanics] table = "nodes"``: the linear rest state's contact
    set, where the exact rest's active-set loop starts) every node but the fingers is a
    unilateral table contact throughout: the exact rest state, the goal (the last table node
    leaving, :func:`balanced_tilt`), every edge check and the tree search
    (:func:`~fingerlift.hollow.exact.exact_grasp`). ``linear_goal`` and ``linear_path`` are then
    the linear table model's (:class:`~fingerlift.hollow.table.TableSpace`).

    What a found path guarantees is :func:`~fingerlift.hollow.exact_edge.check_edge`'s: every
    accepted state along it is an exact equilibrium with every contact unilateral (no table node
    below the table by more than 1e-11 of the size, no table force pulling, with every node on the
    table no finger node below it either) and both finger forces inside their narrowed cones, and
    the goal is an exact lift-off state; between accepted states the margins are an estimate
    (within the step control's tolerance where the margins' curvature varies little), not a bound.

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
        grasp = exact_grasp(obj, space, table_contacts)
    except ExactSolveError as exc:
        return {**base, "reason": f"under exact mechanics no rest state was found: {exc}"}
    rest = grasp.rest
    if not rest.stable or rest.self_intersecting:
        on = "its supports" if table_contacts is None else "its table contacts"
        why = "crosses itself" if rest.self_intersecting else (
            f"is not stable on {on} (lowest constrained stiffness {rest.stability:.2g} of the undeformed ring's)")
        return {**base, "grasp": grasp,
                "reason": f"under exact mechanics the ring at rest {why}: it cannot be lifted from this rest state"}
    # the proof holds the supports as the paper's model does (their forces' rates); with every
    # node a unilateral contact a motion may release table nodes, which those rates do not see
    isolated, weight = exact_start_isolated(grasp, space) if table_contacts is None else (False, 0.0)
    if isolated:  # a proven bound: no path leaves rest, so no goal is searched for
        return {**base, "grasp": grasp,
                "reason": "under exact mechanics every finger motion from rest pushes a finger force out of its "
                          "narrowed friction cone at once: no path leaves the resting state (proven to first order "
                          f"at rest by a positive combination of the start cone's rows that vanishes, least weight "
                          f"{weight:.2g}); the exact goal was not searched for"}
    hint = float(linear_goal.psi[0]) if linear_goal is not None and linear_goal.feasible else 0.0
    if table_contacts is None:
        goal = exact_goal(grasp, space, hint)
    else:  # the two supports' family, the linear table goal's pair's and the balanced one
        pairs = [tuple(space.supports)]
        if linear_goal is not None and linear_goal.feasible and len(linear_goal.active) == 2:
            pairs.append(tuple(linear_goal.active))
        goal = exact_table_goal(grasp, space, hint, pairs)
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
