"""Plane Hertz contact on the graded mesh, and Spence's problem when the patch sticks.

A disk of radius R_d (E, nu = 0.3, plane stress) rests on the table; two fingertips of radius
R_f squeeze it along a diameter. Each contact carries the load P (N over the depth h). The
plane Hertz solution for a rigid cylinder on a plane-stress body (E* = E) is

    a = sqrt(4 (P / h) R* / (pi E)),  1/R* = 1/R_f + 1/R_d,  p(x) = p0 sqrt(1 - x^2/a^2),  p0 = 2 P / (pi a h).

The nodal pressure is the node's normal force over its tributary length (half of each
neighbouring segment) times h; a and the patch centre x0 are the least-squares fit of
p^2 = p0^2 (1 - (x - x0)^2 / a^2) over the patch's inner nodes (the two edge nodes have a
tributary length that reaches past the patch). "Frictionless" is mu = 0.01: with mu = 0 the
forces on a disk are all radial and leave its rotation free.

Hertz's solution ignores friction. A rigid indenter and the plane-stress body are dissimilar
(Dundurs' beta = (kappa - 1) / (kappa + 1) = 0.35, kappa = (3 - nu) / (1 + nu)): pressed
alone, the body's surface slides inward under the indenter, by (1 - nu) / (2 E) per unit force
(Johnson, Contact Mechanics, eq. 2.24a in plane stress). With friction (mu = 0.5) the indenter
holds the surface back; the outward shear lifts the surface at the centre (eq. 2.25b), so the
patch is narrower and the pressure more peaked than Hertz's, with a central stick zone |x| < c
whose ratio c / a does not change while the load grows (Spence 1975). There is no closed form
for p(x) and c / a; the reference is ``halfplane.indent``, an independent boundary-element
solution of the half-plane with Coulomb friction, loaded in steps (tests/solid/halfplane.py).
It is validated here on its own: the Flamant kernels (reciprocal, Timoshenko's coefficients),
Hertz without friction (a and p within 1 %), complete adhesion (every point sticks once it
touches) as the self-similar superposition of bonded flat punches gives it (after Spence 1968:
a = 0.952 a_Hertz, p(0) = 1.121 p0 for nu = 0.3, ``halfplane.complete_adhesion``; within 1 %),
partial slip between the two, and c / a constant along the loading (self-similarity) and under
grid refinement. At mu = 0.5 it gives a = 0.96 a_Hertz, p_max = 1.12 p0 and c / a = 0.85; these
ratios do not depend on the load. (No closed form of Spence's partial-slip c / a was at hand.)

The fingertip presses along its own radius, the body's surface normal is its reference one,
and the two differ by the angle x / R*: even without friction the body receives the outward
shear p x / R* (zero in Hertz's small-a limit). That is the -2 % of the frictionless half-width
against Hertz: it grows linearly with a / R* (-4.2 % at a / R_f = 0.13, ``--load 0.7`` below)
and does not shrink when the mesh is refined; with the same term (``tilt_radius = R*``) the
reference matches the frictionless FEM within 1 % (0.7 % at a / R_f = 0.13). Measured on patch_nodes 10 (the
default tests) and 20 (the slow ones): the fit half-width over the reference's fit at the same
nodes, and the largest pressure difference on |x| <= 0.8 a_Hertz (the FEM's mu = 0.01 against
the reference's mu = 0):

    ==========================  ===============  ===============
    FEM vs reference (tilted)   patch_nodes 10   patch_nodes 20
    ==========================  ===============  ===============
    mu = 0.01: half-width       +0.3 %, +0.1 %   -0.5 %, -0.4 %
    mu = 0.01: pressure         1.5 %, 1.1 %     1.2 %, 1.0 %
    mu = 0.5: half-width        +3.4 %, +3.3 %   +1.8 %, +1.7 %
    mu = 0.5: pressure          5.6 %, 4.0 %     2.3 %, 2.5 %
    ==========================  ===============  ===============

(both fingertips; against Hertz the mu = 0.5 half-widths are -8 % and the pressures 9-11 %).
The frictional difference shrinks as the mesh is refined (the larger of the two fingertips:
half-width +3.4, +2.1, +1.8, +1.5 %, pressure 5.6, 2.3, 2.5, 2.5 % at patch_nodes 10, 15, 20,
30; the steep edges of the 11-node patch), to a remainder of about 1.5 % and 2.5 % that refinement does not remove:
the two models differ at that level (the finite disk, the fingertips' tangential load of
0.034 P from the weight, terms of order p0 / E = 0.05 that both linear theories drop), and
these were not separated. The pressure profile is checked within 5 % on the finer mesh (slow
test); the default test checks the half-width, the peak pressure and the stick zone.
``PYTHONPATH=src python tests/solid/test_hertz.py 10 15 20 30`` prints these numbers
(``--load 0.7 10``: those at a / R_f = 0.13).
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest
from halfplane import SLIP as REF_SLIP
from halfplane import STICK as REF_STICK
from halfplane import complete_adhesion, indent, influence

from fingerlift.fem.rest import solid_rest
from fingerlift.fem.solid import hertz_half_width
from fingerlift.scenario import Friction, Scenario
from fingerlift.solid.contact import SLIP, BoundaryModel
from fingerlift.solid.events import simulate, touching_state

RD, RF, E, DEPTH, RHO = 0.05, 0.02, 1e5, 0.02, 20.0
LOAD = 0.2  # N: a = 1.4 mm, a / R_f = 0.07, a / R_d = 0.03; the weight is 0.03 N
NU, MU = 0.3, 0.5
R_STAR = 1.0 / (1.0 / RF + 1.0 / RD)  # m
CELLS = 160  # grid of the tests of the reference: 1.25 a_Hertz / 80 per cell
FEM_CELLS = 100  # grid of the comparisons with the FEM (its fit half-width moves < 0.1 % from 80 to 240)


def disk(patch_nodes: float, load: float = LOAD):
    d = {"name": "hertz",
         "object": {"kind": "solid", "shape": "ellipse", "width": 2 * RD, "height": 2 * RD, "nodes": 66,
                    "depth": DEPTH, "grading": True, "patch_nodes": patch_nodes, "contact_load": load},
         "material": {"young": E, "poisson": 0.3, "density": RHO},
         "grasp": {"mu": 0.5, "kappa": 0.9, "fingers": [[-RD, RD], [RD, RD]], "finger_radius": RF}}
    sc = Scenario.from_dict(d)  # 66 = 4 k + 2 coarse nodes: a node exactly at each side
    obj = sc.build_object()
    return sc, obj, BoundaryModel.of(obj, Friction(0.5), RF), solid_rest(obj)


def squeeze(model, rest, finger_nodes, load):
    """Squeeze along the line of the fingertip centres in steps of 0.1 mm until each carries ``load``."""
    st = touching_state(model, rest, finger_nodes)
    axis = st.centres[1] - st.centres[0]
    axis /= np.linalg.norm(axis)
    while np.linalg.norm(st.finger_force(0)) < load:
        seg = simulate(model, st, st.centres + np.array([axis, -axis]) * 5e-5)
        assert seg.t == 1.0, seg.violation
        st = seg.state
    return st, axis


def patch_profile(model, st, j, axis):
    """(x, p, slipping) of fingertip j's patch: arc coordinate on the fingertip (m), pressure (Pa)."""
    idx = st.nodes_of(j)
    X = model.reference + st.u
    c = st.centres[j]
    n0 = axis if j == 0 else -axis
    t0 = np.array([-n0[1], n0[0]])
    q = X[idx] - c
    x = RF * np.arctan2(q @ t0, q @ n0)
    nrm = q / np.linalg.norm(q, axis=1, keepdims=True)
    fn = np.sum(st.force[idx] * nrm, axis=1)
    nb = model.nb
    trib = 0.5 * (np.linalg.norm(X[idx] - X[(idx - 1) % nb], axis=1) + np.linalg.norm(X[(idx + 1) % nb] - X[idx], axis=1))
    o = np.argsort(x)
    return x[o], (fn / (trib * DEPTH))[o], (st.mode[idx] == SLIP)[o]


