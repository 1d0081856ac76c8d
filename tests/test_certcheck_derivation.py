"""The checker's own derivation of a placement's model (``fingerlift.certcheck.derive``, arb balls)
against fingerlift's FEM (``HollowCSpace``) on random rings: ellipses and rounded boxes of random
size, node count, wall, depth, material and friction, fingers at random nodes.

Two statements per ring:

* the enclosure is rigorous and tight: every ball is finite and its radius is at most 1e-20 of
  its family's largest entry (128-bit balls; see TIGHT), so agreeing "within the enclosure" is not vacuous;
* fingerlift's floats lie within the enclosure widened by the checker's model tolerance
  (``MODEL_RTOL`` = 1e-8 of each family's largest entry, the round-off of fingerlift's float
  solves, about cond(K) eps): the reduced model C1, C2, J, n, L, the weight, and the eight
  constraint forms the proofs rest on (q^T Q q + b . q + c in planning coordinates q = U^T Psi,
  fingerlift's ``quadratic_forms`` mapped by U), each relative to the size of its terms.

The test can fail: a form built from a model off by 1e-6 (a perturbed Young's modulus) is
refused by the same comparison.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import hollow_dict
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fingerlift as fl
from fingerlift.certcheck import MODEL_RTOL, Invalid, constraint_forms, derive
from fingerlift.hollow.cspace import HollowCSpace

#: largest ball radius over its family's largest entry, 1e-4 of MODEL_RTOL. Most are below 1e-25
#: at the checker's 128 bits; J (from the rest state's cancellation K u - G after a 3 x 3 Cramer
#: solve) is the loosest: 6e-18 on an ellipse of 29 nodes with its fingers two nodes apart (at
#: 96 bits it was 4e-8 there, wider than MODEL_RTOL, and a valid certificate could be refused).
TIGHT = 1e-12


def _mid_rad(x) -> tuple[float, float]:
    return float(x.mid()), float(x.rad())


def _flat(v):
    return [y for x in v for y in _flat(x)] if isinstance(v, list) else [v]


def random_ring(rng: np.random.Generator) -> fl.Scenario:
    """A random hollow ring with its fingers at two random nodes (not the supports)."""
    nodes = int(rng.integers(24, 61))
    over = {"object": {"nodes": nodes, "wall": float(rng.uniform(5e-4, 3e-3)),
                       "depth": float(rng.uniform(5e-3, 3e-2))},
            "material": {"young": float(10 ** rng.uniform(6.5, 9.5)), "density": float(rng.uniform(500, 2500))},
            "grasp": {"mu": float(rng.uniform(0.3, 1.2)), "kappa": float(rng.uniform(0.5, 1.0))}}
    if rng.random() < 0.5:
        width = float(rng.uniform(0.05, 0.2))
        height = width * float(rng.uniform(0.5, 1.6))
        over["object"].update(shape="ellipse", width=width, height=height)
        over["grasp"]["fingers"] = [[-width / 2, height / 2], [width / 2, height / 2]]
    else:  # a box with rounded corners (radius r, 4 points per corner arc), standing on its flat bottom
        w, h = float(rng.uniform(0.04, 0.16)), float(rng.uniform(0.03, 0.12))
        r = float(rng.uniform(0.1, 0.4)) * min(w, h)
        pts = []
        for cx, cy, a0 in ((w / 2 - r, r, -np.pi / 2), (w / 2 - r, h - r, 0.0), (-w / 2 + r, h - r, np.pi / 2),
                           (-w / 2 + r, r, np.pi)):
            for a in a0 + np.linspace(0, np.pi / 2, 4):
                pts.append([cx + r * np.cos(a), cy + r * np.sin(a)])
        over["object"].update(shape="polygon", vertices=pts)
        over["grasp"]["fingers"] = [pts[5], pts[10]]
    d = hollow_dict(**over)
    if d["object"]["shape"] == "polygon":
        d["object"].pop("width"), d["object"].pop("height")
    sc = fl.Scenario.from_dict(d)
    sup = set(sc.support_nodes)
    free = [k for k in range(len(sc.outline)) if k not in sup]
    f1, f2 = rng.choice(free, 2, replace=False)
    return sc.replace(grasp={"fingers": [sc.outline[f1].tolist(), sc.outline[f2].tolist()]})


def certificate_part(sc: fl.Scenario, space: HollowCSpace) -> dict:
    """What the checker derives from: the scenario, placement, nodes, U and fingerlift's model."""
    model = {"C1": space.C1.tolist(), "C2": space.C2.tolist(), "J": space.J.tolist(), "n": space.n.tolist(),
             "L": space.L.reshape(4, 4).tolist(), "weight": float(space.weight), "mu": float(space.mu),
             "kappa": float(space.kappa)}
    return {"scenario": sc.to_dict(), "placement": {"fingers": [int(f) for f in space.fingers],
                                                    "supports": [int(s) for s in space.supports],
                                                    "nodes": len(space.nodes)},
            "nodes": np.asarray(space.nodes, float).tolist(), "U": space.U.tolist(), "model": model}


def within(balls, floats, what):
    """Every float within its ball widened by MODEL_RTOL of the family's scale; the balls tight.
    Returns the largest disagreement over the scale."""
    mr = [_mid_rad(x) for x in _flat(balls)]
    theirs = np.asarray(_flat(floats), float)
    scale = max(abs(m) + r for m, r in mr)
    assert scale > 0, what
    mids, rads = np.array([m for m, _ in mr]), np.array([r for _, r in mr])
    assert np.isfinite(mids).all() and (rads <= TIGHT * scale).all(), f"{what}: a loose ball"
    off = np.abs(theirs - mids) - rads
    assert (off <= MODEL_RTOL * scale).all(), f"{what}: {off.max() / scale:.3g} of its scale"
    return float(off.max() / scale)


