"""The trust check of a hollow plan: its path replayed under geometrically exact mechanics.

The plan's states Psi (finger displacements from rest, eq. 4) are applied to the exact ring
(:mod:`fingerlift.fem.exact_ring`: the same discrete energy as the paper's ring, with exact
kinematics) by continuation from its own exact rest state: rest -> every path vertex, each
segment at ``states_per_segment`` equally spaced states (each state the warm start of the
next; the continuation halves its step where Newton fails), the supports unilateral. At the
goal, if the table still carries the object, the fingers rise on along +y until it lifts
(the true lift-off state), and those states count too.

At every state with non-zero finger forces, the angle theta_i between finger force f_i and the
deformed inward normal N_i (eq. 15's definition, current configuration) gives the margins

    narrowed cone: atan(kappa mu) - |theta_i|,   true cone: atan(mu) - |theta_i|   (eq. 14),

and the report (plan.json's ``nonlinear``) carries their minima over the whole path, the table
force at the goal, the extra lift, the sag, the rest state's stability and self-intersection.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ExactSolveError
from ..fem.exact_grasp import ExactGrasp, ExactState, exact_table_grasp
from ..fem.exact_rest import ExactRest, exact_rest
from ..fem.exact_ring import ExactRing
from ..planning.trust import CONE_TOL_DEG, PENETRATION_RTOL, trust_verdict, trust_warning

#: Forces below this fraction of the weight have no direction: their states carry no cone angle.
ZERO_FORCE_RTOL = 1e-9
#: The object lifts at a state where the table carries at most this fraction of its weight.
LIFT_RTOL = 1e-6
#: States on the lift from the goal to the true lift-off.
LIFT_STATES = 5
#: worst_states: the fraction of the first edge standing for t -> 0+
T0_FRACTION = 1e-6
#: worst_states: how many sampled minima of the margin are refined, and to what fraction of a segment
REFINE_MINIMA = 1
XATOL = 1e-3

_UP = np.array([0.0, 1.0, 0.0, 1.0])


def _angles(state: ExactState) -> np.ndarray:
    """Angles (rad) between each finger force and its deformed inward normal, NaN without force."""
    f, a = state.finger_forces, state.normals
    crs = f[:, 0] * a[:, 1] - f[:, 1] * a[:, 0]
    dot = (f * a).sum(axis=1)
    return np.arctan2(crs, dot)


def _translated(grasp: ExactGrasp, state: ExactState, lift: float) -> ExactState:
    """``state`` moved up by ``lift`` (m) (an equilibrium again while hanging: the energy is
    invariant under translations and gravity's work changes by a constant)."""
    disp = state.displacement + np.array([0.0, lift])
    k = len(grasp.supports)
    return ExactState(state.psi + lift * _UP, disp, grasp.ring.nodes + disp, state.finger_forces.copy(),
                      np.zeros(k), np.zeros(k, bool), state.normals.copy(), state.info)


#: Exact rest states already found, keyed by the ring's data and the supports (:func:`cached_rest`).
_RESTS: dict = {}
#: At most this many are kept (a sweep has one object and one pair of supports).
REST_CACHE_SIZE = 8


def cached_rest(ring: ExactRing, supports) -> ExactRest:
    """:func:`~fingerlift.fem.exact_rest.exact_rest` of ``ring`` on ``supports``, found once per
    object and pair of supports in a process (a sweep's placements of one object share it).

    The key is the ring's data itself (reference nodes, E A, E I, load, closed), so a hit is
    the rest state that the same call would compute: exact_rest is a pure function of them
    (it starts from the reference every time) and runs on a copy of the ring, so ``ring``'s own
    caches (the last tangent, the free-dof patterns) are the same after a hit as after a miss and
    results do not depend on which placement came first. The cached arrays are read-only. A
    failure is not cached.
    """
    key = (ring.nodes.tobytes(), float(ring.axial), float(ring.bending), ring.load.tobytes(), bool(ring.closed),
           tuple(int(s) for s in supports))
    rest = _RESTS.get(key)
    if rest is None:
        # on a ring of its own: ``ring``'s caches then hold the same whether the rest was a hit or not
        rest = exact_rest(ExactRing(ring.nodes, ring.axial, ring.bending, ring.load, closed=ring.closed), supports)
        for a in (rest.positions, rest.displacement, rest.support_forces):
            a.flags.writeable = False
        if len(_RESTS) >= REST_CACHE_SIZE:
            _RESTS.clear()
        _RESTS[key] = rest
    return rest


def clear_rest_cache() -> None:
    """Forget the rest states kept by :func:`cached_rest`."""
    _RESTS.clear()


def exact_grasp(obj, space, table_contacts=None) -> ExactGrasp:
    """The exact ring of ``obj`` at its exact rest state, held at ``space``'s fingers and supports;
    with ``table_contacts`` (the linear rest contact set of ``[mechanics] table = "nodes"``)
    every node but the fingers is a unilateral table contact instead
    (:func:`~fingerlift.fem.exact_grasp.exact_table_grasp`, starting from that set).

    The rest state on the two supports is found once per object (:func:`cached_rest`).

    Raises ExactSolveError when no rest state is found.
    """
    ring = ExactRing.from_object(obj)
    if table_contacts is not None:
        return exact_table_grasp(ring, space.fingers, table_contacts)
    return ExactGrasp(ring, cached_rest(ring, space.supports), space.fingers, space.supports)


def replay_exact(grasp: ExactGrasp, space, path, states_per_segment: int = 20):
    """Replay ``path`` under exact mechanics.

    Parameters
    ----------
    grasp : ExactGrasp
        From :func:`exact_grasp`.
    space : HollowCSpace
        The plan's placement (fingers, supports, mu, kappa).
    path : (k, 4) array or None
        Path vertices (m), rest (zeros) first, the goal last.
    states_per_segment : int
        States per path segment, both ends included.

    Returns
    -------
    dict with ``rest`` (ExactRest), ``states`` (ExactStates along the path, the goal last),
    ``lift`` (ExactStates from the goal up to the true lift-off, which is the last; empty when
    the goal lifts), ``refined`` (the extra states of :func:`worst_states`), ``extra_lift`` (m or
    None), ``grasp`` (ExactGrasp).

    Raises
    ------
    ExactSolveError
        Newton failed somewhere (the message says where).
    """
    out = {"rest": grasp.rest, "grasp": grasp, "states": [], "lift": [], "refined": [], "extra_lift": None}
    if path is None or len(path) < 2:
        return out
    path = np.asarray(path, float)
    state = grasp.rest_state()
    ts = np.linspace(0.0, 1.0, max(int(states_per_segment), 2))[1:]
    for a, b in zip(path[:-1], path[1:]):
        for t in ts:
            try:
                state = grasp.solve((1.0 - t) * a + t * b, state)
            except ExactSolveError as exc:
                raise ExactSolveError(f"exact replay failed at Psi = {np.round(1e3 * ((1 - t) * a + t * b), 3).tolist()} mm: {exc}") from None
            out["states"].append(state)
    goal = state
    out["refined"] = worst_states(grasp, space, path, out["states"], len(ts) + 1)
    if not goal.lifted and goal.support_forces.sum() > LIFT_RTOL * space.weight:
        hang = grasp.hang(goal.psi, goal)  # the supports released at the goal's finger positions
        gap = hang.positions[list(grasp.supports), 1]  # support heights when hanging at the goal (m)
        extra = max(0.0, -float(gap.min()))
        out["extra_lift"] = extra
        lifted = _translated(grasp, hang, extra)
        for h in np.linspace(0.0, extra, LIFT_STATES + 1)[1:-1]:
            state = grasp.solve(goal.psi + h * _UP, state)
            out["lift"].append(state)
        out["lift"].append(lifted)
    return out


def _worst_angle(state: ExactState, floor: float) -> float | None:
    """Largest |angle| (rad) between a finger force and its normal, None without finger force."""
    th = np.abs(_angles(state))
    has = np.linalg.norm(state.finger_forces, axis=1) > floor
    return float(th[has].max()) if has.any() else None


def worst_states(grasp: ExactGrasp, space, path, states, per_segment: int) -> list:
    """Exact states where the cone margins are least, located rather than sampled.

    The sampled replay misses the worst state, which is usually at an event: a support
    releasing or touching (where the angle has a kink), or t -> 0+ along the first edge (the
    forces vanish at rest, their direction has a limit). Two searches add states:

    * t = T0_FRACTION along the first edge (the limit t -> 0+, up to O(T0_FRACTION));
    * around each of the REFINE_MINIMA lowest sampled local minima of the margin, a bounded
      scalar minimization (Brent's, scipy) of the largest finger angle over the two sampling
      intervals beside it, to XATOL of the segment (at a kink the angle's slope is a few
      degrees per segment: a few thousandths of a degree); each trial state is an exact
      equilibrium continued from the nearest state already known. A kink (an event) is a minimum
      Brent's method brackets too.

    Returns the states evaluated (their minima are the report's margins).
    """
    from scipy.optimize import minimize_scalar

    floor = ZERO_FORCE_RTOL * space.weight
    path = np.asarray(path, float)
    if len(path) < 2 or not states:
        return []
    extra = []
    rest = grasp.rest_state()
    try:
        extra.append(grasp.solve(path[0] + T0_FRACTION * (path[1] - path[0]), rest))
    except ExactSolveError:
        pass
    ts = np.linspace(0.0, 1.0, per_segment)
    per = per_segment - 1  # states per segment in ``states`` (t = ts[1:])
    angles = [_worst_angle(st, floor) for st in states]
    minima = []
    for i, th in enumerate(angles):
        if th is None:
            continue
        left = angles[i - 1] if i > 0 and angles[i - 1] is not None else -math.inf
        right = angles[i + 1] if i + 1 < len(angles) and angles[i + 1] is not None else -math.inf
        if th >= left and th >= right:
            minima.append((th, i))
    for _, i in sorted(minima, reverse=True)[:REFINE_MINIMA]:
        seg, j = divmod(i, per)
        a, b = path[seg], path[seg + 1]
        lo, hi = ts[j], ts[min(j + 2, per)]  # the intervals beside t = ts[j + 1]
        known = [(lo, states[i - 1] if i > 0 else rest), (ts[j + 1], states[i])]

        def negative_angle(t, a=a, b=b, known=known):
            warm = min(known, key=lambda ks: abs(ks[0] - t))[1]  # continue from the nearest state
            try:
                st = grasp.solve(a + t * (b - a), warm)
            except ExactSolveError:
                return 0.0
            extra.append(st)
            known.append((t, st))
            th = _worst_angle(st, floor)
            return -th if th is not None else 0.0

        minimize_scalar(negative_angle, bounds=(lo, hi), method="bounded", options={"xatol": XATOL})
    return extra


def _margins(states, space) -> tuple[float | None, float | None]:
    """Smallest narrowed-cone and true-cone margins (degrees) over the states with force."""
    narrow, true = math.inf, math.inf
    k_angle, mu_angle = math.atan(space.kappa * space.mu), math.atan(space.mu)
    floor = ZERO_FORCE_RTOL * space.weight
    for s in states:
        th = np.abs(_angles(s))
        has = np.linalg.norm(s.finger_forces, axis=1) > floor
        if has.any():
            narrow = min(narrow, float((k_angle - th[has]).min()))
            true = min(true, float((mu_angle - th[has]).min()))
    if not math.isfinite(narrow):
        return None, None
    return math.degrees(narrow), math.degrees(true)


def nonlinear_report(obj, space, path=None, *, model: str = "linear", states_per_segment: int = 20,
                     table_contacts=None) -> dict:
    """The ``nonlinear`` key of plan.json: ``path`` (None for an infeasible plan) re-examined
    under geometrically exact mechanics.

    Keys: ``model`` (the mechanics that planned it), ``lifts_at_goal``, ``table_force_at_goal``
    (N, total), ``extra_lift`` (m further along +y until the supports release; None if it lifts),
    ``min_cone_margin_deg`` and ``min_true_cone_margin_deg`` (kappa-narrowed and mu cones, over
    the whole path, the lift to the true lift-off included; None without finger forces),
    ``sag`` (m, largest displacement at rest), ``sag_ratio`` (sag / size), ``rest_stable``,
    ``self_intersecting`` (any state), ``ok``; and also ``rest_stability`` (the lowest
    eigenvalue of the constrained tangent stiffness at rest over that of K), ``true_lift_off``
    (Psi, m), ``states`` (number of exact states), ``error`` (why the replay stopped, or None),
    ``mu_required`` (the friction coefficient the plan needs, tan of its largest finger angle),
    ``max_penetration`` (m, deepest any node goes below the table; with the paper's two supports
    the exact model holds only them, so a node below the table by more than PENETRATION_RTOL of
    the size makes ``ok`` false: the table would push it, and the plan's forces are not the
    object's), ``verdict`` ("holds", "marginal" or "fails":
    :func:`~fingerlift.planning.trust.trust_verdict`) and ``warning`` (one plain-English line
    when not ok, else None). The margins include the located worst states of
    :func:`worst_states`, not only the samples. With ``table_contacts`` (``[mechanics] table =
    "nodes"``: the linear rest contact set) every node is a unilateral table contact in the exact
    model too (:func:`exact_grasp`), ``table`` is "nodes" and ``table_force_at_goal`` sums every
    node's force.
    """
    report = {"model": model, "lifts_at_goal": False, "table_force_at_goal": None, "extra_lift": None,
              "min_cone_margin_deg": None, "min_true_cone_margin_deg": None, "sag": None, "sag_ratio": None,
              "rest_stable": False, "rest_stability": None, "self_intersecting": False, "true_lift_off": None,
              "states": 0, "error": None, "ok": False, "mu_required": None, "max_penetration": None,
              "verdict": "fails", "warning": None}
    if table_contacts is not None:
        report["table"] = "nodes"
    try:
        grasp = exact_grasp(obj, space, table_contacts)
    except ExactSolveError as exc:
        report["error"] = str(exc)
        report["warning"] = trust_warning(report)
        return report
    rest = grasp.rest
    report.update(sag=rest.sag, sag_ratio=rest.sag / space.size, rest_stable=rest.stable,
                  rest_stability=rest.stability, self_intersecting=rest.self_intersecting)
    if path is not None and len(path) >= 2:
        try:
            result = replay_exact(grasp, space, path, states_per_segment)
        except ExactSolveError as exc:
            report["error"] = str(exc)
        else:
            goal = result["states"][-1]
            every = result["states"] + result["lift"]
            narrow, true = _margins(every + result["refined"], space)
            last = every[-1]
            table = float(goal.support_forces.sum())
            lifts = goal.lifted or table <= LIFT_RTOL * space.weight
            report.update(
                lifts_at_goal=lifts, table_force_at_goal=table,
                extra_lift=None if lifts else result["extra_lift"],
                min_cone_margin_deg=narrow, min_true_cone_margin_deg=true,
                self_intersecting=bool(rest.self_intersecting or any(grasp.ring.self_intersecting(s.displacement)
                                                                     for s in every)),
                true_lift_off=last.psi.tolist(), states=len(every),
                max_penetration=max(0.0, -min(float(st.positions[:, 1].min()) for st in every)))
            if true is not None:  # the friction the plan needs: tan of its largest finger angle
                report["mu_required"] = math.tan(math.atan(space.mu) - math.radians(true))
    depth = report["max_penetration"]
    report["ok"] = bool(report["error"] is None and report["rest_stable"] and not report["self_intersecting"]
                        and report["lifts_at_goal"] and report["min_cone_margin_deg"] is not None
                        and report["min_cone_margin_deg"] >= -CONE_TOL_DEG
                        and (depth is None or depth <= PENETRATION_RTOL * space.size))
    if path is None:
        report["ok"] = False
    report["verdict"] = trust_verdict(report, space.mu, space.weight, space.size)
    report["warning"] = trust_warning(report, has_path=path is not None, size=space.size)
    return report


def rest_report(obj, supports) -> dict:
    """The exact rest state in a few numbers (for ``fingerlift show``): ``sag`` (m),
    ``sag_ratio``, ``rest_stable``, ``rest_stability``, ``self_intersecting``, ``error`` and
    ``warning`` (one line when the rest is unstable or crosses itself, else None)."""
    size = float(np.ptp(obj.nodes, axis=0).max())
    out = {"sag": None, "sag_ratio": None, "rest_stable": False, "rest_stability": None,
           "self_intersecting": False, "error": None, "warning": None}
    try:
        rest = exact_rest(ExactRing.from_object(obj), supports)
    except ExactSolveError as exc:
        out["error"] = str(exc)
        out["warning"] = trust_warning({**out, "ok": False}, has_path=False)
        return out
    out.update(sag=rest.sag, sag_ratio=rest.sag / size, rest_stable=rest.stable, rest_stability=rest.stability,
               self_intersecting=rest.self_intersecting)
    out["warning"] = trust_warning({**out, "ok": rest.stable and not rest.self_intersecting}, has_path=False)
    return out


def rest_check(scenario, space) -> dict:
    """The summary keys of ``fingerlift show`` from :func:`rest_report`: ``sag``, ``sag_ratio``,
    ``rest_stable``, ``rest_stability``, ``self_intersecting``, ``warning``."""
    exact = rest_report(scenario.build_object(), space.supports)
    return {k: exact[k] for k in ("sag", "sag_ratio", "rest_stable", "rest_stability", "self_intersecting", "warning")}
