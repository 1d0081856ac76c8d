"""Planning a two-finger lift of a 3-D object (Section IV of the paper, one dimension up).

* Space. The planner's state is Phi = (s, l, r) (m), squeeze, lift and tilt of the fingertip
  pair: the six finger displacements less the three directions that change no force on the
  frictionless table (:mod:`fingerlift.solid3d.space`). Edges are tracked from their parent's
  contact state; a state is valid while every finger's aggregate force stays inside the cone
  narrowed by kappa and both fingertips stay above the table.
* Rounds (IV-C). Squeeze (Phi = (s, 0, 0)) until the goal estimated from the contact region
  is feasible (:func:`fingerlift.solid3d.goal.squeeze_estimate`); plan to that goal; estimate
  the goal again from the contact region the path reaches; repeat until the goal estimated
  from the region reached moves by at most GOAL_AGREEMENT of |Phi*| and the reached state has
  lifted the object (at most ``[planner] max_rounds`` rounds), as for 2-D solids
  (:mod:`fingerlift.solid.plan`; the loop is :func:`fingerlift.planning.rounds.plan_rounds`,
  this module hands it the 3-D steps). Each round first tries the squeeze-then-lift path
  0 -> (s*, 0, 0) -> Phi* (two tracked motions, no random draw); if it leaves the C-space, the
  RRT of :mod:`fingerlift.planning.rrt` plans with the same seams as in 2-D: the sampler
  (uniform in the box, or eq. (24)'s vulnerability sampling with the 3-D cone angles,
  ``[planner] solid_sampler``), the extender (the motion validator, :class:`Extender3D`) and
  the simplifier below.
* Post-processing to the fewest turns (:func:`shortcut`). The shortcut pass is made along the
  path with the exact contact states: from the last kept vertex, in the state the kept path
  reaches it, jump to the farthest later vertex whose straight motion tracks validly (and, for
  the goal, ends lifted); if some jump fails, the planner's path is kept.
* Replay. The final path is tracked once more from the start (the same computations, hence the
  same states) and reported at every vertex and at up to ``[replay] states_per_segment``
  tracked states per segment (exact tracked states, not interpolations).
* Straight squeeze. The single straight motion 0 -> Phi* for comparison, as in the paper.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..planning.rounds import GOAL_AGREEMENT, RoundSteps, plan_rounds  # noqa: F401 (GOAL_AGREEMENT: kept here too)
from ..planning.rrt import RRTResult
from ..planning.seeding import make_rng, seed_json
from .contact import aggregate
from .goal import GoalEstimate3D, estimate_goal, squeeze_estimate, squeeze_range, table_force
from .model import ContactError
from .space import (COORDINATES, BoxSampler3D, Extender3D, Node3D, Space3D, VulnerabilitySampler3D, lifted,
                    removed_basis)
from .trust import trust_report

#: The first squeeze's equal motions (at most ``[planner] squeeze_samples``).
SQUEEZE_SAMPLES_3D = 10


@dataclass
class ReportedState3D:
    """One replayed state: Phi (m), the node (contact state and work), whether it is a vertex."""

    phi: np.ndarray
    node: Node3D
    vertex: bool


@dataclass
class Plan3D:
    """Everything :func:`plan_solid3d` found for a 3-D object (the :class:`~fingerlift.plan.Plan`
    protocol).

    Attributes
    ----------
    feasible : bool
    reason : str or None
    space : Space3D or None
    goal : GoalEstimate3D or None
    rrt_path, path : (k, 3) ndarrays
        The planner's states and the post-processed subsequence in Phi = (s, l, r) (m);
        :attr:`waypoints` gives them in the six finger displacements.
    straight : dict
        The straight motion 0 -> Phi*: ``feasible``, ``first_violation`` (Phi), ``reason``.
    states : list of ReportedState3D
    traces : list of lists of State3D
        Every tracked state of each replayed segment (for checks; not in plan.json).
    rounds : list of dict
    stats : dict
        Counts and CPU seconds (``cpu``: model, rest, squeeze, tracking, planning, replay, trust).
    trust : dict or None
        Every replayed state re-checked by the independent checker
        (:func:`fingerlift.solid3d.trust.trust_report`); None when nothing was replayed.
    """

    scenario: object
    seed: object
    space: Space3D | None
    feasible: bool
    reason: str | None
    goal: GoalEstimate3D | None = None
    rrt_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    straight: dict = field(default_factory=lambda: {"feasible": False, "first_violation": None, "reason": None})
    states: list = field(default_factory=list)
    traces: list = field(default_factory=list)
    rounds: list = field(default_factory=list)
    squeeze: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    trust: dict | None = None

    kind = "solid3d"

    @property
    def waypoints(self) -> np.ndarray:
        """The post-processed path (k, 6) in the finger displacements psi (m), rest first."""
        return self.space.psi(self.path) if self.space is not None and len(self.path) else np.zeros((0, 6))

    @property
    def work(self) -> float | None:
        """Work done by the fingers along the replayed path (J)."""
        return float(self.states[-1].node.work) if self.feasible else None

    def state_json(self, rep: ReportedState3D) -> dict:
        sp_, st = self.space, rep.node.state
        out = st.to_json(psi=sp_.psi(rep.phi))
        agg = [aggregate(sp_.model, st, j) for j in range(2)]
        out.update(
            phi=[float(v) for v in rep.phi],
            finger_forces=[st.finger_force(j).tolist() for j in range(2)],
            aggregate_forces=[[float(fn), float(ft)] for fn, ft in agg],
            cone_ratio=[float(v) for v in sp_.cone_ratio(st)],
            table_force=table_force(st),
            work=float(rep.node.work),
            vertex=bool(rep.vertex),
        )
        return out

    def to_json(self) -> dict:
        """The plan in the interfaces spec's 3-D ``plan.json`` format, plus extra fields."""
        sp_ = self.space
        g = self.scenario.spec.grasp
        lst = lambda a: np.asarray(a, float).tolist()  # noqa: E731
        psi = (lambda a: lst(sp_.psi(a)) if len(a) else []) if sp_ is not None else (lambda a: [])
        goal_ok = self.goal is not None and self.goal.phi is not None and sp_ is not None
        out = {
            "kind": "solid3d",
            "scenario": self.scenario.name,
            "mu": float(g.mu), "kappa": float(g.kappa), "finger_radius": float(g.finger_radius),
            "finger_shape": g.finger_shape,
            "seed": seed_json(self.seed),
            "finger_nodes": None if sp_ is None else list(sp_.finger_nodes),
            "feasible": bool(self.feasible), "reason": self.reason,
            "goal": lst(sp_.psi(self.goal.phi)) if goal_ok else None,
            "goal_phi": lst(self.goal.phi) if goal_ok else None,
            "goal_estimate": None if self.goal is None else self.goal.to_json(),
            "work": self.work,
            "rrt_path": psi(self.rrt_path), "path": psi(self.path),
            "rrt_path_phi": lst(self.rrt_path), "path_phi": lst(self.path),
            "coordinates": list(COORDINATES),
            "straight": self.straight,
            "rounds": self.rounds,
            "squeeze": self.squeeze,
            "stats": self.stats,
            "trust": self.trust,
        }
        out["finger_centres"] = None if sp_ is None else lst(sp_.c0)
        out["basis"] = None if sp_ is None else {c: lst(sp_.basis[:, k]) for k, c in enumerate(COORDINATES)}
        out["removed"] = None if sp_ is None else {c: lst(removed_basis(sp_.c0)[:, k])
                                                     for k, c in enumerate(("tx", "tz", "turn"))}
        out["weight"] = None if sp_ is None else float(sp_.model.weight)
        out["states"] = [] if sp_ is None else [self.state_json(r) for r in self.states]
        return out


