"""Grasp planning for solid objects (Section IV): C-space, goal estimate, planning loop, replay.

* C-space (IV-A). A state is Phi = (s, l) (m): the fingertip centres move by
  Psi = s b_s + l b_l from their start (first finger x, y, then second finger x, y), with
  b_s = (q2 - q1, q1 - q2) / (sqrt 2 |q2 - q1|) (positive s squeezes) and
  b_l = (0, 1, 0, 1) / sqrt 2, the paper's squeeze and lift vectors normalized to unit length.
  Friction makes states path-dependent, so validity belongs to motions: a motion is valid
  while the event-driven contact simulation along it (:mod:`fingerlift.solid.contact`), started
  from the state it leaves, keeps every finger's aggregate force inside the friction cone
  narrowed by kappa (eqs. 29, 30) and both fingertips above the table. Every node's force
  stays inside its own Coulomb cone by construction of the contact model.
* Goal (IV-B). With a contact set held sticking and the table gone, every node is an affine
  function of Phi (eq. 26); lift-off puts the lowest node at the table (eqs. 25, 27: a line
  Phi = Phi_0 + t V0 in the C-space). Along it the aggregate forces are affine in t, so the cone
  constraints (29), (30) bound t to an interval, and the total potential energy (31) is a
  quadratic in t: the goal is its minimizer on the interval. The lowest node is raised by a
  clearance LIFT_CLEARANCE * size so that the goal has left the table.
* Planning (IV-C). Squeeze (Phi = (s, 0)) until the goal estimate from the contact region
  reached is feasible; plan to that goal with the RRT of :mod:`fingerlift.planning.rrt`, whose edges
  are simulated from their parent's contact state; estimate the goal again from the contact
  region actually reached; repeat until the two regions agree (at most MAX_ROUNDS rounds).
* Post-processing. :func:`~fingerlift.planning.postprocess.sequential_drop` and
  :func:`~fingerlift.planning.postprocess.minimum_turns` assume that an edge is valid whatever the path
  before it, which friction breaks. Here the shortcut pass is redone along the path with the
  exact contact states: from the last kept vertex (in the state the kept path reaches it),
  jump to the farthest later vertex whose straight motion simulates validly and still ends
  lifted. If some jump fails (the state differs from the planner's), the planner's path is
  kept unchanged.
* Replay. The final path is simulated once more from the start (identical computations, hence
  identical states) and reported at every vertex and ``states_per_segment`` points per segment.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..planning.rrt import RRTOptions, rrt
from ..planning.seeding import make_rng, seed_json
from .contact import (
    FREE,
    STICK,
    BoundaryModel,
    ContactError,
    ContactState,
    aggregate_forces,
    simulate,
    solve_rates,
    solve_state,
    touching_state,
)

#: The goal lifts the lowest node this far above the table, relative to the object's size.
LIFT_CLEARANCE = 1e-3
#: Squeeze explored for the first contact region, relative to the distance between the fingertips.
SQUEEZE_LIMIT = 0.1
SQUEEZE_SAMPLES = 40
#: Goal-estimate / planning rounds (IV-C).
MAX_ROUNDS = 4
#: RRT iterations per round: min(planner.max_iterations, SOLID_ITERATIONS), each edge a simulation.
SOLID_ITERATIONS = 400
#: Fraction of a failing motion kept as a new tree state (a margin from the C-space boundary).
BACKOFF = 0.9


# -- the C-space ---------------------------------------------------------------------------
@dataclass(eq=False)
class SolidSpace:
    """The solid, its contact model, the start and the (s, l) parametrization of the fingertips.

    Build it with :meth:`SolidSpace.of`.

    Attributes
    ----------
    obj : SolidObject
    model : BoundaryModel
    rest : SolidRest
    start : ContactState
        Fingertips touching the resting object, no force (Phi = 0).
    basis : (4, 2) ndarray
        Columns b_s, b_l: Psi = basis @ Phi.
    kappa : float
    finger_nodes : (2,) ints
    """

    obj: object
    model: BoundaryModel
    rest: object
    start: ContactState
    basis: np.ndarray
    kappa: float
    finger_nodes: tuple

    @staticmethod
    def object_parts(scenario) -> tuple:
        """What every placement on the scenario's object shares: the mesh, its boundary
        condensation (for the scenario's mu and fingertip radius) and the resting state."""
        from ..fem.rest import solid_rest

        g = scenario.spec.grasp
        obj = scenario.build_object()
        return obj, BoundaryModel.of(obj, g.mu, g.finger_radius), solid_rest(obj)

    @classmethod
    def of(cls, scenario, parts: tuple | None = None) -> "SolidSpace":
        """Build the space of the scenario's placement, reusing :meth:`object_parts` if given."""
        g = scenario.spec.grasp
        obj, model, rest = parts if parts is not None else cls.object_parts(scenario)
        start = touching_state(model, rest, scenario.finger_nodes)
        q1, q2 = start.centres
        d = q2 - q1
        b_s = np.concatenate([d, -d]) / (np.sqrt(2.0) * np.linalg.norm(d))
        b_l = np.array([0.0, 1.0, 0.0, 1.0]) / np.sqrt(2.0)
        return cls(obj, model, rest, start, np.column_stack([b_s, b_l]), float(g.kappa),
                   tuple(int(i) for i in scenario.finger_nodes))

    def centres(self, phi) -> np.ndarray:
        """Fingertip centres (2, 2) at state ``phi`` (m)."""
        return self.start.centres + (self.basis @ np.asarray(phi, float)).reshape(2, 2)

    def motion(self, state: ContactState, phi_b):
        """Simulate the straight motion from ``state`` to ``phi_b`` (a :class:`~fingerlift.solid.contact.Segment`)."""
        return simulate(self.model, state, self.centres(phi_b), kappa=self.kappa)

    def contacts(self, state: ContactState) -> tuple:
        return tuple(tuple(int(i) for i in state.nodes_of(j)) for j in range(2))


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
        The contact set T_1, T_2 (boundary nodes) the estimate holds.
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
    return replace(state, mode=mode, finger=finger, offset=offset, sigma=np.zeros_like(state.sigma))


def estimate_goal(space: SolidSpace, state: ContactState, phi) -> GoalEstimate:
    """Goal estimate of Section IV-B from the contact region of ``state`` (reached at ``phi``)."""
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
        rates = [solve_rates(model, base, space.basis[:, k].reshape(2, 2)) for k in range(2)]
    except ContactError as exc:
        return GoalEstimate(False, None, contacts, nan2, (np.nan, np.nan), None, None, -1, str(exc))
    du = np.stack([r[0] for r in rates], axis=-1)  # (nb, 2, 2): d u / d Phi, eq. (26)
    dF = np.stack([r[1] for r in rates], axis=-1)
    y = model.reference[:, 1] + base.u[:, 1]
    clearance = LIFT_CLEARANCE * model.size
    cond = model.condensation
    kmu = space.kappa * model.mu
    n = base.offset / model.radius
    t_dir = np.stack([-n[:, 1], n[:, 0]], axis=1)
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
        # linear constraints a + b t >= 0: eqs. (29), (30) as the two edges of each narrowed cone,
        # and both fingertips above the table
        a_, b_ = [], []
        for j in range(2):
            idx = base.nodes_of(j)
            an, bn = np.sum(F0[idx] * n[idx]), np.sum(F1[idx] * n[idx])
            at_, bt = np.sum(F0[idx] * t_dir[idx]), np.sum(F1[idx] * t_dir[idx])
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
            return GoalEstimate(True, phi0 + t * V0, contacts, (phi0, V0), (float(lo), float(hi)), t, energy, low, None,
                                base)
        low = lower  # another node is lower at lift-off: it is the one of eq. (25)
    return GoalEstimate(False, None, contacts, nan2, (np.nan, np.nan), None, None, low, "no lowest node at lift-off")


# -- the planner's plug-ins -------------------------------------------------------------------
class SolidExtender:
    """The RRT's motion validator: simulates the straight motion from the parent's contact state.

    A motion that leaves the C-space is cut back to ``BACKOFF`` of its valid part; the state
    there is the simulation's own (dense output of the same trajectory).
    """

    def __init__(self, space: SolidSpace, backoff: float = BACKOFF):
        self.space = space
        self.backoff = backoff
        self.simulations = 0
        self.events = 0

    def extend(self, payload: ContactState, a: np.ndarray, b: np.ndarray):
        seg = self.space.motion(payload, b)
        self.simulations += 1
        self.events += seg.events
        if seg.t >= 1.0:
            return 1.0, seg.state
        lam = self.backoff * seg.t
        return lam, seg.state_at(lam)


class BoxSampler:
    """Uniform samples in the box of half-width ``scale`` |Phi*| around Phi*/2.

    The paper's vulnerability sampling (eq. 24) needs the forces at a sampled state, which
    for solids depend on the path to it, so samples are uniform.
    """

    def __init__(self, goal: np.ndarray, scale: float):
        r = scale * float(np.linalg.norm(goal))
        self.lo, self.hi = goal / 2 - r, goal / 2 + r

    def __call__(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(self.lo, self.hi)


# -- the result ---------------------------------------------------------------------------------
@dataclass
class ReportedState:
    """One replayed state: Phi (m), the contact state, whether it is a path vertex."""

    phi: np.ndarray
    state: ContactState
    vertex: bool


@dataclass
class SolidPlan:
    """Everything :func:`plan_solid` found for a solid object.

    Attributes
    ----------
    feasible : bool
        A valid path to a valid lift-off goal was found.
    reason : str or None
        Why not, otherwise.
    space : SolidSpace
    goal : GoalEstimate or None
        The estimate of the last round (the planned goal).
    rrt_path, path : (k, 2) ndarrays
        The planner's states and the post-processed subsequence (m).
    straight : dict
        ``{"feasible": bool, "first_violation": [s, l] or None}`` for the segment 0 -> Phi*.
    states : list of ReportedState
        The replay: the start, every path vertex, ``states_per_segment`` states per segment.
    rounds : list of dict
        One per planning round: the estimated goal and contact region, the reached one.
    """

    scenario: object
    seed: object
    space: SolidSpace | None
    feasible: bool
    reason: str | None
    goal: GoalEstimate | None = None
    rrt_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    straight: dict = field(default_factory=lambda: {"feasible": False, "first_violation": None})
    states: list = field(default_factory=list)
    rounds: list = field(default_factory=list)
    squeeze: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    @property
    def work(self) -> float | None:
        """Work done by the fingers along the replayed path (J)."""
        return float(self.states[-1].state.work) if self.feasible else None

    def state_json(self, rep: ReportedState) -> dict:
        model, st = self.space.model, rep.state
        agg = aggregate_forces(model, st)
        return {
            "phi": [float(v) for v in rep.phi],
            "displacement": model.full_displacement(st).tolist(),
            "forces": model.full_forces(st).tolist(),
            "finger_contacts": [st.nodes_of(j).tolist() for j in range(2)],
            "table_contacts": st.table_nodes.tolist(),
            "slipping": st.slipping.tolist(),
            "finger_forces": [st.finger_force(j).tolist() for j in range(2)],
            "aggregate_forces": agg.tolist(),
            "work": float(st.work),
            "vertex": bool(rep.vertex),
        }

    def to_json(self) -> dict:
        """The plan in the interfaces spec's solid ``plan.json`` format, plus extra fields."""
        sp_ = self.space
        g = self.scenario.spec.grasp
        lst = lambda a: np.asarray(a, float).tolist()  # noqa: E731
        out = {
            "kind": "solid",
            "scenario": self.scenario.name,
            "mu": float(g.mu), "kappa": float(g.kappa), "finger_radius": float(g.finger_radius),
            "seed": seed_json(self.seed),
            "finger_nodes": list(self.scenario.finger_nodes),
            "feasible": bool(self.feasible), "reason": self.reason,
            "goal": None if self.goal is None or self.goal.phi is None else lst(self.goal.phi),
            "work": self.work,
            "rrt_path": lst(self.rrt_path), "path": lst(self.path),
            "straight": self.straight,
            "rounds": self.rounds,
            "squeeze": self.squeeze,
            "stats": self.stats,
        }
        # the fingertips could not be placed (sp_ is None): the spec's keys stay, empty
        out["finger_centres"] = None if sp_ is None else lst(sp_.start.centres)
        out["basis"] = None if sp_ is None else {"s": lst(sp_.basis[:, 0]), "l": lst(sp_.basis[:, 1])}
        out["weight"] = None if sp_ is None else float(sp_.model.weight)
        out["states"] = [] if sp_ is None else [self.state_json(r) for r in self.states]
        return out


# -- the planning loop (IV-C) --------------------------------------------------------------------
def squeeze_estimate(space: SolidSpace):
    """Squeeze (Phi = (s, 0)) until the goal estimate is feasible (IV-C, first step).

    The squeeze advances in SQUEEZE_SAMPLES equal motions up to SQUEEZE_LIMIT times the
    fingertip distance, estimating the goal from the contact region after each. Returns the
    first feasible estimate (or the last infeasible one, or None) and a report dict.
    """
    s_max = SQUEEZE_LIMIT * float(np.linalg.norm(space.start.centres[1] - space.start.centres[0]))
    state, last = space.start, None
    for k in range(1, SQUEEZE_SAMPLES + 1):
        phi = np.array([k * s_max / SQUEEZE_SAMPLES, 0.0])
        seg = space.motion(state, phi)
        if seg.t < 1.0:
            reason = (f"squeezing never makes the object liftable (the squeeze stops at s = "
                      f"{phi[0] - (1 - seg.t) * s_max / SQUEEZE_SAMPLES:.4g} m: {seg.violation})")
            break
        state = seg.state
        last = estimate_goal(space, state, phi)
        if last.feasible:
            return last, {"s": float(phi[0]), "contacts": [list(c) for c in last.contacts]}
    else:
        reason = f"squeezing by up to {s_max:.4g} m never makes the object liftable ({last.reason})"
    return (replace(last, reason=reason) if last is not None else None), {"s": None, "reason": reason}


def shortcut(space: SolidSpace, states: np.ndarray, payloads: list) -> list[int]:
    """Fewer turns with exact contact states (module docstring): indices into ``states``."""
    k = len(states)
    keep, i, state = [0], 0, payloads[0]
    while i < k - 1:
        for j in range(k - 1, i, -1):
            seg = space.motion(state, states[j])
            if seg.t >= 1.0 and (j < k - 1 or len(seg.state.table_nodes) == 0):
                break
        else:
            return list(range(k))
        keep.append(j)
        i, state = j, seg.state
    return keep


def replay_path(space: SolidSpace, path: np.ndarray, per_segment: int) -> tuple[list, str | None]:
    """Simulate ``path`` from the start; report every vertex and ``per_segment`` states per segment."""
    out = [ReportedState(np.zeros(2), space.start, True)]
    state = space.start
    for a, b in zip(path[:-1], path[1:]):
        seg = space.motion(state, b)
        if seg.t < 1.0:
            return out, f"the replay leaves the C-space at Phi = {(a + seg.t * (b - a)).tolist()}: {seg.violation}"
        for k in range(1, per_segment):
            lam = k / per_segment
            out.append(ReportedState(a + lam * (b - a), seg.state_at(lam), False))
        out.append(ReportedState(np.array(b, float), seg.state, True))
        state = seg.state
    return out, None


def plan_solid(scenario, seed=None, progress: Callable[[str], None] | None = None,
               space: SolidSpace | None = None) -> SolidPlan:
    """Plan, post-process and replay a two-finger lift of a solid object (Section IV).

    Parameters
    ----------
    scenario : Scenario
        A scenario with ``object.kind = "solid"``.
    seed : int, numpy.random.SeedSequence or None
        Seed of every random choice; None takes ``scenario.seed``.
    progress : callable(str), optional
        Receives status lines.
    space : SolidSpace, optional
        The prebuilt space of this scenario's placement (sweeps plan many trials on one).

    Returns
    -------
    SolidPlan
    """
    say = progress or (lambda msg: None)
    seed = scenario.seed if seed is None else seed
    rng = make_rng(seed)
    if space is None:
        try:
            space = SolidSpace.of(scenario)
        except ContactError as exc:
            return SolidPlan(scenario, seed, None, False, str(exc))
    plan = SolidPlan(scenario, seed, space, False, None)
    say("solid: squeezing for the contact region")
    est, plan.squeeze = squeeze_estimate(space)
    if est is None or not est.feasible:
        plan.goal, plan.reason = est, plan.squeeze["reason"]
        plan.states = [ReportedState(np.zeros(2), space.start, True)]
        return plan
    opts = scenario.spec.planner
    extender = SolidExtender(space)
    best = None
    for r in range(MAX_ROUNDS):
        goal = est.phi
        say(f"solid: round {r + 1}, goal (s, l) = ({goal[0]:.4g}, {goal[1]:.4g}) m")
        scale = float(np.linalg.norm(goal))
        ropts = RRTOptions(max_iterations=min(opts.max_iterations, SOLID_ITERATIONS), goal_bias=opts.goal_bias,
                           step=opts.step * scale, min_progress=1e-6 * scale)
        res = rrt(np.zeros(2), goal, BoxSampler(goal, opts.sample_scale), extender, rng, ropts,
                  start_payload=space.start)
        record = {"goal": goal.tolist(), "estimated_contacts": [list(c) for c in est.contacts],
                  "path_found": bool(res.success), "iterations": int(res.iterations)}
        plan.rounds.append(record)
        if not res.success:
            break
        reached = res.payloads[-1]
        lifted = len(reached.table_nodes) == 0
        record.update(reached_contacts=[list(c) for c in space.contacts(reached)], lifted=bool(lifted))
        if lifted:
            best = (est, res)
        if lifted and space.contacts(reached) == est.contacts:
            record["agree"] = True
            break
        record["agree"] = False
        nxt = estimate_goal(space, reached, goal)
        if not nxt.feasible:
            record["next_estimate"] = nxt.reason
            break
        est = nxt
    plan.stats = {"simulations": extender.simulations, "events": extender.events, "rounds": len(plan.rounds)}
    if best is None:
        last = plan.rounds[-1]
        plan.goal = est
        plan.reason = ("no path to the goal within the planner budget" if not last["path_found"]
                       else "the planned goal does not lift the object off the table")
        plan.states = [ReportedState(np.zeros(2), space.start, True)]
        plan.straight = _straight(space, est.phi)
        return plan
    est, res = best
    plan.goal = est
    rrt_path = res.path.copy()
    rrt_path[0], rrt_path[-1] = 0.0, est.phi
    plan.rrt_path = rrt_path
    say("solid: post-processing and replay")
    plan.path = rrt_path[shortcut(space, rrt_path, res.payloads)]
    plan.straight = _straight(space, est.phi)
    plan.states, why = replay_path(space, plan.path, scenario.spec.replay.states_per_segment)
    lifted = len(plan.states[-1].state.table_nodes) == 0
    plan.feasible = why is None and lifted
    plan.reason = why if why else (None if lifted else "the replayed goal does not lift the object")
    return plan


def _straight(space: SolidSpace, goal: np.ndarray) -> dict:
    """The straight motion from rest to the goal: valid all the way and lifting?"""
    seg = space.motion(space.start, goal)
    ok = seg.t >= 1.0 and len(seg.state.table_nodes) == 0
    first = None if seg.t >= 1.0 else (seg.t * goal).tolist()
    return {"feasible": bool(ok), "first_violation": first,
            "reason": None if ok else (seg.violation or "the straight motion ends without lifting the object")}
