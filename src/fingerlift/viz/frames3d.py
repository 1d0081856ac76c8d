"""What the figures of a 3-D plan draw, as plain values: :class:`Frames3D` and :class:`Frame3D`.

:func:`frames_of` reads a :class:`~fingerlift.solid3d.plan.Plan3D` once (its space, path and
replayed states) into arrays; the figures (:mod:`fingerlift.viz.plan3d`) take a Frames3D and
compute no mechanics. Tests build small ones by hand. Lengths in m, forces in N, work in J.

Per finger it keeps the aggregate force F (the sum of its contact points' forces), the
patch normal N = sum f_n n / |sum f_n n| (n the fingertip's outward normal at each point) and
the split F_n = F . N, F_t = |F - F_n N| of :func:`fingerlift.solid3d.contact.aggregate`
(eq. 14: the force is inside the cone narrowed by kappa when |F_t| <= kappa mu F_n).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TABLE = -1  # the finger index of a table contact point (fingerlift.solid3d.contact.TABLE)


@dataclass
class Frame3D:
    """One state of the object to draw (one frame of the animation).

    Attributes
    ----------
    phi : (3,) ndarray
        Planner coordinates (s, l, r) (m).
    u : (n, 3) ndarray
        Displacement of every node (m).
    centres : (2, 3) ndarray
        Fingertip centres (m).
    finger : (k,) ints
        Each contact point's fingertip (0, 1) or -1 for the table.
    nodes, weights : (k, 3) ints, floats
        The nodes sharing each contact point and their weights (unused slots: node -1, weight 0).
    force : (k, 3) ndarray
        Force on the object at each contact point (N).
    slip : (k,) bools
        The finger contact point slips (its force on the edge of its cone mu).
    work : float
        Work of the fingers from the start to this state (J).
    vertex : bool
        A vertex of the post-processed path.
    label : str
        What the state is ("at rest", "at the goal", ...).
    """

    phi: np.ndarray
    u: np.ndarray
    centres: np.ndarray
    finger: np.ndarray
    nodes: np.ndarray
    weights: np.ndarray
    force: np.ndarray
    slip: np.ndarray
    work: float = 0.0
    vertex: bool = False
    label: str = ""

    def points(self, X: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """Positions (k, 3) of the contact points on the object displaced by ``u`` (default: its own, m)."""
        P = X + (self.u if u is None else u)
        idx = np.where(self.nodes >= 0, self.nodes, 0)
        return np.einsum("ka,kai->ki", self.weights, P[idx])

    def finger_force(self, j: int) -> np.ndarray:
        """Aggregate force (3,) of fingertip j on the object (N)."""
        return self.force[self.finger == j].sum(axis=0)

    @property
    def table_force(self) -> float:
        """The table's upward force on the object (N)."""
        return float(self.force[self.finger == TABLE, 1].sum())