def hertz_fit(x, p):
    """Half-width a and centre x0 of the least-squares fit of p^2 = c0 + c1 x + c2 x^2 (inner nodes)."""
    c0, c1, c2 = np.linalg.lstsq(np.column_stack([np.ones(len(x) - 2), x[1:-1], x[1:-1] ** 2]), p[1:-1] ** 2,
                                 rcond=None)[0]
    x0 = -c1 / (2 * c2)
    return float(np.sqrt(x0**2 - c0 / c2)), float(x0)


def compare(model, st, axis):
    P = np.linalg.norm(st.finger_force(0))
    a_h = hertz_half_width(P, 1.0 / (1.0 / RF + 1.0 / RD), E, DEPTH)
    p0 = 2 * P / (np.pi * a_h * DEPTH)
    out = []
    for j in range(2):
        x, p, slip = patch_profile(model, st, j, axis)
        a, x0 = hertz_fit(x, p)
        xi = x - x0
        inner = np.abs(xi) <= 0.8 * a_h
        err = np.abs(p[inner] - p0 * np.sqrt(1 - xi[inner] ** 2 / a_h**2)).max() / p0
        out.append((len(x), a / a_h - 1, err, int(slip.sum())))
    return out


def hertz_scales(load: float) -> tuple[float, float]:
    """(a, p0) of plane Hertz (m, Pa) for the normal force ``load`` (N) on the depth."""
    a = hertz_half_width(load, R_STAR, E, DEPTH)
    return a, 2 * load / (np.pi * a * DEPTH)