# -- the pieces of the loop ------------------------------------------------------------------------
def shortcut(space: Space3D, states: np.ndarray, payloads: list, extender: Extender3D | None = None) -> list[int]:
    """Fewest turns with exact contact states (module docstring): indices into ``states``."""
    run = extender.run if extender is not None else space.motion
    k = len(states)
    keep, i, node = [0], 0, payloads[0]
    while i < k - 1:
        for j in range(k - 1, i, -1):
            if j == i + 1:  # the planner's own edge, from the state it was planned from
                m = run(node, states[i], states[j])
                if m.t < 1.0:
                    return list(range(k))
                break
            m = run(node, states[i], states[j])
            if m.t >= 1.0 and (j < k - 1 or lifted(m.node.state)):
                break
        keep.append(j)
        i, node = j, m.node
    return keep


def squeeze_then_lift(space: Space3D, goal: np.ndarray, extender: Extender3D, squeezes=()) -> RRTResult | None:
    """The path 0 -> (s, 0, 0) -> Phi*, tracked, for s = s* and then each of ``squeezes`` (the
    squeeze at which the contact region was estimated: the path then reaches the region the
    estimate assumed, and eases the squeeze while it lifts); the first valid one that ends
    lifted, else the first valid one, or None. No random draw."""
    goal = np.asarray(goal, float)
    valid = None
    for s in [goal[0]] + [float(v) for v in squeezes if v is not None and abs(v - goal[0]) > 1e-9 * abs(goal[0])]:
        if not s > 0:
            continue
        path, payloads, node = [np.zeros(3)], [Node3D(space.start)], Node3D(space.start)
        for target in (np.array([s, 0.0, 0.0]), goal):
            m = extender.run(node, path[-1], target)
            if m.t < 1.0:
                break
            path.append(target)
            node = m.node
            payloads.append(node)
        else:
            tree = np.array(path)
            res = RRTResult(True, tree, payloads, 0, 2, tree, np.array([-1, 0, 1]))
            if lifted(node.state):
                return res
            valid = valid or res
    return valid


