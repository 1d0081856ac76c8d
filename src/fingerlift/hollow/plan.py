"""End to end for one hollow scenario: model, goal, path, post-processing, straight squeeze, replay.

:func:`plan_hollow` is what :func:`fingerlift.plan` runs for a hollow object; the CLI's ``plan``
command is a thin layer over it and :meth:`HollowPlan.to_json`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..planning.seeding import make_rng, seed_json
from ..scenario import Scenario
from .cspace import HollowCSpace
from .exact import nonlinear_report
from .exact_plan import plan_exact
from .goal import Goal, least_work_goal, straight_squeeze_goal
from .motion import SegmentCheck, check_segment
from .planner import PathResult, finish_path, plan_path
from .replay import Replay, replay, replay_table


@dataclass
class HollowPlan:
    """Everything :func:`plan` found for a hollow object.

    Attributes
    ----------
    feasible : bool
        A valid path to a valid lift-off goal was found.
    reason : str or None
        Why not, otherwise.
    space : HollowCSpace
        The reduced model and its constraints.
    goal : Goal
        The least-work lift-off state.
    straight_goal : Goal
        The least-work lift-off state reachable by a straight squeeze.
    path : PathResult or None
        The planner's and the post-processed paths.
    straight : SegmentCheck or None
        The straight segment from rest to the goal.
    replay : Replay or None
        The quasi-static execution of ``path``.
    timings : dict
        Seconds spent in each stage.
    nonlinear : dict or None
        The trust report under exact mechanics (plan.json's ``nonlinear``), computed on first
        use by :meth:`nonlinear_report`.
    """

    scenario: Scenario
    seed: object  # int or SeedSequence (see seed_json)
    space: HollowCSpace
    goal: Goal
    straight_goal: Goal
    path: PathResult | None
    straight: SegmentCheck | None
    replay: Replay | None
    feasible: bool
    reason: str | None
    timings: dict = field(default_factory=dict)
    nonlinear: dict | None = None
    found_by: str | None = None  # when feasible: "rrt" or "certificate"; exact model: "straight", "retargeted", "tree"
    certificate: object = None  # the certifier's Verdict, when it ran
    table: object = None  # the TableSpace of [mechanics] table = "nodes" (None: the paper's supports)

    kind = "hollow"

    def nonlinear_report(self) -> dict:
        """The plan re-examined under geometrically exact mechanics
        (:func:`~fingerlift.hollow.exact.nonlinear_report`), computed once."""
        if self.nonlinear is None:
            path = self.path.path if self.feasible and self.path is not None and self.path.success else None
            contacts = None if self.table is None else self.table.rest.table_nodes
            self.nonlinear = nonlinear_report(self.scenario.build_object(), self.space, path,
                                              model=self.scenario.spec.mechanics.model,
                                              states_per_segment=self.scenario.spec.replay.states_per_segment,
                                              table_contacts=contacts)
        return self.nonlinear

    @property
    def waypoints(self) -> np.ndarray:
        """The post-processed path (k, 4) in Psi (m), rest first; empty when infeasible."""
        return self.path.path if self.path is not None and self.path.success else np.zeros((0, 4))

    @property
    def straight_first_violation(self):
        if self.straight is None or self.straight.valid:
            return None
        return self.straight.t_exit * self.goal.psi

    def _table_json(self) -> dict:
        """plan.json's ``table`` key ([mechanics] table = "nodes", docs/outputs.md)."""
        t = self.table
        out = {"model": "nodes", "rest_contacts": None, "rest_table_forces": None, "goal_contacts": None,
               "max_penetration": None, "min_table_force": None}
        if t is None:
            return out
        out["rest_contacts"] = t.rest.table_nodes.tolist()
        out["rest_table_forces"] = t.rest.table_forces.tolist()
        if self.goal.feasible:
            out["goal_contacts"] = list(self.goal.active)
        if self.replay is not None:
            out["max_penetration"] = self.replay.max_penetration
            out["min_table_force"] = self.replay.min_support_force * self.space.weight
        return out

    def to_json(self) -> dict:
        """The plan in the ``plan.json`` format of the interfaces spec (plus extra fields)."""
        sp_, g = self.space, self.goal
        lst = lambda a: None if a is None else np.asarray(a, float).tolist()  # noqa: E731
        out = {
            "kind": "hollow",
            "scenario": self.scenario.name,
            "supports": list(sp_.supports),
            "fingers": list(sp_.fingers),
            "mu": sp_.mu, "kappa": sp_.kappa, "seed": seed_json(self.seed),
            "weight": sp_.weight,
            "gravity_displacement": lst(sp_.rest_displacement),
            "rest_support_forces": lst(sp_.J),
            "feasible": self.feasible, "reason": self.reason, "found_by": self.found_by,
            "goal": lst(g.psi), "work": g.work,
            "goal_beta": g.beta,
            "goal_beta_intervals": [[float(a), float(b)] if np.isfinite(a) and np.isfinite(b) else
                                    [None if not np.isfinite(a) else float(a), None if not np.isfinite(b) else float(b)]
                                    for a, b in g.intervals],
            "goal_active_constraints": g.active,
            "rrt_path": lst(self.path.rrt_path) if self.path and self.path.success else [],
            "path": lst(self.path.path) if self.path and self.path.success else [],
            "sequential_path": lst(self.path.sequential_path) if self.path and self.path.success else [],
            "turns": max(len(self.path.path) - 2, 0) if self.path and self.path.success else None,
            "planner": None if self.path is None else {
                "backend": self.scenario.spec.planner.backend,
                "iterations": self.path.iterations, "segment_tests": self.path.segment_tests,
                "tree_size": self.path.tree_size},
            "straight": {
                # no goal: no straight squeeze can lift the object either
                "feasible": False if self.straight is None else bool(self.straight.valid),
                "first_violation": lst(self.straight_first_violation),
                "t_exit": None if self.straight is None or self.straight.valid else self.straight.t_exit,
                "best_goal": lst(self.straight_goal.psi), "best_work": self.straight_goal.work,
            },
        }
        if self.scenario.spec.mechanics.table == "nodes":
            out["table"] = self._table_json()
        out["nonlinear"] = self.nonlinear_report()
        if self.certificate is not None:
            out["certificate"] = self.certificate.summary()
        if self.replay is not None:
            out["replay"] = {
                "force_mismatch": self.replay.force_mismatch,
                "min_cone_margin_deg": float(np.degrees(self.replay.min_margin)),
                "min_support_force": self.replay.min_support_force,
                "max_penetration": self.replay.max_penetration,
            }
        return out


def plan_hollow(scenario: Scenario, seed=None, *, do_replay: bool = True, progress=None, space=None,
                goals: tuple[Goal, Goal] | None = None, certify: bool = True):
    """Plan finger movements that lift the scenario's hollow object.

    Parameters
    ----------
    scenario : Scenario
    seed : int, SeedSequence or Generator, optional
        Source of all randomness; the scenario's seed when omitted.
    do_replay : bool
        Replay the path with direct FEM solves.
    progress : callable, optional
        Called with short status strings.
    space : HollowCSpace, optional
        A prebuilt model of this scenario's placement (sweeps reuse one).
    goals : (Goal, Goal), optional
        Precomputed :func:`least_work_goal` and :func:`straight_squeeze_goal` of ``space``
        (they do not depend on the seed).
    certify : bool
        When the RRT fails (linear model), decide with :func:`fingerlift.hollow.certify.certify`: a
        witness is post-processed and replayed like the RRT's path (``found_by`` "certificate"), a
        proof makes the reason "no path exists ..." (else "budget exhausted ..."). Sweeps pass
        False and decide once per placement instead.

    Returns
    -------
    HollowPlan
    """
    say = progress or (lambda msg: None)
    seed_value = scenario.seed if seed is None else seed
    rng = make_rng(seed_value)
    timings = {}
    t0 = time.perf_counter()
    if space is None:
        say("building the reduced model")
        space = HollowCSpace.of(scenario)
    timings["model"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if scenario.spec.mechanics.table == "nodes":
        goals = (None, None)  # (the table model's goal, in _plan_table)
    goal, straight_goal = goals if goals is not None else (least_work_goal(space), straight_squeeze_goal(space))
    timings["goal"] = time.perf_counter() - t0
    if scenario.spec.mechanics.table == "nodes":
        return _plan_table(scenario, seed_value, space, rng, do_replay, say, timings, certify)
    if not goal.feasible and scenario.spec.mechanics.model == "nonlinear":
        return _plan_nonlinear(scenario, seed_value, space, goal, straight_goal, rng, do_replay, say, timings)
    if not goal.feasible:
        return HollowPlan(scenario, seed_value, space, goal, straight_goal, None, None, None, False, goal.reason, timings)
    straight = check_segment(space, np.zeros(4), goal.psi)
    if scenario.spec.mechanics.model == "nonlinear":
        return _plan_nonlinear(scenario, seed_value, space, goal, straight_goal, rng, do_replay, say, timings)
    t0 = time.perf_counter()
    say("planning")
    opts = scenario.spec.planner
    if opts.backend == "ompl":
        from .ompl_backend import plan_path_ompl

        path = plan_path_ompl(space, goal.psi, opts, rng)  # OMPL's process-global seed drawn from rng
    else:
        path = plan_path(space, goal.psi, opts, rng)
    timings["plan"] = time.perf_counter() - t0
    found_by, verdict = "rrt", None
    if not path.success and certify:
        say("certifying")
        t0 = time.perf_counter()
        path, verdict = _certify_after_rrt(scenario, space, goal, path)
        timings["certify"] = time.perf_counter() - t0
        found_by = "certificate"
    if not path.success:
        reason = f"budget exhausted: no path found within {opts.max_iterations} planner iterations"
        if verdict is not None and verdict.verdict in ("unreachable", "unreachable_within"):
            reason = verdict.reason
        elif verdict is not None:
            reason += f"; certifier: unknown ({verdict.reason})"
        return HollowPlan(scenario, seed_value, space, goal, straight_goal, path, straight, None, False, reason,
                          timings, certificate=verdict)
    rep = None
    if do_replay:
        t0 = time.perf_counter()
        say("replaying")
        r = scenario.spec.replay
        rep = replay(scenario.build_object(), space, path.path, r.states_per_segment, r.hang, r.hang_states,
                     progress=progress)
        timings["replay"] = time.perf_counter() - t0
    return HollowPlan(scenario, seed_value, space, goal, straight_goal, path, straight, rep, True, None, timings,
                      found_by=found_by, certificate=verdict)


def _certify_after_rrt(scenario: Scenario, space, goal: Goal, failed: PathResult):
    """Run the certifier after a failed RRT; a witness becomes a :class:`PathResult` (post-processed
    like the planner's path), anything else leaves ``failed`` as it is. Returns (path, verdict)."""
    from .certify import UNKNOWN, Verdict, certify, not_certifiable_reason

    why = not_certifiable_reason(scenario)
    if why is not None:
        return failed, Verdict(UNKNOWN, why)
    verdict = certify(space, goal, scenario=scenario.to_dict())
    if verdict.verdict != "reachable":
        return failed, verdict
    valid = lambda a, b: check_segment(space, a, b).valid  # noqa: E731
    states, path, seq = finish_path(verdict.path, goal.psi, None, valid, scenario.spec.planner.postprocess)
    return PathResult(True, states, path, seq, failed.iterations, failed.segment_tests,
                      failed.tree_size, failed.tree, failed.parents), verdict


def _plan_nonlinear(scenario, seed_value, space, goal, straight_goal, rng, do_replay, say, timings, table=None):
    """``[mechanics] model = "nonlinear"``: the goal and the path under exact mechanics
    (:func:`~fingerlift.hollow.exact_plan.plan_exact`); the linear plan's path is one candidate.

    With ``table`` (the :class:`~fingerlift.hollow.table.TableSpace` of ``[mechanics] table =
    "nodes"``) every node is a unilateral table contact in both: ``goal`` is the linear table
    model's, the candidate path is planned with its segment check, the exact model has every node
    on the table, and the replay is :func:`~fingerlift.hollow.replay.replay_table`."""
    linear_path = None
    if goal.feasible:
        say("planning (linear, a candidate path)")
        if table is None:
            lp = plan_path(space, goal.psi, scenario.spec.planner, rng)
        else:
            from .table import TableMotionValidator

            lp = plan_path(space, goal.psi, scenario.spec.planner, rng, validator=TableMotionValidator(table))
        linear_path = lp.path if lp.success else None
    t0 = time.perf_counter()
    say("planning under exact mechanics")
    spec = scenario.spec.planner
    contacts = None if table is None else table.rest.table_nodes
    r = plan_exact(scenario.build_object(), space, goal, linear_path, scenario.spec.replay.states_per_segment,
                   rng=rng, options=spec, max_iterations=min(spec.exact_iterations, spec.max_iterations),
                   table_contacts=contacts)
    timings["plan"] = time.perf_counter() - t0
    eg = r["goal"]
    touching = [] if table is None or eg.touching is None else [int(i) for i in eg.touching]
    exact = Goal(eg.feasible, eg.psi, None, eg.work, [], touching, eg.reason, goal.psi_c, goal.v2)
    st = r["straight"]
    straight = None if st is None else SegmentCheck(st.valid, st.t_exit, -1)
    if r["path"] is None:
        return HollowPlan(scenario, seed_value, space, exact, straight_goal, None, straight, None, False, r["reason"],
                          timings, table=table)
    path, tree = r["path"], r["tree"]
    if tree is not None and tree.success:
        result = PathResult(True, r["rrt_path"], path, path, tree.iterations, tree.edges, tree.tree_size,
                            np.zeros((0, 4)), np.zeros(0, dtype=int))
    else:
        result = PathResult(True, path, path, path, 0, len(path) - 1, 0, np.zeros((0, 4)), np.zeros(0, dtype=int))
    rep = None
    if do_replay:
        t0 = time.perf_counter()
        say("replaying")
        rr = scenario.spec.replay
        if table is None:
            rep = replay(scenario.build_object(), space, path, rr.states_per_segment, rr.hang, rr.hang_states)
        else:
            rep = replay_table(scenario.build_object(), space, table, path, rr.states_per_segment, rr.hang,
                               rr.hang_states)
        timings["replay"] = time.perf_counter() - t0
    return HollowPlan(scenario, seed_value, space, exact, straight_goal, result, straight, rep, True, None, timings,
                      found_by=r["found_by"], table=table)


def _plan_table(scenario, seed_value, space, rng, do_replay, say, timings, certify=True):
    """``[mechanics] table = "nodes"``: every node a unilateral table contact
    (:mod:`fingerlift.hollow.table`): its rest state, least-work goal, certified segments and
    replay. The sampler still weights by ``space`` (the paper's model of the placement). After a
    failed search the certifier runs under the ``nodes`` table model: it proves a placement
    unreachable only where every other node stays above the table on the start's cells, where
    both table models coincide. With ``[mechanics] model = "nonlinear"`` the linear table
    model's goal and path are the hint and a candidate of the exact plan with every node on the
    table (:func:`_plan_nonlinear`)."""
    from ..fem.rest import TableContactError
    from .table import TableMotionValidator, TableSpace

    none = Goal(False, None, None, None, [], [], "not computed with [mechanics] table = 'nodes'",
                np.full(4, np.nan), np.full(4, np.nan))
    g = scenario.grasp
    t0 = time.perf_counter()
    say("the rest state with every node on the table")
    try:
        table = TableSpace.build(scenario.build_object(), scenario.finger_nodes, g.friction)
    except TableContactError as exc:
        reason = f"no rest state on the table (every node a unilateral contact): {exc}"
        return HollowPlan(scenario, seed_value, space, none, none, None, None, None, False, reason, timings)
    goal = table.goal()
    timings["goal"] = time.perf_counter() - t0
    if scenario.spec.mechanics.model == "nonlinear":
        return _plan_nonlinear(scenario, seed_value, space, goal, none, rng, do_replay, say, timings, table=table)
    if not goal.feasible:
        return HollowPlan(scenario, seed_value, space, goal, none, None, None, None, False, goal.reason, timings,
                          table=table)
    straight = table.check_segment(np.zeros(4), goal.psi)
    t0 = time.perf_counter()
    say("planning (every node on the table)")
    opts = scenario.spec.planner
    path = plan_path(space, goal.psi, opts, rng, validator=TableMotionValidator(table))
    timings["plan"] = time.perf_counter() - t0
    if not path.success:
        reason = f"budget exhausted: no path found within {opts.max_iterations} planner iterations"
        verdict = None
        if certify:
            from .certify import certify as run_certifier

            say("certifying (the nodes table model)")
            t0 = time.perf_counter()
            verdict = run_certifier(space, least_work_goal(space), scenario=scenario.to_dict(), table="nodes")
            timings["certify"] = time.perf_counter() - t0
            if verdict.verdict in ("unreachable", "unreachable_within"):
                reason = verdict.reason
            elif verdict.verdict == "reachable":  # a path of the two-support model, not re-planned here
                reason += ("; certifier: reachable under the two-support model where the table models coincide "
                           "(its path is not re-planned with every node on the table)")
            else:
                reason += f"; certifier: unknown ({verdict.reason})"
        return HollowPlan(scenario, seed_value, space, goal, none, path, straight, None, False, reason, timings,
                          table=table, certificate=verdict)
    rep = None
    if do_replay:
        t0 = time.perf_counter()
        say("replaying")
        r = scenario.spec.replay
        rep = replay_table(scenario.build_object(), space, table, path.path, r.states_per_segment, r.hang,
                           r.hang_states)
        timings["replay"] = time.perf_counter() - t0
    return HollowPlan(scenario, seed_value, space, goal, none, path, straight, rep, True, None, timings,
                      found_by="rrt", table=table)
