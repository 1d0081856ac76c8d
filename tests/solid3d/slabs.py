"""The slab limit's two objects (a module shared by tests/solid3d/test_slab_limit.py and
benchmarks/slab_limit.py, not a conftest.py): a thin rectangular slab as a 3-D tetrahedral solid
(``fingerlift.fem.solid3d.Solid3D``, a structured mesh extruded along z) and as the 2-D
plane-stress solid on the same outline (``fingerlift.fem.solid.SolidObject``), with the same
material, density and depth, so that the same load is the same problem:

* the 3-D weight rho g V = rho g h A is the 2-D weight rho g h A (``SolidObject.weight``);
* a cylinder along z spanning the depth presses a line load; the 2-D finger force is its
  resultant over the depth (the 2-D stiffness is h times the plane-stress stiffness per unit
  depth, ``fem.solid.element_stiffness``);
* the 2-D solid is plane stress with the 3-D Young's modulus and Poisson's ratio as they are
  (lambda* = E nu / (1 - nu^2)); a slab thin against its in-plane lengths, free on its faces
  z = +-h/2, is in plane stress, so no conversion of E or nu enters. (Plane strain would take
  E / (1 - nu^2) and nu / (1 - nu): :func:`plane_strain_solid`.)

The outline's boundary nodes are the 3-D mesh's nodes on the section z = 0 (both meshes have
the same boundary spacing, so the patches are resolved alike); the 2-D interior is Triangle's.
The functions here only build and drive the library's models; the comparisons are the tests'.
"""

from __future__ import annotations

import numpy as np
import skfem

from fingerlift.fem.rest import solid_rest
from fingerlift.fem.solid import SolidObject
from fingerlift.fem.solid3d import Solid3D
from fingerlift.scenario import Friction
from fingerlift.solid.contact import BoundaryModel
from fingerlift.solid.events import simulate, touching_state
from fingerlift.solid3d.contact import ContactModel
from fingerlift.solid3d.model import Fingertip
from fingerlift.solid3d.tracking import rest_state, touching_start, track


def grid(lo: float, hi: float, spacing: float) -> np.ndarray:
    """Equally spaced grid lines from lo to hi, at most ``spacing`` apart (m)."""
    return np.linspace(lo, hi, int(np.ceil(round((hi - lo) / spacing, 9))) + 1)


def slab_pair(width=0.06, height=0.04, depth=0.002, spacing=0.002, layers=2, young=2e5, poisson=0.3,
              density=200.0, order=1):
    """The slab [-width/2, width/2] x [0, height] x [-depth/2, depth/2] (m) in both models.

    Returns
    -------
    obj3 : Solid3D
        Tensor mesh of ``spacing`` in x and y and ``layers`` cells through the depth (each
        cell six tetrahedra), order 1 or 2.
    obj2 : SolidObject
        The rectangle with the same boundary nodes, depth ``depth``, interior triangles of at
        most spacing^2 / 2.
    """
    xs, ys = grid(-width / 2, width / 2, spacing), grid(0.0, height, spacing)
    zs = np.linspace(-depth / 2, depth / 2, layers + 1)
    m = skfem.MeshTet.init_tensor(xs, ys, zs)
    obj3 = Solid3D.from_tets(m.p.T, m.t.T, young, poisson, density, order=order, lift=False)
    outline = np.array([(x, 0.0) for x in xs[:-1]] + [(xs[-1], y) for y in ys[:-1]]
                       + [(x, ys[-1]) for x in xs[:0:-1]] + [(xs[0], y) for y in ys[:0:-1]])
    obj2 = SolidObject.from_outline(outline, young, poisson, density, depth, max_area=spacing**2 / 2)
    return obj3, obj2


def plane_strain_solid(obj2: SolidObject) -> SolidObject:
    """The same mesh in plane strain: E / (1 - nu^2) and nu / (1 - nu) in the plane-stress law."""
    nu = obj2.poisson
    return SolidObject(obj2.nodes, obj2.triangles, obj2.n_boundary, obj2.young / (1 - nu**2), nu / (1 - nu),
                       obj2.density, obj2.depth)