def replay_path(space: Space3D, path: np.ndarray, per_segment: int) -> tuple[list, list, str | None]:
    """Track ``path`` from the start; report every vertex and up to ``per_segment`` tracked
    states per segment (those nearest the equal fractions k / per_segment)."""
    out, traces = [ReportedState3D(np.zeros(3), Node3D(space.start), True)], []
    node = Node3D(space.start)
    for a, b in zip(path[:-1], path[1:]):
        m = space.motion(node, a, b)
        traces.append(m.states)
        if m.t < 1.0:
            return out, traces, f"the replay leaves the C-space at Phi = {(a + m.t * (b - a)).tolist()}: {m.violation}"
        picks = sorted({int(np.argmin(np.abs(m.lams - k / per_segment))) for k in range(1, per_segment)} - {0, len(m.lams) - 1})
        for i in picks:
            out.append(ReportedState3D(a + m.lams[i] * (b - a), Node3D(m.states[i], float(m.works[i])), False))
        node = m.node
        out.append(ReportedState3D(np.array(b, float), node, True))
    return out, traces, None


def straight_squeeze(space: Space3D, goal: np.ndarray, extender: Extender3D | None = None) -> dict:
    """The straight motion from rest to the goal: valid all the way and lifting?"""
    run = extender.run if extender is not None else space.motion
    m = run(Node3D(space.start), np.zeros(3), goal)
    ok = m.t >= 1.0 and lifted(m.node.state)
    return {"feasible": bool(ok), "first_violation": None if m.t >= 1.0 else (m.t * np.asarray(goal)).tolist(),
            "work": float(m.node.work) if ok else None,
            "reason": None if ok else (m.violation or "the straight motion ends without lifting the object")}


