"""The goal estimate for solid objects (Section IV-B, eqs. 25-31) and the first squeeze that
finds a contact region to estimate it from (IV-C).

* Goal (IV-B). With a contact set held sticking and the table gone, every node is an affine
  function of Phi (eq. 26); lift-off puts the lowest node at the table (eqs. 25, 27: a line
  Phi = Phi_0 + t V0 in the C-space). Along it the aggregate forces are affine in t, so the cone
  constraints (29), (30) bound t to an interval, and the total potential energy (31) is a
  quadratic in t: the goal is its minimizer on the interval. The lowest node is raised by a
  clearance LIFT_CLEARANCE * size so that the goal has left the table.
* Margin. The energy's minimum usually lies outside the interval, so the minimizer is an end of
  it: a state whose aggregate force is exactly on the edge of the narrowed cone. A simulated
  path reaching it is then valid or not by the details of its slip (and of the mesh): the
  estimate's cones (29), (30) are narrowed once more, by GOAL_CONE_MARGIN of kappa mu (a
  dimensionless tolerance, the same on every mesh), so that the goal lies inside the cone the
  motions are checked against (the solid form of the rule that a goal called feasible is valid).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .contact import FREE, STICK, ContactError, ContactState, aggregate_forces, solve_state, state_rates
from .space import SolidSpace

#: The goal lifts the lowest node this far above the table, relative to the object's size.
LIFT_CLEARANCE = 1e-3
#: The goal's aggregate forces keep this fraction of kappa mu (in tan) inside the narrowed cones.
GOAL_CONE_MARGIN = 0.03
#: Squeeze explored for the first contact region, relative to the distance between the fingertips.
SQUEEZE_LIMIT = 0.1
SQUEEZE_SAMPLES = 40


# -- the goal estimate (IV-B) ------------------------------------------------------------------
@dataclass(frozen=True)
class GoalEstimate:
    """The least-energy lift-off state for a contact set held sticking.

    Attributes
    ----------
    feasible : bool
    phi : (2,) ndarray or None
        Phi* (m).
    contacts : tuple of two tuples
        The contact set T_1, T_2 the estimate holds (:meth:`SolidSpace.contacts`: boundary
        nodes, and i + 0.5 for a contact point on the segment (i, i + 1)).
    line : ((2,), (2,)) ndarrays
        Phi_0 and the unit direction V0 of the lift-off line, eq. (27).
    interval : (float, float)
        Range of t (m) keeping both aggregate forces in the narrowed cones, eqs. (29), (30).
    t : float or None
        The minimizer t* of the energy (31) on the interval.
    energy : float or None
        Total potential energy at the goal (J), relative to the undeformed object on the table.
    lowest : int
        The boundary node that touches the table at lift-off, eq. (25).
    reason : str or None
    glued : ContactState or None
        The state the estimate linearizes: the contact region glued, the table removed.
    """

    feasible: bool
    phi: np.ndarray | None
    contacts: tuple
    line: tuple
    interval: tuple
    t: float | None
    energy: float | None
    lowest: int
    reason: str | None
    glued: ContactState | None = None


def _stick_all(space: SolidSpace, state: ContactState) -> ContactState:
    """The state with its finger contacts glued where they are and the table removed."""
    R = space.model.radius
    mode = np.where(state.mode >= STICK, STICK, FREE).astype(np.int8)
    finger = np.where(mode == STICK, state.finger, -1).astype(np.int8)
    q = space.model.reference + state.u - state.centres[np.maximum(state.finger, 0)]
    offset = np.where((mode == STICK)[:, None], R * q / np.linalg.norm(q, axis=1, keepdims=True), 0.0)
    k = state.n_segments  # segment contacts stick where they are too
    return replace(state, mode=mode, finger=finger, offset=offset, sigma=np.zeros_like(state.sigma),
                   seg_mode=np.full(k, STICK, np.int8), seg_sigma=np.zeros(k, np.int8))


def estimate_goal(space: SolidSpace, state: ContactState, phi, max_squeeze: float = np.inf) -> GoalEstimate:
    """Goal estimate of Section IV-B from the contact region of ``state`` (reached at ``phi``).

    ``max_squeeze`` (m): a goal squeezing farther (s* > max_squeeze) is infeasible, outside the
    range the linear model and the planner explore (the planner passes the squeeze limit of
    :func:`squeeze_estimate`, :func:`squeeze_range`).
    """
    model, K, G = space.model, space.obj.stiffness(), space.obj.gravity()
    phi = np.asarray(phi, float)
    glued = _stick_all(space, state)
    contacts = space.contacts(glued)
    nan2 = (np.full(2, np.nan), np.full(2, np.nan))
    if not all(contacts):
        return GoalEstimate(False, None, contacts, nan2, (np.nan, np.nan), None, None, -1,
                            "a finger touches nothing: no lift-off with this contact region")
    try:
        base = solve_state(model, glued, space.centres(phi))
        rates = [state_rates(model, base, space.basis[:, k].reshape(2, 2)) for k in range(2)]
    except ContactError as exc:
        return GoalEstimate(False, None, contacts, nan2, (np.nan, np.nan), None, None, -1, str(exc))
    du = np.stack([r.du for r in rates], axis=-1)  # (nb, 2, 2): d u / d Phi, eq. (26)
    dF = np.stack([r.dF for r in rates], axis=-1)
    dS = np.stack([r.dS for r in rates], axis=-1)  # the segment contacts' forces (k, 2, 2)
    y = model.reference[:, 1] + base.u[:, 1]
    clearance = LIFT_CLEARANCE * model.size
    cond = model.condensation
    kmu = (1.0 - GOAL_CONE_MARGIN) * space.kappa * model.mu  # inside the narrowed cone (module docstring)
    low = int(np.argmin(y))
    for _ in range(model.nb):
        D = du[low, 1]  # d y_low / d Phi, eq. (25)
        if np.linalg.norm(D) == 0:
            return GoalEstimate(False, None, contacts, nan2, (np.nan, np.nan), None, None, low,
                                "the fingers cannot raise the lowest node")
        V0 = np.array([-D[1], D[0]]) / np.linalg.norm(D)  # eq. (27)
        phi0 = phi + D * (clearance - y[low]) / (D @ D)
        at = lambda dphi, X, base_: base_ + X @ dphi  # noqa: E731
        u0, u1 = at(phi0 - phi, du, base.u), du @ V0
        F0, F1 = at(phi0 - phi, dF, base.force), dF @ V0
        S0, S1 = at(phi0 - phi, dS, base.seg_force), dS @ V0
        # the aggregate forces F_a = agg0 + t agg1 (nodes and segment contacts, at the glued normals)
        agg0, agg1 = aggregate_forces(model, base, F0, S0), aggregate_forces(model, base, F1, S1)
        # linear constraints a + b t >= 0: eqs. (29), (30) as the two edges of each narrowed cone,
        # and both fingertips above the table
        a_, b_ = [], []
        for j in range(2):
            (at_, an), (bt, bn) = agg0[j], agg1[j]
            a_ += [kmu * an - at_, kmu * an + at_]
            b_ += [kmu * bn - bt, kmu * bn + bt]
            c0 = space.centres(phi0)[j, 1] - model.radius
            a_.append(c0)
            b_.append((space.basis @ V0).reshape(2, 2)[j, 1])
        lo, hi = -np.inf, np.inf
        for a, b in zip(a_, b_):
            if b > 0:
                lo = max(lo, -a / b)
            elif b < 0:
                hi = min(hi, -a / b)
            elif a < 0:
                lo, hi = np.inf, -np.inf
        # the total potential energy (31) along the line: E = e0 + e1 t + e2 t^2
        d0 = cond.displacement(u0.ravel())
        d1 = cond.displacement(u1.ravel()) - cond.displacement(np.zeros(2 * model.nb))
        e0 = 0.5 * d0 @ (K @ d0) - G @ d0
        e1 = d1 @ (K @ d0) - G @ d1
        e2 = 0.5 * d1 @ (K @ d1)
        if lo > hi:
            return GoalEstimate(False, None, contacts, (phi0, V0), (lo, hi), None, None, low,
                                "no lift-off state keeps both finger forces inside the friction cones narrowed by kappa")
        t = -e1 / (2 * e2) if e2 > 0 else (lo if e1 > 0 else hi)
        t = float(np.clip(t, lo, hi))
        if not np.isfinite(t):
            return GoalEstimate(False, None, contacts, (phi0, V0), (lo, hi), None, None, low,
                                "the lift-off energy is unbounded on the feasible range")
        y_goal = model.reference[:, 1] + u0[:, 1] + t * u1[:, 1]
        lower = int(np.argmin(y_goal))
        if y_goal[lower] >= y_goal[low] - 1e-9 * model.size:
            energy = float(e0 + t * (e1 + t * e2))
            goal = phi0 + t * V0
            if goal[0] > max_squeeze:
                return GoalEstimate(False, None, contacts, (phi0, V0), (float(lo), float(hi)), t, energy, low,
                                    f"the lift-off goal squeezes by {goal[0]:.4g} m, beyond the squeeze limit "
                                    f"({max_squeeze:.4g} m)")
            return GoalEstimate(True, goal, contacts, (phi0, V0), (float(lo), float(hi)), t, energy, low, None,
                                base)
        low = lower  # another node is lower at lift-off: it is the one of eq. (25)
    return GoalEstimate(False, None, contacts, nan2, (np.nan, np.nan), None, None, low, "no lowest node at lift-off")


def squeeze_range(space: SolidSpace, limit: float = SQUEEZE_LIMIT) -> float:
    """The largest squeeze (m) the planner explores and accepts in a goal: ``limit`` times the
    distance between the fingertip centres at the start."""
    return limit * float(np.linalg.norm(space.start.centres[1] - space.start.centres[0]))


def squeeze_estimate(space: SolidSpace, limit: float = SQUEEZE_LIMIT, samples: int = SQUEEZE_SAMPLES):
    """Squeeze (Phi = (s, 0)) until the goal estimate is feasible (IV-C, first step).

    The squeeze advances in ``samples`` equal motions up to ``limit`` times the fingertip
    distance (the ``[planner]`` keys squeeze_samples, squeeze_limit), estimating the goal from
    the contact region after each. An estimate whose goal squeezes beyond that limit is not
    feasible either. Returns the first feasible estimate (or the last infeasible one, or None)
    and a report dict.
    """
    s_max = squeeze_range(space, limit)
    state, last = space.start, None
    for k in range(1, samples + 1):
        phi = np.array([k * s_max / samples, 0.0])
        seg = space.motion(state, phi)
        if seg.t < 1.0:
            reason = (f"squeezing never makes the object liftable (the squeeze stops at s = "
                      f"{phi[0] - (1 - seg.t) * s_max / samples:.4g} m: {seg.violation})")
            break
        state = seg.state
        last = estimate_goal(space, state, phi, s_max)
        if last.feasible:
            return last, {"s": float(phi[0]), "contacts": [list(c) for c in last.contacts]}
    else:
        reason = f"squeezing by up to {s_max:.4g} m never makes the object liftable ({last.reason})"
    return (replace(last, reason=reason) if last is not None else None), {"s": None, "reason": reason}