@functools.cache
def reference(load: float, mu: float, tilt: bool = True, cells: int = FEM_CELLS):
    """The half-plane reference for the normal force ``load`` (N on the depth), loaded in
    cells / 2 steps; ``tilt``: with the shear p x / R* of pressing along the fingertip's radius."""
    return indent(load / DEPTH, R_STAR, E, NU, mu, cells=cells, steps=cells // 2,
                  tilt_radius=R_STAR if tilt else np.inf)


def against_reference(model, st, axis, mu: float, tilt: bool = True):
    """Per fingertip: (nodes, a_fem / a_ref, pressure difference / p0, peak ratio, x - x0 (m),
    slipping, c_ref (m)) of the FEM patch against the reference at the same load and ``mu``
    (the FEM's "frictionless" mu = 0.01 is compared with mu = 0: with a little friction the
    reference's shear jumps from -mu p to +mu p at the centre and its pressure gets a
    logarithmic peak there that grows as the grid is refined and that nodes 0.2 a apart do not see).

    Both half-widths are the fit of ``hertz_fit`` over the FEM's inner nodes (the reference's
    pressure read at the nodes, centred on the FEM fit), so the estimator is the same; the
    pressure difference is the largest on |x - x0| <= 0.8 a_Hertz, as in ``compare``; the peak
    ratio is the FEM's pressure at x0 over the reference's largest.
    """
    P = float(np.linalg.norm(st.finger_force(0)))
    a_h, p0 = hertz_scales(P)
    ref = reference(P, mu if mu >= 0.1 else 0.0, tilt)
    out = []
    for j in range(2):
        x, p, slip = patch_profile(model, st, j, axis)
        a, x0 = hertz_fit(x, p)
        xi = x - x0
        p_ref = ref.pressure_at(xi)
        a_ref, _ = hertz_fit(xi, p_ref)
        inner = np.abs(xi) <= 0.8 * a_h
        err = np.abs(p - p_ref)[inner].max() / p0
        peak = np.interp(x0, x, p) / ref.p.max()
        out.append((len(x), a / a_ref, err, peak, xi, slip, ref.stick_half_width))
    return out