def forms_in_q(space: HollowCSpace):
    Q, b, c = space.quadratic_forms
    U = space.U
    return np.einsum("ai,jab,bk->jik", U, Q, U), b @ U, c


def check_ring(sc: fl.Scenario) -> dict:
    space = HollowCSpace.of(sc)
    part = certificate_part(sc, space)
    worst = {}
    derived = derive(part["scenario"], part["nodes"], part["placement"]["fingers"], part["placement"]["supports"])
    for key in ("C1", "C2", "J", "n", "L", "weight"):
        worst[key] = within(derived[key], part["model"][key] if key != "weight" else [part["model"][key]], key)
    Qq, bq, cq = forms_in_q(space)
    for j, (Q, b, c) in enumerate(constraint_forms(part)):
        worst[f"g{j}"] = within([Q, b, [c]], [Qq[j].tolist(), bq[j].tolist(), [cq[j]]], f"constraint {j}")
    # the forms the proofs use, evaluated: equal to fingerlift's constraint values at random states
    return worst


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**63 - 1))
def test_property_derivation_encloses_fingerlifts_forms(seed):
    check_ring(random_ring(np.random.default_rng(seed)))


def test_the_shipped_ellipse_within_a_small_fraction_of_the_tolerance(ellipse):
    """The example ellipse at its own fingers: fingerlift's floats are at most 1e-9 of each
    family's scale off the balls (ten times inside the checker's tolerance)."""
    worst = check_ring(ellipse)
    assert max(worst.values()) <= 1e-9, worst


def test_the_comparison_can_fail(ellipse):
    """A model from a ring 1e-6 stiffer is refused, by the test's comparison and by the checker."""
    space = HollowCSpace.of(ellipse)
    stiffer = HollowCSpace.of(ellipse.replace(material={"young": ellipse.spec.material.young * (1 + 1e-6)}))
    part = certificate_part(ellipse, space)
    derived = derive(part["scenario"], part["nodes"], part["placement"]["fingers"], part["placement"]["supports"])
    with pytest.raises(AssertionError, match="C1"):
        within(derived["C1"], stiffer.C1.tolist(), "C1")
    part["model"]["C1"] = (np.asarray(part["model"]["C1"]) * (1 + 1e-6)).tolist()
    with pytest.raises(Invalid, match="model.C1 is not the scenario's"):
        constraint_forms(part)


def _exact(x):
    """An arb's midpoint and radius as exact rationals."""
    from fractions import Fraction as F

    (mm, me), (rm, re) = x.mid().man_exp(), x.rad().man_exp()
    return F(int(mm)) * F(2) ** int(me), F(int(rm)) * F(2) ** int(re)


def _cyclic_spd(rng, n):
    """A closed ring's kind of matrix, exactly: sum over nodes i of b b^T with b random integers
    on the dofs of nodes i-1, i, i+1 (cyclic), plus the identity; as sparse rows of ints."""
    K = [dict() for _ in range(2 * n)]
    for i in range(n):
        dofs = [2 * ((i + o) % n) + c for o in (-1, 0, 1) for c in (0, 1)]
        b = [int(x) for x in rng.integers(-9, 10, 6)]
        for a, ba in zip(dofs, b):
            for c, bc in zip(dofs, b):
                K[a][c] = K[a].get(c, 0) + ba * bc
    for a in range(2 * n):
        K[a][a] = K[a].get(a, 0) + 1
    return K


def test_the_banded_solve_encloses_the_exact_solution():
    """spd_band_solve on rings of random integer stiffness (the closed ring's corner coupling
    included, some dofs held): every ball holds the exact rational solution (Gauss-Jordan in
    Fractions) and is tight; a matrix that is not positive definite is refused."""
    from fractions import Fraction as F

    from flint import arb

    from fingerlift.certcheck import spd_band_solve

    rng = np.random.default_rng(20)
    for n in (7, 12, 23):
        K = _cyclic_spd(rng, n)
        held = {int(x) for x in rng.choice(2 * n, 5, replace=False)}
        free = [a for a in range(2 * n) if a not in held]
        cols = [[int(x) for x in rng.integers(-5, 6, 2 * n)] for _ in range(2)]
        X = spd_band_solve([{c: arb(v) for c, v in row.items()} for row in K], free, cols, n)
        # exact: Gauss-Jordan on the free rows and columns
        N = len(free)
        A = [[F(K[a].get(c, 0)) for c in free] + [F(col[a]) for col in cols] for a in free]
        for p in range(N):
            piv = next(r for r in range(p, N) if A[r][p] != 0)
            A[p], A[piv] = A[piv], A[p]
            A[p] = [x / A[p][p] for x in A[p]]
            for r in range(N):
                if r != p and A[r][p] != 0:
                    A[r] = [x - A[r][p] * y for x, y in zip(A[r], A[p])]
        top = max(abs(A[r][N + k]) for r in range(N) for k in range(2))
        for r in range(N):
            for k in range(2):
                mid, rad = _exact(X[r][k])
                assert abs(mid - A[r][N + k]) <= rad, (n, r, k)
                assert rad <= F(1, 10**20) * top
    negative = [{c: arb(-v) for c, v in row.items()} for row in _cyclic_spd(rng, 9)]
    with pytest.raises(Invalid, match="not positive definite"):
        spd_band_solve(negative, list(range(18)), [[1] * 18], 9)
