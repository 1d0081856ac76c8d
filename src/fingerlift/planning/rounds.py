"""The planning rounds of objects whose goal is estimated from a contact region (Section IV-C),
for any kind: solids in 2-D and in 3-D hand their own steps in.

Squeeze until the goal estimate from the contact region reached is feasible (the kind does
that, before the rounds); then, round after round: plan to the estimated goal Phi*, first by
the squeeze-then-lift path (the kind's, no random draw) and, where it leaves the C-space, by the
RRT of :mod:`fingerlift.planning.rrt`; estimate the goal again from the contact region the path
reaches; stop when the two agree, that is when the goal estimated from the region reached moves
by at most :data:`GOAL_AGREEMENT` of |Phi*| and the reached state has lifted the object, or when
a path or an estimate fails, or after ``[planner] max_rounds`` rounds. The planned goal is the
agreeing round's, otherwise the last round's that lifted.

The test is on the goal, not on the sets of contact nodes: a patch spans more nodes on a finer
mesh and its edge nodes, barely pressed, come and go, so equal node sets would be a
mesh-dependent test.

Each round's record (one dict, plan.json's ``rounds``) holds ``goal``, ``estimated_contacts``,
``path_found``, ``iterations``, ``found_by`` ("squeeze-lift" or "rrt"), and when a path was
found ``reached_contacts``, ``lifted``, ``agree`` and, where the next estimate is feasible,
``next_goal`` and ``goal_change`` (else ``next_estimate``, its reason).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .rrt import RRTOptions, RRTResult, rrt

#: Two rounds agree when the goal estimated from the region reached moves by at most this
#: fraction of |Phi*| (module docstring).
GOAL_AGREEMENT = 5e-3


@dataclass
class RoundSteps:
    """What a kind hands :func:`plan_rounds`: its own steps, as callables on its own values.

    Attributes
    ----------
    squeeze_then_lift : callable(goal, previous) -> RRTResult or None
        The path 0 -> (s*, 0, ...) -> Phi* simulated from the start, or None where it leaves the
        C-space; ``previous`` is the previous round's result (None in the first round).
    box_sampler, vulnerability_sampler : callable(goal) -> Sampler
        The round's sampler, uniform in the box or by eq. (24) (``[planner] solid_sampler``);
        the vulnerability sampler's ``add`` becomes the extender's ``observer``.
    extender : Extender
        The motion validator of the RRT (it has an ``observer`` attribute).
    start : callable() -> payload
        The start's payload for the RRT's tree (the resting contact state).
    reached : callable(RRTResult) -> state
        The contact state the path reaches.
    lifted : callable(state) -> bool
        Whether a contact state has lifted the object off the table.
    contacts : callable(state) -> list
        Its contact region (plan.json's contact lists).
    estimate : callable(state, goal) -> estimate
        The goal estimated from the contact region of a state (an object with ``feasible``,
        ``phi``, ``contacts`` and ``reason``).
    """

    squeeze_then_lift: Callable[[np.ndarray, RRTResult | None], RRTResult | None]
    box_sampler: Callable[[np.ndarray], Any]
    vulnerability_sampler: Callable[[np.ndarray], Any]
    extender: Any
    start: Callable[[], Any]
    reached: Callable[[RRTResult], Any]
    lifted: Callable[[Any], bool]
    contacts: Callable[[Any], list]
    estimate: Callable[[Any, np.ndarray], Any]


@dataclass
class RoundsOutcome:
    """What the rounds found.

    Attributes
    ----------
    rounds : list of dict
        One record per round (module docstring).
    best : (estimate, RRTResult) or None
        The planned goal's estimate and path: the agreeing round's, else the last that lifted;
        None when no round lifted.
    last : estimate
        The last round's goal estimate.
    rejections : int
        Samples the rounds' samplers rejected (0 for the box sampler).
    """

    rounds: list
    best: tuple | None
    last: Any
    rejections: int

    @property
    def reason(self) -> str | None:
        """Why no round planned a lift (None when one did)."""
        if self.best is not None:
            return None
        last = self.rounds[-1]
        if not last["path_found"]:
            return "no path to the goal within the planner budget"
        why = last.get("next_estimate")  # the next estimate's refusal, where it was refused
        return "the planned goal does not lift the object off the table" + (f": {why}" if why else "")

    def planner_path(self) -> np.ndarray:
        """The planned path's states, its ends exactly the start (0) and the planned goal."""
        est, res = self.best
        path = res.path.copy()
        path[0], path[-1] = 0.0, est.phi
        return path


def plan_rounds(est, steps: RoundSteps, opts, rng: np.random.Generator, label: str,
                coordinates: Sequence[str], say: Callable[[str], None] = lambda msg: None) -> RoundsOutcome:
    """The planning rounds (module docstring) from a feasible first estimate ``est``.

    Parameters
    ----------
    est : estimate
        The feasible goal estimate of the first squeeze.
    steps : RoundSteps
        The kind's steps.
    opts : PlannerSpec
        The scenario's ``[planner]`` keys (max_rounds, max_iterations, solid_iterations,
        solid_sampler and the RRT's).
    rng : numpy.random.Generator
        Every random draw of the rounds (only the RRT draws).
    label : str
        The kind's name in progress lines.
    coordinates : sequence of str
        Names of Phi's coordinates, for progress lines (e.g. ``("s", "l")``).
    say : callable(str)
        Receives progress lines.

    Returns
    -------
    RoundsOutcome
    """
    ext = steps.extender
    rounds, best, rejections, previous = [], None, 0, None
    for r in range(opts.max_rounds):
        goal = est.phi
        say(f"{label}: round {r + 1}, goal ({', '.join(coordinates)}) = ({', '.join(f'{v:.4g}' for v in goal)}) m")
        scale = float(np.linalg.norm(goal))
        ropts = RRTOptions.from_spec(opts, scale, max_iterations=min(opts.max_iterations, opts.solid_iterations))
        if opts.solid_sampler == "vulnerability":
            sampler = steps.vulnerability_sampler(goal)
            ext.observer = sampler.add
        else:
            sampler, ext.observer = steps.box_sampler(goal), None
        res, found_by = steps.squeeze_then_lift(goal, previous), "squeeze-lift"
        if res is None:
            say(f"{label}: the squeeze-then-lift path leaves the C-space; planning with the RRT")
            res = rrt(np.zeros(len(goal)), goal, sampler, ext, rng, ropts, start_payload=steps.start())
            found_by = "rrt"
        record = {"goal": goal.tolist(), "estimated_contacts": [list(c) for c in est.contacts],
                  "path_found": bool(res.success), "iterations": int(res.iterations), "found_by": found_by}
        rounds.append(record)
        rejections += getattr(sampler, "rejections", 0)
        if not res.success:
            break
        reached = steps.reached(res)
        up = bool(steps.lifted(reached))
        record.update(reached_contacts=[list(c) for c in steps.contacts(reached)], lifted=up)
        if up:
            best = (est, res)
        nxt = steps.estimate(reached, goal)
        if nxt.feasible:
            moved = float(np.linalg.norm(nxt.phi - goal) / np.linalg.norm(goal))
            record.update(next_goal=nxt.phi.tolist(), goal_change=moved)
            if up and moved <= GOAL_AGREEMENT:
                record["agree"] = True
                break
        record["agree"] = False
        if not nxt.feasible:
            record["next_estimate"] = nxt.reason
            break
        est, previous = nxt, res
    return RoundsOutcome(rounds, best, est, rejections)