@pytest.fixture(scope="module")
def disk10():
    return disk(10)


def squeezed(disk_):
    """A ``disk(...)`` squeezed to LOAD, frictionless and with mu = 0.5: {mu: (model, state, axis)}."""
    sc, _, model, rest = disk_
    out = {}
    for mu in (0.01, MU):
        m = replace(model, friction=Friction(mu))
        st, axis = squeeze(m, rest, sc.finger_nodes, LOAD)
        out[mu] = (m, st, axis)
    return out


@pytest.fixture(scope="module")
def squeezed10(disk10):
    """The disk10 squeezed to LOAD (:func:`squeezed`)."""
    return squeezed(disk10)


@pytest.fixture(scope="module")
def references():
    """The reference at LOAD without tilt: {(mu, cells): Result} for the tests of the reference."""
    return {(mu, cells): reference(LOAD, mu, tilt=False, cells=cells)
            for mu, cells in ((0.0, CELLS), (MU, CELLS), (MU, CELLS // 2), (np.inf, CELLS))}


def test_reference_kernels_are_flamant_and_reciprocal():
    """Plane stress, per unit force per depth: the surface moves toward a normal force by
    (1 - nu) / (2 E) (Timoshenko and Goodier, art. 36) and sinks by (2 / (pi E)) ln(r2 / r1)
    more at r1 than at r2; the shear's kernels follow by Betti's reciprocity (A symmetric)."""
    w = 1e-4
    x = np.arange(60) * w
    A = influence(x, w, E, NU)
    n = len(x)
    assert np.abs(A - A.T).max() <= 1e-12 * np.abs(A).max()  # Betti
    j = 5
    ux_p = A[:n, n + j] / w  # u_x due to a unit pressure force on cell j
    assert np.allclose(ux_p[j + 1:], -(1 - NU) / (2 * E), rtol=1e-12)  # toward the load
    assert np.allclose(ux_p[:j], (1 - NU) / (2 * E), rtol=1e-12)
    uz = A[n:, n + j] / w
    r = np.abs(x - x[j])
    far = r >= 10 * w
    d = (uz[far] - uz[far][0]) - (-(2 / (np.pi * E)) * np.log(r[far] / r[far][0]))
    assert np.abs(d).max() <= 1e-3 * (2 / (np.pi * E))  # a cell far away acts as a point force
    assert np.allclose(A[n:, :n] / w, -A[:n, n:] / w)  # shear: u_z = +C sgn, pressure: u_x = -C sgn


def test_reference_without_friction_is_plane_hertz(references):
    ref = references[(0.0, CELLS)]
    a_h, p0 = hertz_scales(LOAD)
    assert abs(ref.half_width / a_h - 1) <= 0.01
    assert abs(ref.p.max() / p0 - 1) <= 0.01
    inside = np.abs(ref.x) <= 0.9 * a_h
    assert np.abs(ref.p - p0 * np.sqrt(np.clip(1 - ref.x**2 / a_h**2, 0, None)))[inside].max() <= 0.01 * p0


def test_reference_friction_narrows_the_patch_and_peaks_the_pressure(references):
    """Spence: partial slip (mu = 0.5) and complete adhesion (mu = inf) narrow the patch below
    Hertz's and raise the peak pressure; under complete adhesion every point sticks and a and
    p(0) are those of ``complete_adhesion`` (a closed form up to one quadrature), under
    partial slip a central stick zone |x| < c with 0 < c < a, |q| <= mu p there, and slip
    toward the centre outside it (the shear on the body points outward)."""
    a_h, p0 = hertz_scales(LOAD)
    part, full = references[(MU, CELLS)], references[(np.inf, CELLS)]
    frictionless = references[(0.0, CELLS)]
    assert full.half_width < part.half_width < frictionless.half_width - 0.02 * a_h
    assert part.p.max() >= 1.08 * p0 and full.p.max() >= 1.08 * p0
    touching = full.status != 0
    assert np.all(full.status[touching] == REF_STICK)
    a_adh, p_adh = complete_adhesion(NU)  # Spence's self-similar solution: 0.952 a_h, 1.121 p0
    assert abs(full.half_width / (a_adh * a_h) - 1) <= 0.01
    assert abs(full.p.max() / (p_adh * p0) - 1) <= 0.01
    stick, slip = part.status == REF_STICK, part.status == REF_SLIP
    assert 0.5 * part.half_width < part.stick_half_width < part.half_width
    assert np.all(np.abs(part.x[stick]) < part.stick_half_width + part.width)  # one central zone
    assert np.all(np.abs(part.q[stick]) <= MU * part.p[stick] * (1 + 1e-9))
    assert np.all(np.sign(part.q[slip]) == np.sign(part.x[slip]))
    assert np.allclose(np.abs(part.q[slip]), MU * part.p[slip])


def test_reference_partial_slip_is_self_similar_and_converged(references):
    """c / a stays constant while the load grows (Spence's self-similarity; nothing in the
    stepping imposes it), within a cell of the stick and of the contact edge from a quarter of
    the load on; halving the cells changes a and p_max by < 1 % and c / a by < 0.02."""
    fine, coarse = references[(MU, CELLS)], references[(MU, CELLS // 2)]
    hist = np.array(fine.history)
    late = hist[:, 0] >= hist[-1, 0] / 4
    ratio = hist[late, 2] / hist[late, 1]
    assert ratio.max() - ratio.min() <= 2 * fine.width / hist[late, 1][0]
    assert abs(coarse.half_width / fine.half_width - 1) <= 0.01
    assert abs(coarse.p.max() / fine.p.max() - 1) <= 0.01
    assert abs(coarse.stick_half_width / coarse.half_width - fine.stick_half_width / fine.half_width) <= 0.02


def test_frictionless_disk_matches_plane_hertz(squeezed10):
    model, st, axis = squeezed10[0.01]
    for nodes, da, err, slipping in compare(model, st, axis):
        assert nodes >= 9  # the patch is resolved
        assert slipping >= nodes - 2  # frictionless: (nearly) every node slips
        assert abs(da) <= 0.05, da  # half-width within 5 %
        assert err <= 0.05, err  # pressure within 5 % of p0 on |x| <= 0.8 a
    # the -2 % is the shear p x / R* of pressing along the fingertip's radius
    for nodes, ratio, err, peak, xi, slip, c in against_reference(model, st, axis, 0.01):
        assert abs(ratio - 1) <= 0.01, ratio
        assert err <= 0.02, err


def test_frictional_disk_matches_spence_reference(squeezed10):
    """mu = 0.5 against the reference at mu = 0.5: the half-width within 5 %, also as the ratio
    frictional / frictionless of each (what friction does), the peak pressure within 5 %, and
    every node inside the reference's stick zone sticks."""
    model, st, axis = squeezed10[MU]
    model0, st0, axis0 = squeezed10[0.01]
    fric = against_reference(model, st, axis, MU)
    free = against_reference(model0, st0, axis0, 0.01)
    for (nodes, ratio, err, peak, xi, slip, c), (_, ratio0, *_rest) in zip(fric, free):
        assert nodes >= 9
        assert not slip[np.abs(xi) < c].any()  # the reference's stick zone sticks
        assert abs(ratio - 1) <= 0.05, ratio  # half-width within 5 %
        assert abs(ratio / ratio0 - 1) <= 0.05, ratio / ratio0  # what friction does, within 5 %
        assert abs(peak - 1) <= 0.05, peak


@pytest.fixture(scope="module")
def squeezed20():
    """As ``squeezed10`` on the mesh of twice the resolution (patch_nodes = 20)."""
    return squeezed(disk(20))


@pytest.mark.slow
def test_frictionless_disk_matches_plane_hertz_on_a_finer_mesh(squeezed20):
    model, st, axis = squeezed20[0.01]
    for nodes, da, err, slipping in compare(model, st, axis):
        assert nodes >= 19
        assert abs(da) <= 0.05 and err <= 0.05, (da, err)
    for nodes, ratio, err, peak, xi, slip, c in against_reference(model, st, axis, 0.01):
        assert abs(ratio - 1) <= 0.01 and err <= 0.02, (ratio, err)


@pytest.mark.slow
def test_frictional_disk_matches_spence_reference_on_a_finer_mesh(squeezed20):
    """On the finer mesh the pressure profile too is within 5 % of p0 of the reference's, and
    the nodes slip exactly where the reference does (|x| > c: here the two edge nodes)."""
    model, st, axis = squeezed20[MU]
    for nodes, ratio, err, peak, xi, slip, c in against_reference(model, st, axis, MU):
        assert nodes >= 19
        assert not slip[np.abs(xi) < c].any()
        assert slip[np.abs(xi) > c].all() and slip.any()
        assert abs(ratio - 1) <= 0.05 and abs(peak - 1) <= 0.05, (ratio, peak)
        assert err <= 0.05, err


def main(levels: list[float], load: float = LOAD) -> None:
    """Print the numbers of the module docstring,
    ``PYTHONPATH=src python tests/solid/test_hertz.py [--load N] [patch_nodes ...]`` (default
    LOAD, patch_nodes 10 20)."""
    a_h, p0 = hertz_scales(LOAD)
    for mu in (MU, np.inf):
        ref = reference(LOAD, mu, tilt=False, cells=CELLS)
        print(f"reference mu = {mu}: a = {ref.half_width / a_h:.3f} a_Hertz, p_max = {ref.p.max() / p0:.4f} p0, "
              f"c / a = {ref.stick_half_width / ref.half_width:.3f}")
    print("complete adhesion, closed form: a = {:.3f} a_Hertz, p(0) = {:.4f} p0".format(*complete_adhesion(NU)))
    for patch_nodes in levels:
        sc, _, model, rest = disk(patch_nodes, load)
        for mu in (0.01, MU):
            m = replace(model, friction=Friction(mu))
            st, axis = squeeze(m, rest, sc.finger_nodes, load)
            P = np.linalg.norm(st.finger_force(0))
            tangential = abs(st.finger_force(0) @ np.array([-axis[1], axis[0]])) / P
            print(f"patch_nodes {patch_nodes}, P = {P:.3f} N, a_Hertz / R_f = {hertz_scales(P)[0] / RF:.3f}, "
                  f"tangential load {tangential:.3f} P")
            hz = compare(m, st, axis)
            print(f"  mu = {mu}, vs Hertz: half-width "
                  + ", ".join(f"{100 * r[1]:+.1f} %" for r in hz) + "; pressure " + ", ".join(f"{100 * r[2]:.1f} %" for r in hz))
            for tilt in (True, False):
                rows = against_reference(m, st, axis, mu, tilt)
                print(f"    vs reference ({'tilted' if tilt else 'half-plane'}): half-width "
                      + ", ".join(f"{100 * (r[1] - 1):+.1f} %" for r in rows)
                      + "; pressure " + ", ".join(f"{100 * r[2]:.1f} %" for r in rows)
                      + "; peak " + ", ".join(f"{100 * (r[3] - 1):+.1f} %" for r in rows)
                      + "; slipping nodes " + ", ".join(f"{int(r[5].sum())}/{r[0]}" for r in rows))


if __name__ == "__main__":
    import sys

    args = sys.argv[1:]
    load = LOAD
    if args[:1] == ["--load"]:
        load, args = float(args[1]), args[2:]
    main([float(v) for v in args] or [10, 20], load)