def line_nodes(obj3: Solid3D, x: float, y: float) -> np.ndarray:
    """The nodes on the line (x, y, z), z across the depth, sorted by z."""
    X = obj3.nodes
    tol = 1e-9 * obj3.size
    on = np.flatnonzero((np.abs(X[:, 0] - x) <= tol) & (np.abs(X[:, 1] - y) <= tol))
    return on[np.argsort(X[on, 2])]


def line_load(obj3: Solid3D, x: float, y: float, force) -> np.ndarray:
    """Nodal loads (n, 3) (N) of a resultant ``force`` (3,) spread uniformly along the node line
    (x, y, z) over the depth (the trapezoid shares of a P1 line: the consistent load)."""
    on = line_nodes(obj3, x, y)
    z = obj3.nodes[on, 2]
    w = np.zeros(len(on))
    w[:-1] += np.diff(z) / 2
    w[1:] += np.diff(z) / 2
    F = np.zeros(obj3.nodes.shape)
    F[on] = np.outer(w / w.sum(), force)
    return F


def press_2d(obj2: SolidObject, fingers, radius: float, mu: float, motions):
    """The 2-D solid pressed by its two round fingertips from the touching start at the boundary
    nodes nearest ``fingers`` (2, 2), the fingertip centres moved by each (2, 2) of ``motions`` in
    turn (m; event-driven, :func:`fingerlift.solid.events.simulate`). Returns the model and the
    state after each motion."""
    model = BoundaryModel.of(obj2, Friction(mu), radius)
    rest = solid_rest(obj2)
    B = obj2.nodes[: obj2.n_boundary]
    nodes = [int(np.argmin(np.linalg.norm(B - np.asarray(p), axis=1))) for p in fingers]
    st = touching_state(model, rest, nodes)
    out = []
    for dc in motions:
        seg = simulate(model, st, st.centres + np.asarray(dc, float))
        if seg.t < 1.0:
            raise RuntimeError(f"2-D motion stopped at {seg.t:.3f}: {seg.violation}")
        st = seg.state
        out.append(st)
    return model, out


def press_3d(obj3: Solid3D, fingers, radius: float, mu: float, motions, fixed: int | None = None):
    """The 3-D slab pressed by two cylinders along z from the touching start at the surface nodes
    nearest ``fingers`` (2, 3) on the mid-plane z = 0, the centres moved by each (2, 3) of
    ``motions`` in turn (m; :func:`fingerlift.solid3d.tracking.track`, adaptive or ``fixed``
    steps). Returns the model and the state after each motion."""
    model = ContactModel.of(obj3, [Fingertip(radius, (0.0, 0.0, 1.0))] * 2, Friction(mu))
    rest = rest_state(model)
    X = obj3.nodes
    nodes = [int(np.argmin(np.linalg.norm(X - np.asarray(p), axis=1))) for p in fingers]
    st = touching_start(model, rest, nodes)
    c0 = st.centres
    psi = np.zeros(6)
    out = []
    for dc in motions:
        nxt = psi + np.asarray(dc, float).ravel()
        st = track(model, st, c0, psi, nxt, fixed=fixed)[-1]
        psi = nxt
        out.append(st)
    return model, out


def patch_2d(model: BoundaryModel, state, j: int) -> tuple[float, int]:
    """Finger j's patch: half its extent along y (m) over its contact points (nodes and segment
    points, deformed) and their number."""
    P = model.reference + state.u
    y = list(P[state.nodes_of(j), 1])
    for k in state.segments_of(j):
        i, xi = int(state.seg_first[k]), float(state.seg_xi[k])
        y.append((1 - xi) * P[i, 1] + xi * P[(i + 1) % model.nb, 1])
    return (max(y) - min(y)) / 2, len(y)


def patch_3d(model: ContactModel, state, j: int) -> tuple[float, int]:
    """Finger j's patch: half its extent along y (m) over its contact points (deformed) and the
    number of distinct heights among them (points within 1e-6 of the size are one row)."""
    y = np.sort(state.points(model)[state.finger == j, 1])
    rows = 1 + int(np.sum(np.diff(y) > 1e-6 * model.size)) if len(y) else 0
    return float(y[-1] - y[0]) / 2 if len(y) else 0.0, rows
