"""The configuration space of a 3-D object held by two fingertips, and the RRT's plug-ins for it.

The six coordinates and the three that matter
---------------------------------------------
A state is psi = (finger 1 x, y, z, finger 2 x, y, z) (m), the displacement of the two
fingertip centres from the start c1, c2 (:mod:`fingerlift.solid3d.tracking`). Write
d = c2 - c1, d_h = (d_x, 0, d_z) its horizontal part and e_y the vertical. Split psi into the
common motion (p1 + p2) / 2 and the differential one p2 - p1 (three numbers each).

On the frictionless table three directions change no force (the paper's Section III
reduction, where one direction, the common horizontal translation t, is dropped; in 3-D there
are three of them):

* T_x = (e_x, e_x) / sqrt 2 and T_z = (e_z, e_z) / sqrt 2, the common horizontal translations:
  the object slides with the fingertips on the frictionless table, every force unchanged
  (exactly, for any amount);
* R_y = (-k, k) / sqrt 2 with k = e_y x d_h / |d_h|, the common turn about the vertical line
  through the midpoint (c1 + c2) / 2: each centre moves by e_y x (c_j - m), the
  two fingers move horizontally in opposite directions across the line between them. The
  object turns with the (spherical) fingertips on the table, which resists no turn about
  the vertical (to first order, the direction of an exact rigid turn).

They span the common horizontal motion (two numbers) and the horizontal part of the
differential motion across d_h (one number). What is left is orthogonal to all three:

* the common vertical motion, the **lift** b_l = (e_y, e_y) / sqrt 2;
* the differential motion along the line between the fingertips, the **squeeze**
  b_s = (d, -d) / (sqrt 2 |d|) (positive s brings the fingertips together);
* the differential motion in the vertical plane through the fingertips, across d: the
  **tilt** b_r = (-n, n) / sqrt 2 with n the unit vector of that plane normal to d
  (n = e_y when the fingertips are at one height): finger 2 rises and finger 1 sinks, a
  turn of the fingertip pair about the horizontal axis k through their midpoint. It is the
  paper's rotation r of Section IV-A, which the paper drops from the solid's C-space because
  the grasp should keep the object's orientation and the linear elastic model cannot carry
  large rotations.

These three are orthonormal and orthogonal to T_x, T_z, R_y (:func:`reduced_basis`,
:func:`removed_basis`). The planner's state is Phi = (s, l, r) (m): psi = B Phi with
B = [b_s, b_l, b_r]. Like the paper it puts the goal at r = 0 (:mod:`fingerlift.solid3d.goal`:
a held object's tilt is, in the linear model, nearly a rigid turn that costs no strain energy,
so the least-work goal is not determined along it); the RRT may tilt on the way there. The
three removed directions are never moved along: they are the symmetry of the problem, not
part of its C-space. (For cylindrical fingertips, whose axes do not turn, R_y is not a
symmetry; it is left out all the same, to keep the object's orientation.)

Validity
--------
Friction makes a state depend on the path, so validity belongs to motions: a motion is valid
while the tracked contact states along it (:func:`fingerlift.solid3d.tracking.track`, started
from the state it leaves) exist (the contacts hold the object, the geometry settles), keep
every finger's aggregate force inside the cone narrowed by kappa, |F_t| <= kappa mu F_n
(eq. 14; :func:`fingerlift.solid3d.contact.aggregate`), and keep both fingertips above the
table. Every contact point's force is inside its own circular cone by construction of the
contact model.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..planning import samplers
from ..scenario import Friction
from .contact import SLIP, TABLE, ContactModel, State3D, aggregate
from .model import ContactError, Fingertip
from .placements import node_normals
from .tracking import rest_state, touching_start, track

#: Fraction of a failing motion kept as a new tree state (a margin from the C-space boundary).
BACKOFF = 0.9
#: A motion is tracked in pieces no longer than this (fingertip radii of the largest finger
#: move), its validity checked after each: a motion that leaves the C-space early stops early.
PIECE_RADIUS = 0.25
#: Equal steps tried, in turn, on a piece where the adaptive tracking finds no contact state.
FIXED_STEPS = (2, 4, 8)
#: Seconds between the extender's progress lines.
PROGRESS_SECONDS = 10.0
#: Names of the planner's coordinates, in order.
COORDINATES = ("s", "l", "r")


# -- the reduction -------------------------------------------------------------------------
def _across(c0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """d / |d|, k (horizontal, across d_h) and n (vertical plane, normal to d) of the start."""
    c0 = np.asarray(c0, float)
    d = c0[1] - c0[0]
    dh = np.array([d[0], 0.0, d[2]])
    if np.linalg.norm(dh) <= 1e-9 * max(np.linalg.norm(d), 1e-300):
        raise ContactError("the fingertips are one above the other: no horizontal line between them to squeeze along")
    dh /= np.linalg.norm(dh)
    ey = np.array([0.0, 1.0, 0.0])
    k = np.cross(ey, dh)
    dhat = d / np.linalg.norm(d)
    n = np.cross(dhat, k)  # in span{d_h, e_y}, normal to d, upward
    return dhat, k, n / np.linalg.norm(n)


def reduced_basis(c0) -> np.ndarray:
    """B = [b_s, b_l, b_r] (6, 3): squeeze, lift and tilt of fingertips starting at ``c0``
    (2, 3) (module docstring); orthonormal columns."""
    dhat, _, n = _across(c0)
    ey = np.array([0.0, 1.0, 0.0])
    r2 = math.sqrt(2.0)
    return np.column_stack([np.concatenate([dhat, -dhat]) / r2, np.concatenate([ey, ey]) / r2,
                            np.concatenate([-n, n]) / r2])


def removed_basis(c0) -> np.ndarray:
    """[T_x, T_z, R_y] (6, 3): the force-free common translations and turn about the vertical
    (module docstring); orthonormal columns, orthogonal to :func:`reduced_basis`."""
    _, k, _ = _across(c0)
    ex, ez = np.eye(3)[0], np.eye(3)[2]
    r2 = math.sqrt(2.0)
    return np.column_stack([np.concatenate([ex, ex]) / r2, np.concatenate([ez, ez]) / r2,
                            np.concatenate([-k, k]) / r2])


# -- the space -----------------------------------------------------------------------------
@dataclass
class Node3D:
    """What an edge carries to its end: the contact state and the work done so far (J)."""

    state: State3D
    work: float = 0.0


@dataclass
class Motion3D:
    """A tracked straight motion Phi_a -> Phi_b.

    Attributes
    ----------
    t : float
        Fraction of the motion that is valid (1 when all of it is).
    states : list of State3D
        The tracked states, the start first (up to the first invalid one, excluded).
    lams : (k,) ndarray
        The fraction of the motion at each state.
    works : (k,) ndarray
        Work done by the fingers up to each state (J), from the work at the start.
    violation : str or None
        Why the motion stops, when t < 1.
    """

    t: float
    states: list
    lams: np.ndarray
    works: np.ndarray
    violation: str | None = None

    @property
    def node(self) -> Node3D:
        """The end (or the last valid state)."""
        return Node3D(self.states[-1], float(self.works[-1]))

    def node_at(self, lam: float) -> tuple[float, Node3D]:
        """The last tracked state at or before the fraction ``lam``: (its fraction, its node)."""
        i = int(np.searchsorted(self.lams, lam + 1e-12, side="right")) - 1
        i = max(i, 0)
        return float(self.lams[i]), Node3D(self.states[i], float(self.works[i]))


#: :func:`nearest_surface_nodes`: a node whose outward normal n makes (p - x) . n below
#: -FACING_COS |p - x| with the point p lies on a face turned away from p.
FACING_COS = 0.25


def nearest_surface_nodes(obj, points) -> list[int]:
    """The surface corner node nearest each point (k, 3, m) on the face the point lies on.

    A thin wall has two faces a few millimetres apart, and the nearest node to a point on the
    outer face may lie on the inner one (a cup's wall 2 mm thick, its nodes 6 mm apart): a
    fingertip put there would sit inside the wall. So a node x whose outward normal n (the
    area-weighted mean of its surface triangles' normals,
    :func:`~fingerlift.solid3d.placements.node_normals`) faces away from the point,
    (p - x) . n < -FACING_COS |p - x|, is passed over; where every node does, the nearest one is
    taken.
    """
    sn, N, _ = node_normals(obj.nodes, obj.surface)
    X = np.asarray(obj.nodes, float)[sn]
    out = []
    for p in points:
        d = np.asarray(p, float) - X
        dist = np.linalg.norm(d, axis=1)
        away = np.sum(d * N, axis=1) < -FACING_COS * dist
        ok = np.flatnonzero(~away)
        pick = ok[np.argmin(dist[ok])] if len(ok) else int(np.argmin(dist))
        out.append(int(sn[pick]))
    return out


def fingertips(scenario) -> list[Fingertip]:
    """The scenario's two fingertips: spheres, or cylinders along ``[grasp] finger_axis``."""
    g = scenario.spec.grasp
    axis = None if g.finger_shape == "sphere" else tuple(np.eye(3)["xyz".index(g.finger_axis)])
    return [Fingertip(g.finger_radius, axis), Fingertip(g.finger_radius, axis)]


@dataclass(eq=False)
class Space3D:
    """The 3-D object, its contact model, the start and the (s, l, r) coordinates.

    Build it with :meth:`Space3D.of` (a scenario) or :meth:`Space3D.build` (an object).

    Attributes
    ----------
    obj : Solid3DLike
    model : ContactModel
    rest : State3D
        The object on the table, fingertips absent.
    start : State3D
        Fingertips touching the resting object, no force (Phi = 0).
    basis : (6, 3) ndarray
        B = [b_s, b_l, b_r]: psi = B Phi (:func:`reduced_basis`).
    finger_nodes : (2,) ints
        The surface nodes the fingertips touch at the start.
    friction, kappa
        The model's friction (:class:`~fingerlift.scenario.Friction`) and its safety factor
        (properties: the one value is ``model.friction``).
    """

    obj: object
    model: ContactModel
    rest: State3D
    start: State3D
    basis: np.ndarray
    finger_nodes: tuple
    piece: float = field(default=0.0)

    @classmethod
    def build(cls, obj, tips, friction: Friction, finger_nodes, model: ContactModel | None = None,
              rest: State3D | None = None) -> "Space3D":
        """The space of fingertips ``tips`` touching ``obj`` at the surface nodes ``finger_nodes``,
        with the fingertips' ``friction`` (:class:`~fingerlift.scenario.Friction`: mu and kappa).

        Raises
        ------
        ValueError
            A prebuilt ``model`` holds another friction than ``friction``.
        """
        if model is None:
            model = ContactModel.of(obj, list(tips), friction)
        elif model.friction != friction:
            raise ValueError(f"the prebuilt contact model's friction {model.friction} is not {friction}")
        rest = rest_state(model) if rest is None else rest
        start = touching_start(model, rest, finger_nodes)
        piece = PIECE_RADIUS * min(t.radius for t in model.tips)
        return cls(obj, model, rest, start, reduced_basis(start.centres),
                   tuple(int(i) for i in finger_nodes), piece)

    @classmethod
    def of(cls, scenario) -> "Space3D":
        """The space of the scenario's placement (the surface nodes nearest its finger points)."""
        obj = scenario.build_object()
        return cls.build(obj, fingertips(scenario), scenario.grasp.friction,
                         nearest_surface_nodes(obj, scenario.finger_points))

    @property
    def friction(self) -> Friction:
        """mu and kappa (:class:`~fingerlift.scenario.Friction`): the contact model's."""
        return self.model.friction

    @property
    def kappa(self) -> float:
        """Safety factor on the friction cone (``friction.kappa``)."""
        return self.model.friction.kappa

    @property
    def c0(self) -> np.ndarray:
        return self.start.centres

    def psi(self, phi) -> np.ndarray:
        """The six finger displacements (m) of ``phi`` (3,) or (k, 3)."""
        return np.asarray(phi, float) @ self.basis.T

    def phi(self, psi) -> np.ndarray:
        """The coordinates (s, l, r) of ``psi`` (its part in the removed directions dropped)."""
        return np.asarray(psi, float) @ self.basis

    def centres(self, phi) -> np.ndarray:
        """Fingertip centres (2, 3) at ``phi`` (m)."""
        return self.c0 + self.psi(phi).reshape(2, 3)

    # -- validity ------------------------------------------------------------------------
    def cone_ratio(self, state: State3D) -> np.ndarray:
        """|F_t| / (kappa mu F_n) of each finger's aggregate force (0 for a finger touching
        nothing, inf for one that pulls): above 1 outside the narrowed cone."""
        out = np.zeros(len(self.model.tips))
        kmu = self.kappa * self.model.mu
        for j in range(len(out)):
            Fn, Ft = aggregate(self.model, state, j)
            if Fn == 0.0 and Ft == 0.0:
                continue
            out[j] = np.inf if Fn <= 0 else (Ft / (kmu * Fn) if kmu > 0 else (np.inf if Ft > self.model.tol_f else 0.0))
        return out

    def invalid(self, state: State3D) -> str | None:
        """Why ``state`` is outside the C-space (module docstring), or None."""
        for j, tip in enumerate(self.model.tips):
            if tip.axis is not None and abs(tip.axis[1]) > 0.5:
                continue  # an upright cylinder: no table check
            if state.centres[j, 1] < tip.radius - self.model.tol_x:
                return f"fingertip {j + 1} would cut into the table"
        kmu = self.kappa * self.model.mu
        for j in range(len(self.model.tips)):
            Fn, Ft = aggregate(self.model, state, j)
            if Ft > kmu * Fn + self.model.tol_f:
                return f"finger {j + 1}'s force leaves the friction cone narrowed by kappa"
        return None

    def motion(self, node: Node3D, phi_a, phi_b) -> Motion3D:
        """Track the straight motion from ``node`` (the state at ``phi_a``) to ``phi_b``, in
        pieces of at most ``piece`` of fingertip motion, stopping at the first invalid state."""
        pa, pb = self.psi(phi_a), self.psi(phi_b)
        move = float(np.linalg.norm((pb - pa).reshape(2, 3), axis=1).max())
        pieces = max(1, math.ceil(move / self.piece - 1e-9)) if self.piece > 0 else 1
        states, lams, works = [node.state], [0.0], [node.work]
        for k in range(pieces):
            la, lb = k / pieces, (k + 1) / pieces
            try:
                run = self.track_piece(states[-1], pa + la * (pb - pa), pa + lb * (pb - pa))
            except ContactError as exc:
                return Motion3D(lams[-1], states, np.array(lams), np.array(works), f"no contact state: {exc}")
            for st in run[1:]:
                lam = la + (lb - la) * _fraction(st, self.c0, pa + la * (pb - pa), pa + lb * (pb - pa))
                why = self.invalid(st)
                if why is not None:
                    return Motion3D(lams[-1], states, np.array(lams), np.array(works), why)
                works.append(works[-1] + step_work(states[-1], st))
                states.append(st)
                lams.append(lam)
        return Motion3D(1.0, states, np.array(lams), np.array(works))

    def track_piece(self, state: State3D, pa: np.ndarray, pb: np.ndarray) -> list:
        """The tracked states of one piece pa -> pb (:func:`~fingerlift.solid3d.tracking.track`,
        its adaptive steps); where those find no contact state, ``FIXED_STEPS`` equal steps in
        turn (each state still the exact solution of its step, without the error control).

        Raises
        ------
        ContactError
            No contact state along the piece with any of them.
        """
        try:
            return track(self.model, state, self.c0, pa, pb)
        except ContactError as exc:
            error = exc
        for n in FIXED_STEPS:
            try:
                return track(self.model, state, self.c0, pa, pb, fixed=n)
            except ContactError as exc:
                error = exc
        raise error

    def contacts(self, state: State3D) -> tuple:
        """Each finger's contact region: the sorted nodes sharing its contact forces."""
        return tuple(tuple(sorted({int(i) for k in np.flatnonzero(state.finger == j) for i in state.nodes[k] if i >= 0}))
                     for j in range(len(self.model.tips)))


def _fraction(state: State3D, c0, pa, pb) -> float:
    """Where ``state``'s fingertips lie along pa -> pb (0..1)."""
    d = pb - pa
    x = (state.centres - c0).ravel() - pa
    dd = float(d @ d)
    return float(np.clip(x @ d / dd, 0.0, 1.0)) if dd > 0 else 1.0


def step_work(a: State3D, b: State3D) -> float:
    """Work (J) of the fingers from state ``a`` to ``b``: the trapezoid rule on each fingertip's
    force on the object times its centre's motion."""
    w = 0.0
    for j in range(len(a.centres)):
        w += 0.5 * float((a.finger_force(j) + b.finger_force(j)) @ (b.centres[j] - a.centres[j]))
    return w


def lifted(state: State3D) -> bool:
    """No table contact left."""
    return not np.any(state.finger == TABLE)


def slipping_share(state: State3D) -> float:
    """The share of finger contact points that slip."""
    f = state.finger >= 0
    return float(np.mean(state.mode[f] == SLIP)) if f.any() else 0.0


# -- the planner's plug-ins -------------------------------------------------------------------
class Extender3D:
    """The RRT's motion validator and extender: tracks the straight motion from the parent's
    contact state (:meth:`Space3D.motion`). A motion that leaves the C-space is cut back to the
    last tracked state at or before ``BACKOFF`` of its valid part (an exact tracked state, not
    an interpolation)."""

    def __init__(self, space: Space3D, backoff: float = BACKOFF, observer=None, progress=None):
        self.space = space
        self.backoff = backoff
        self.motions = 0
        self.steps = 0
        self.seconds = 0.0
        self.observer = observer
        self.progress = progress
        self._said = time.monotonic()

    def run(self, node: Node3D, a, b) -> Motion3D:
        t0 = time.process_time()
        m = self.space.motion(node, a, b)
        self.seconds += time.process_time() - t0
        self.motions += 1
        self.steps += len(m.states) - 1
        now = time.monotonic()
        if self.progress is not None and now - self._said >= PROGRESS_SECONDS:
            self._said = now
            self.progress(f"solid3d: {self.motions:,} motions tracked ({self.steps:,} states), {self.seconds:.0f} s CPU")
        return m

    def extend(self, payload: Node3D, a: np.ndarray, b: np.ndarray):
        m = self.run(payload, a, b)
        if m.t >= 1.0:
            lam, node = 1.0, m.node
        else:
            lam, node = m.node_at(self.backoff * m.t)
        if self.observer is not None and lam > 0:
            a = np.asarray(a, float)
            self.observer(a + lam * (np.asarray(b, float) - a), node.state)
        return lam, node


class BoxSampler3D(samplers.BoxSampler):
    """Uniform samples in the box of half-width ``scale`` |Phi*| around Phi* / 2 (3-D)."""


def vulnerability(space: Space3D, state: State3D) -> np.ndarray:
    """D = (theta_1, theta_2) / theta_mu (eq. 24) with the 3-D cone angles: theta_j =
    atan2(|F_t|, F_n) of finger j's aggregate force from the normal of its patch
    (:func:`fingerlift.solid3d.contact.aggregate`), theta_mu = atan(mu); zero for a finger
    touching nothing, above 1 outside the cone."""
    th = np.zeros(len(space.model.tips))
    for j in range(len(th)):
        Fn, Ft = aggregate(space.model, state, j)
        if math.hypot(Fn, Ft) > space.model.tol_f:
            th[j] = math.atan2(Ft, Fn)
    return th / max(math.atan(space.model.mu), 1e-300)


class VulnerabilitySampler3D(samplers.TreeVulnerabilitySampler, BoxSampler3D):
    """Eq. (24) in 3-D: samples of the box, accepted with probability g(D) / max g =
    exp(-|D - mean|^2 / (2 sigma^2)) (0 outside [0, 1]^2) where D is the vulnerability of the
    tracked tree state nearest the sample (a state's forces depend on its path, so D is known
    only at tracked states); after ``max_rejections`` refusals the last draw is taken."""

    def state_vulnerability(self, state: State3D) -> np.ndarray:
        return vulnerability(self.space, state)
