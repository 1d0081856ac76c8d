"""Grasp planning for solid objects (Section IV-C): the planning loop, post-processing, replay.

* Planning (IV-C). Squeeze (Phi = (s, 0)) until the goal estimate from the contact region
  reached is feasible; plan to that goal Phi* = (s*, l*); estimate the goal again from the
  contact region actually reached; repeat until the two regions agree (at most ``[planner]
  max_rounds`` rounds). Each round first tries the squeeze-then-lift path 0 -> (s*, 0) -> Phi*
  (two simulated motions, no random draw); if it leaves the C-space, the RRT of
  :mod:`fingerlift.planning.rrt` plans, its edges simulated from their parent's contact state.
  The loop of rounds is :func:`fingerlift.planning.rounds.plan_rounds`, shared with 3-D objects;
  this module hands it the solid's steps.
* Agreement. The regions "stay the same" when the goal estimated from the region reached
  moves by at most GOAL_AGREEMENT (:mod:`fingerlift.planning.rounds`) of |Phi*| and the
  reached state has lifted the object. The test is on the goal, not on the sets of nodes: a patch spans more nodes on a finer mesh and
  its edge nodes, barely pressed, come and go, so equal node sets would be a mesh-dependent
  test (on fine meshes they never agree). The planned goal is the agreeing round's, otherwise
  the last round that lifted.
* Post-processing. :func:`~fingerlift.planning.postprocess.sequential_drop` and
  :func:`~fingerlift.planning.postprocess.minimum_turns` assume that an edge is valid whatever the path
  before it, which friction breaks. Here the shortcut pass is redone along the path with the
  exact contact states: from the last kept vertex (in the state the kept path reaches it),
  jump to the farthest later vertex whose straight motion simulates validly and still ends
  lifted. If some jump fails (the state differs from the planner's), the planner's path is
  kept unchanged.
* Replay. The final path is simulated once more from the start (identical computations, hence
  identical states) and reported at every vertex and ``states_per_segment`` points per segment.

The C-space and the planner's plug-ins are in :mod:`fingerlift.solid.space`, the goal estimate
in :mod:`fingerlift.solid.goal`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..planning.rounds import GOAL_AGREEMENT, RoundSteps, plan_rounds  # noqa: F401 (GOAL_AGREEMENT: kept here too)
from ..planning.rrt import RRTResult
from ..planning.seeding import make_rng, seed_json
from .contact import ContactError, ContactState, aggregate_forces
from .segments import segment_contacts_json
from .exact import nonlinear_report
from .goal import GoalEstimate, estimate_goal, squeeze_estimate, squeeze_range
from .space import BoxSampler, SolidExtender, SolidSpace, VulnerabilitySampler

#: Defaults of the ``[planner]`` keys max_rounds (goal-estimate / planning rounds, IV-C) and
#: solid_iterations (RRT iterations per round, at most planner.max_iterations; each edge a simulation).
MAX_ROUNDS = 4
SOLID_ITERATIONS = 400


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

    kind = "solid"

    @property
    def waypoints(self) -> np.ndarray:
        """The post-processed path (k, 2) in Phi (m), rest first; empty when infeasible."""
        return self.path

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
            "segment_contacts": segment_contacts_json(model, st),
            "finger_forces": [st.finger_force(j).tolist() for j in range(2)],
            "aggregate_forces": agg.tolist(),
            "work": float(st.work),
            "vertex": bool(rep.vertex),
        }

    def to_json(self) -> dict:
        """The plan in the interfaces spec's solid ``plan.json`` format, plus extra fields."""
        sp_ = self.space
        g = self.scenario.grasp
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
        out["nonlinear"] = nonlinear_report(self)  # the exact-mechanics check (fingerlift.solid.exact)
        return out


# -- the planning loop (IV-C) --------------------------------------------------------------------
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


def squeeze_then_lift(space: SolidSpace, goal: np.ndarray, extender: SolidExtender) -> RRTResult | None:
    """The path 0 -> (s*, 0) -> Phi* (squeeze to the goal's squeeze, then lift and squeeze
    together to the goal), simulated; None when a motion leaves the C-space (or s* <= 0).

    It draws no random number, and its two motions converge with the mesh like any simulated
    motion, so a round that it serves plans the same path on every mesh fine enough. The
    simulations are counted in ``extender``'s statistics.
    """
    goal = np.asarray(goal, float)
    if not goal[0] > 0:
        return None
    path, payloads, state = [np.zeros(2)], [space.start], space.start
    for target in (np.array([goal[0], 0.0]), goal):
        seg = space.motion(state, target)
        extender.simulations += 1
        extender.events += seg.events
        if seg.t < 1.0:
            return None
        path.append(target)
        payloads.append(seg.state)
        state = seg.state
    tree = np.array(path)
    return RRTResult(True, tree, payloads, 0, 2, tree, np.array([-1, 0, 1]))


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
        if scenario.kind == "solid":
            say(f"meshing (about {scenario.estimated_triangles():,} triangles) and the resting state")
        try:
            space = SolidSpace.of(scenario)
        except ContactError as exc:
            return SolidPlan(scenario, seed, None, False, str(exc))
    plan = SolidPlan(scenario, seed, space, False, None)
    say("solid: squeezing for the contact region")
    opts = scenario.spec.planner
    est, plan.squeeze = squeeze_estimate(space, opts.squeeze_limit, opts.squeeze_samples)
    if est is None or not est.feasible:
        plan.goal, plan.reason = est, plan.squeeze["reason"]
        plan.states = [ReportedState(np.zeros(2), space.start, True)]
        return plan
    extender = SolidExtender(space, progress=progress)
    steps = RoundSteps(
        squeeze_then_lift=lambda goal, previous: squeeze_then_lift(space, goal, extender),
        box_sampler=lambda goal: BoxSampler(goal, opts.sample_scale),
        vulnerability_sampler=lambda goal: VulnerabilitySampler(space, goal, opts.sample_scale, opts.mean, opts.sigma,
                                                                opts.max_rejections),
        extender=extender, start=lambda: space.start, reached=lambda res: res.payloads[-1],
        lifted=lambda st: len(st.table_nodes) == 0, contacts=space.contacts,
        estimate=lambda st, goal: estimate_goal(space, st, goal, squeeze_range(space, opts.squeeze_limit)))
    out = plan_rounds(est, steps, opts, rng, "solid", ("s", "l"), say)
    plan.rounds = out.rounds
    plan.stats = {"simulations": extender.simulations, "events": extender.events, "rounds": len(plan.rounds)}
    if opts.solid_sampler == "vulnerability":
        plan.stats["rejections"] = out.rejections
    if out.best is None:
        plan.goal, plan.reason = out.last, out.reason
        plan.states = [ReportedState(np.zeros(2), space.start, True)]
        plan.straight = _straight(space, out.last.phi)
        return plan
    est, res = out.best
    plan.goal = est
    rrt_path = plan.rrt_path = out.planner_path()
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
