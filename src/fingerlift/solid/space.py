"""The configuration space of a solid held by two rounded fingertips (Section IV-A) and the
RRT's plug-ins for it: the motion validator and the sampler.

* C-space (IV-A). A state is Phi = (s, l) (m): the fingertip centres move by
  Psi = s b_s + l b_l from their start (first finger x, y, then second finger x, y), with
  b_s = (q2 - q1, q1 - q2) / (sqrt 2 |q2 - q1|) (positive s squeezes) and
  b_l = (0, 1, 0, 1) / sqrt 2, the paper's squeeze and lift vectors normalized to unit length.
  Friction makes states path-dependent, so validity belongs to motions: a motion is valid
  while the event-driven contact simulation along it (:mod:`fingerlift.solid.events`), started
  from the state it leaves, keeps every finger's aggregate force inside the friction cone
  narrowed by kappa (eqs. 29, 30) and both fingertips above the table. Every node's force
  stays inside its own Coulomb cone by construction of the contact model.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..planning import samplers
from .contact import BoundaryModel, ContactState, aggregate_forces
from .events import simulate, touching_state

#: Fraction of a failing motion kept as a new tree state (a margin from the C-space boundary).
BACKOFF = 0.9
#: Seconds between the extender's progress lines.
PROGRESS_SECONDS = 10.0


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
    finger_nodes : (2,) ints
    friction, kappa
        The model's friction (:class:`~fingerlift.scenario.Friction`) and its safety factor
        (properties: the one value is ``model.friction``).
    """

    obj: object
    model: BoundaryModel
    rest: object
    start: ContactState
    basis: np.ndarray
    finger_nodes: tuple

    @staticmethod
    def object_parts(scenario) -> tuple:
        """What every placement on the scenario's object shares: the mesh, its boundary
        condensation (for the scenario's friction and fingertip radius) and the resting state."""
        from ..fem.rest import solid_rest

        g = scenario.grasp
        obj = scenario.build_object()
        return obj, BoundaryModel.of(obj, g.friction, g.finger_radius), solid_rest(obj)

    @classmethod
    def of(cls, scenario, parts: tuple | None = None) -> "SolidSpace":
        """Build the space of the scenario's placement, reusing :meth:`object_parts` if given."""
        obj, model, rest = parts if parts is not None else cls.object_parts(scenario)
        start = touching_state(model, rest, scenario.finger_nodes)
        q1, q2 = start.centres
        d = q2 - q1
        b_s = np.concatenate([d, -d]) / (np.sqrt(2.0) * np.linalg.norm(d))
        b_l = np.array([0.0, 1.0, 0.0, 1.0]) / np.sqrt(2.0)
        return cls(obj, model, rest, start, np.column_stack([b_s, b_l]), tuple(int(i) for i in scenario.finger_nodes))

    @property
    def friction(self):
        """mu and kappa (:class:`~fingerlift.scenario.Friction`): the contact model's."""
        return self.model.friction

    @property
    def kappa(self) -> float:
        """Safety factor on the friction cone (``friction.kappa``)."""
        return self.model.friction.kappa

    def centres(self, phi) -> np.ndarray:
        """Fingertip centres (2, 2) at state ``phi`` (m)."""
        return self.start.centres + (self.basis @ np.asarray(phi, float)).reshape(2, 2)

    def motion(self, state: ContactState, phi_b):
        """Simulate the straight motion from ``state`` to ``phi_b`` (a :class:`~fingerlift.solid.events.Segment`)."""
        return simulate(self.model, state, self.centres(phi_b), kappa=self.kappa)

    def contacts(self, state: ContactState) -> tuple:
        """The contact region of each finger as sorted boundary positions: node i is i, a segment
        contact on (i, i + 1) is i + 0.5."""
        return tuple(tuple(sorted([int(i) for i in state.nodes_of(j)] +
                                  [int(state.seg_first[k]) + 0.5 for k in state.segments_of(j)]))
                     for j in range(2))


# -- the planner's plug-ins -------------------------------------------------------------------
class SolidExtender:
    """The RRT's motion validator: simulates the straight motion from the parent's contact state.

    A motion that leaves the C-space is cut back to ``BACKOFF`` of its valid part; the state
    there is the simulation's own (dense output of the same trajectory).
    """

    def __init__(self, space: SolidSpace, backoff: float = BACKOFF, observer=None, progress=None):
        self.space = space
        self.backoff = backoff
        self.simulations = 0
        self.events = 0
        self.observer = observer  # observer(phi, state) of every new tree state, e.g. VulnerabilitySampler.add
        self.progress = progress  # progress(str): a line at most every PROGRESS_SECONDS of simulating
        self._started = self._said = time.monotonic()

    def extend(self, payload: ContactState, a: np.ndarray, b: np.ndarray):
        seg = self.space.motion(payload, b)
        self.simulations += 1
        self.events += seg.events
        now = time.monotonic()
        if self.progress is not None and now - self._said >= PROGRESS_SECONDS:
            self._said = now
            self.progress(f"solid: {self.simulations:,} motions simulated ({self.events:,} contact events), "
                          f"{now - self._started:.0f} s")
        lam = 1.0 if seg.t >= 1.0 else self.backoff * seg.t
        state = seg.state if seg.t >= 1.0 else seg.state_at(lam)
        if self.observer is not None and lam > 0:
            self.observer(np.asarray(a, float) + lam * (np.asarray(b, float) - np.asarray(a, float)), state)
        return lam, state


class BoxSampler(samplers.BoxSampler):
    """Uniform samples in the box of half-width ``scale`` |Phi*| around Phi*/2.

    The paper's vulnerability sampling (eq. 24) needs the forces at a sampled state, which
    for solids depend on the path to it; :class:`VulnerabilitySampler` uses the forces of the
    nearest simulated tree state instead (``[planner] solid_sampler = "vulnerability"``).
    """


def vulnerability(space: SolidSpace, state: ContactState) -> np.ndarray:
    """D = (theta_1, theta_2) / theta_mu of a contact state (Section III-D, eq. 24, with the
    aggregate forces F_a of IV-B): theta_j = atan2(|F_at|, F_an) is the angle of finger j's
    aggregate force from its normal, theta_mu = atan(mu). Zero for an unloaded finger; above 1
    outside the cone."""
    agg = aggregate_forces(space.model, state)
    theta = np.where(np.hypot(agg[:, 0], agg[:, 1]) > space.model.tol_f, np.arctan2(np.abs(agg[:, 0]), agg[:, 1]), 0.0)
    return theta / max(np.arctan(space.model.mu), 1e-300)


class VulnerabilitySampler(samplers.TreeVulnerabilitySampler, BoxSampler):
    """Eq. (24) for solids: samples in the box of :class:`BoxSampler`, rejection-sampled so that
    the vulnerability D of the tree state nearest each sample follows the truncated 2-variate
    normal g(D) of eq. (24) (mean ``mean``, std ``sigma``, on [0, 1]^2).

    A solid's forces depend on the path, so D is known only at simulated states: the tree's.
    The sampler is told of each new tree state (:meth:`add`, the extender's observer) with its
    simulated contact state, and accepts a uniform draw with probability
    g(D_nearest) / max g = exp(-|D - mean|^2 / (2 sigma^2)) (0 outside [0, 1]^2); after
    ``max_rejections`` refusals the last draw is taken.
    """

    def state_vulnerability(self, state: ContactState) -> np.ndarray:
        return vulnerability(self.space, state)