@dataclass
class Frames3D:
    """A 3-D plan as the figures draw it: the object, the fingertips and every state to draw.

    Attributes
    ----------
    name : str
        The scenario's name (titles).
    nodes : (n, 3) ndarray
        Reference node positions (m), the table at y = 0.
    surface : (t, 3) ints
        Outward-oriented boundary triangles.
    radius : float
        Fingertip radius (m).
    axes : tuple
        Each fingertip's axis: None for a sphere, a unit 3-vector for a cylinder.
    mu, kappa : float
        Friction coefficient and cone narrowing (the planner's cone has half-angle atan(kappa mu)).
    weight : float
        The object's weight (N).
    c0 : (2, 3) ndarray
        Fingertip centres at the start (m).
    states : list of Frame3D
        The start, then the replayed states (plan.json's ``states``); the last is the goal when
        the plan is feasible.
    rrt_path, path : (k, 3) ndarrays
        The planner's and the post-processed path in (s, l, r) (m).
    basis : (6, 3) ndarray
        psi = basis @ phi: the fingertip displacements of planner coordinates.
    feasible : bool
    """

    name: str
    nodes: np.ndarray
    surface: np.ndarray
    radius: float
    axes: tuple
    mu: float
    kappa: float
    weight: float
    c0: np.ndarray
    states: list
    rrt_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    basis: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    feasible: bool = False

    @property
    def size(self) -> float:
        """Largest extent of the object (m)."""
        return float(np.ptp(self.nodes, axis=0).max())

    @property
    def half_angle(self) -> float:
        """Half-angle atan(kappa mu) of the narrowed cone (rad)."""
        return float(np.arctan(self.kappa * self.mu))

    def centres_along(self, phi: np.ndarray) -> np.ndarray:
        """Fingertip centres (k, 2, 3) at the planner coordinates ``phi`` (k, 3) (m)."""
        phi = np.atleast_2d(np.asarray(phi, float))
        return self.c0[None] + (phi @ self.basis.T).reshape(-1, 2, 3)

    def normals(self, st: Frame3D) -> np.ndarray:
        """Each contact point's normal (k, 3): the fingertip's outward normal for finger points
        (pointing into the object), +y for table points."""
        x = st.points(self.nodes)
        n = np.tile([0.0, 1.0, 0.0], (len(x), 1))
        for j in range(2):
            k = np.flatnonzero(st.finger == j)
            if not len(k):
                continue
            q = x[k] - st.centres[j]
            if self.axes[j] is not None:
                a = np.asarray(self.axes[j], float)
                q = q - (q @ a)[:, None] * a
            n[k] = q / np.linalg.norm(q, axis=1, keepdims=True)
        return n

    def patch(self, st: Frame3D, j: int):
        """Finger j's patch: (centre (3,), N (3,), F (3,), F_n, F_t) (m, unit, N, N, N), the centre
        weighted by the points' normal forces; None when finger j touches nothing."""
        k = np.flatnonzero(st.finger == j)
        if not len(k):
            return None
        x, n, f = st.points(self.nodes)[k], self.normals(st)[k], st.force[k]
        fn = np.einsum("ki,ki->k", f, n)
        N = (fn[:, None] * n).sum(axis=0)
        N = N / np.linalg.norm(N)
        F = f.sum(axis=0)
        Fn = float(F @ N)
        centre = (fn[:, None] * x).sum(axis=0) / fn.sum() if fn.sum() > 0 else x.mean(axis=0)
        return centre, N, F, Fn, float(np.linalg.norm(F - Fn * N))

    def margin(self, st: Frame3D, j: int, slope: float | None = None) -> float:
        """Finger j's angular margin (rad) to the cone of half-angle atan(slope) (default kappa mu):
        atan(slope) minus the angle between F and N; nan when finger j touches nothing."""
        p = self.patch(st, j)
        if p is None:
            return float("nan")
        slope = self.kappa * self.mu if slope is None else slope
        return float(np.arctan(slope) - np.arctan2(p[4], p[3]))


def frames_of(plan) -> Frames3D:
    """The :class:`Frames3D` of a :class:`~fingerlift.solid3d.plan.Plan3D` (whose ``space`` is set):
    the start and every replayed state (the start once, when the replay begins with it)."""
    from ..solid3d.contact import SLIP

    space = plan.space
    model = space.model

    def view(st, phi, work=0.0, vertex=False, label=""):
        return Frame3D(np.asarray(phi, float).copy(), st.u, st.centres, st.finger, st.nodes, st.weights, st.force,
                      (st.mode == SLIP) & (st.finger >= 0), float(work), bool(vertex), label)

    states = [view(space.start, np.zeros(3), 0.0, True, "at rest, fingertips touching")]
    reps = list(plan.states)
    if reps and reps[0].node.state is space.start:
        reps = reps[1:]
    for k, r in enumerate(reps):
        last = k == len(reps) - 1
        label = "at the goal" if last and plan.feasible else ("on the path, a vertex" if r.vertex else "on the path")
        states.append(view(r.node.state, r.phi, r.node.work, r.vertex, label))
    return Frames3D(
        name=str(getattr(plan.scenario, "name", "")), nodes=np.asarray(model.comp.nodes, float),
        surface=np.asarray(model.comp.surface), radius=float(model.tips[0].radius),
        axes=tuple(t.axis for t in model.tips), mu=float(model.mu), kappa=float(space.kappa),
        weight=float(model.weight), c0=np.asarray(space.c0, float), states=states,
        rrt_path=np.asarray(plan.rrt_path, float), path=np.asarray(plan.path, float),
        basis=np.asarray(space.basis, float), feasible=bool(plan.feasible))