# -- the planning loop ------------------------------------------------------------------------------
def plan_solid3d(scenario, seed=None, progress: Callable[[str], None] | None = None,
                 space: Space3D | None = None, **_ignored) -> Plan3D:
    """Plan, post-process and replay a two-finger lift of a 3-D object.

    Parameters
    ----------
    scenario : Scenario3D
    seed : int, numpy.random.SeedSequence or None
        Seed of every random choice; None takes ``scenario.seed``.
    progress : callable(str), optional
    space : Space3D, optional
        The prebuilt space of this placement (anything else is ignored).

    Returns
    -------
    Plan3D
    """
    say = progress or (lambda msg: None)
    seed = scenario.seed if seed is None else seed
    rng = make_rng(seed)
    cpu = {}
    t0 = time.process_time()
    if not isinstance(space, Space3D):
        say("solid3d: meshing, factorizing K and the resting state")
        try:
            scenario.build_object()
            cpu["mesh"] = time.process_time() - t0
            space = Space3D.of(scenario)
        except ContactError as exc:
            return Plan3D(scenario, seed, None, False, str(exc))
    cpu["model"] = time.process_time() - t0 - cpu.get("mesh", 0.0)
    plan = Plan3D(scenario, seed, space, False, None)
    opts = scenario.spec.planner
    extender = Extender3D(space, progress=progress)
    say("solid3d: squeezing for the contact region")
    t1 = time.process_time()
    est, _, plan.squeeze = squeeze_estimate(space, opts.squeeze_limit, min(opts.squeeze_samples, SQUEEZE_SAMPLES_3D))
    cpu["squeeze"] = time.process_time() - t1
    if est is None or not est.feasible:
        plan.goal, plan.reason = est, plan.squeeze["reason"]
        plan.states = [ReportedState3D(np.zeros(3), Node3D(space.start), True)]
        plan.stats = {"cpu": cpu}
        return plan
    region = plan.squeeze.get("s")  # the squeeze whose contact region the first estimate assumes
    steps = RoundSteps(
        # after the first round, the previous path's deepest squeeze: the region the estimate assumes
        squeeze_then_lift=lambda goal, previous: squeeze_then_lift(
            space, goal, extender, [region if previous is None else max(float(np.max(previous.path[:, 0])), 0.0)]),
        box_sampler=lambda goal: BoxSampler3D(goal, opts.sample_scale),
        vulnerability_sampler=lambda goal: VulnerabilitySampler3D(space, goal, opts.sample_scale, opts.mean,
                                                                  opts.sigma, opts.max_rejections),
        extender=extender, start=lambda: Node3D(space.start), reached=lambda res: res.payloads[-1].state,
        lifted=lifted, contacts=space.contacts,
        estimate=lambda st, goal: estimate_goal(space, st, goal, squeeze_range(space, opts.squeeze_limit)))
    t2 = time.process_time()
    out = plan_rounds(est, steps, opts, rng, "solid3d", ("s", "l", "r"), say)
    plan.rounds = out.rounds
    cpu["planning"] = time.process_time() - t2
    plan.stats = {"motions": extender.motions, "states": extender.steps, "rounds": len(plan.rounds), "cpu": cpu}
    if opts.solid_sampler == "vulnerability":
        plan.stats["rejections"] = out.rejections
    if out.best is None:
        plan.goal, plan.reason = out.last, out.reason
        plan.states = [ReportedState3D(np.zeros(3), Node3D(space.start), True)]
        plan.straight = straight_squeeze(space, out.last.phi, extender)
        return plan
    est, res = out.best
    plan.goal = est
    rrt_path = plan.rrt_path = out.planner_path()
    say("solid3d: post-processing, the straight squeeze and the replay")
    t3 = time.process_time()
    plan.path = rrt_path[shortcut(space, rrt_path, res.payloads, extender)]
    plan.straight = straight_squeeze(space, est.phi, extender)
    cpu["planning"] += time.process_time() - t3
    t4 = time.process_time()
    plan.states, plan.traces, why = replay_path(space, plan.path, scenario.spec.replay.states_per_segment)
    cpu["replay"] = time.process_time() - t4
    t5 = time.process_time()
    plan.trust = trust_report(plan)
    cpu["trust"] = time.process_time() - t5
    cpu["tracking"] = extender.seconds
    up = lifted(plan.states[-1].node.state)
    plan.feasible = why is None and up
    plan.reason = why if why else (None if up else "the replayed goal does not lift the object")
    plan.stats.update(motions=extender.motions, states=extender.steps)
    return plan
