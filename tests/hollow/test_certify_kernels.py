"""The certifier's compiled octree kernels against their NumPy reference path: the same touching
graph, the same edges hit by a split, the same touching test, and so the same search (verdict,
cells, certificate digest) either way."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import hollow_dict

import fingerlift as fl
from fingerlift.hollow.certify import Certifier, CertifyOptions, kernels
from fingerlift.hollow.certify.tree import CellTree, touching
from fingerlift.hollow.cspace import HollowCSpace
from fingerlift.hollow.goal import least_work_goal

pytestmark = pytest.mark.skipif(not kernels.HAVE_NUMBA, reason="numba is not installed")


@pytest.fixture
def numpy_path():
    """Run a block on the NumPy reference path, restoring the selection afterwards."""
    old = kernels.ENABLED
    yield
    kernels.ENABLED = old


def random_tree(rng, n_cells=400, n_edges=3000):
    """A stand-in CellTree: random levels, positions, edges (some dead) and costs."""
    tree = CellTree.__new__(CellTree)
    tree.lev = rng.integers(2, 9, n_cells).astype(np.int64)
    tree.ijk = (rng.random((n_cells, 3)) * (1 << tree.lev)[:, None]).astype(np.int64)
    tree.eu = rng.integers(0, n_cells, n_edges).astype(np.int64)
    tree.ev = rng.integers(0, n_cells, n_edges).astype(np.int64)
    tree.alive = rng.random(n_edges) < 0.7
    return tree


def test_the_compiled_graph_is_the_reference_csr(numpy_path):
    rng = np.random.default_rng(np.random.SeedSequence().entropy)
    for _ in range(5):
        tree = random_tree(rng)
        cost = rng.choice([1e-3, 1.0, 0.0], len(tree.lev)) * rng.random(len(tree.lev))
        for drop in (None, rng.random(len(tree.lev)) < 0.2):
            kernels.ENABLED = False
            ref = tree.graph(cost, drop)
            kernels.ENABLED = True
            got = tree.graph(cost, drop)
            assert np.array_equal(ref.indptr, got.indptr)
            assert np.array_equal(ref.indices, got.indices)
            assert np.array_equal(ref.data, got.data)  # bit for bit: the same sums


def test_the_compiled_touch_and_split_hits_are_the_reference():
    rng = np.random.default_rng(np.random.SeedSequence().entropy)
    jit = kernels.get()
    tree = random_tree(rng)
    # parents and children, neighbours and not: cells at every level pair
    got = jit.touch(tree.lev, tree.ijk, tree.eu, tree.ev)
    ref = touching(tree.lev[tree.eu], tree.ijk[tree.eu], tree.lev[tree.ev], tree.ijk[tree.ev])
    assert np.array_equal(got, ref) and ref.any() and not ref.all()
    rank = np.where(rng.random(len(tree.lev)) < 0.1, 0, -1).astype(np.int64)
    ref_hit = np.flatnonzero(tree.alive & ((rank[tree.eu] >= 0) | (rank[tree.ev] >= 0)))
    assert np.array_equal(jit.split_hits(tree.eu, tree.ev, tree.alive, rank), ref_hit)


@pytest.mark.parametrize("pair", [(7, 15), (12, 16), (13, 20), (14, 17)])
def test_the_search_is_the_same_on_either_path(numpy_path, pair):
    """The same verdict, cells and certificate (digest) with the compiled kernels and without
    (36-node ellipse: a witness, unreachable, unreachable within a range, unknown)."""
    sc = fl.Scenario.from_dict(hollow_dict(object={"nodes": 36}))
    space = HollowCSpace.placed(sc.build_object(), fl.scenario.Placement(pair, sc.placement.supports), sc.grasp)
    goal = least_work_goal(space)
    assert goal.feasible
    opts = CertifyOptions(max_seconds=np.inf, max_cells=20_000)
    out = []
    for enabled in (False, True):
        kernels.ENABLED = enabled
        v = Certifier(space, goal, opts, scenario=sc.to_dict()).run()
        cert = None if v.certificate is None else v.certificate.to_json()["digest"]
        out.append((v.verdict, v.cells, v.reason, cert, None if v.path is None else v.path.tobytes()))
    assert out[0] == out[1]


def test_the_compiled_combinations_classify_like_the_reference(numpy_path):
    """Cells of every size around rest on the example ellipse: the same status and proofs (bit for
    bit) with the compiled pair test and without, and some cells removed by a pair."""
    from fingerlift.hollow.certify.bounds import CellForms, cell_coordinates, transformed_forms

    sc = fl.Scenario.from_dict(hollow_dict(object={"nodes": 36}))
    space = HollowCSpace.placed(sc.build_object(), fl.scenario.Placement((13, 20), sc.placement.supports), sc.grasp)
    goal = least_work_goal(space)
    P, half = cell_coordinates(space, space.U.T @ goal.psi, 3.0)
    Q, b, c = space.quadratic_forms
    forms = CellForms(*transformed_forms(Q, b, space.U @ P, c), space.rtol)
    rng = np.random.default_rng(np.random.SeedSequence().entropy)
    lev = rng.integers(1, 14, 20_000)
    h = np.ldexp(1.0, -lev)
    m = (rng.random((len(lev), 3)) * 2 - 1) * (1 - h[:, None]) * rng.choice([1.0, 1e-2, 1e-4], (len(lev), 1))
    out = []
    for enabled in (False, True):
        kernels.ENABLED = enabled
        out.append(forms.classify(m, h))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    by_pair = (out[0][0] == 2) & (out[0][1][:, 0] != out[0][1][:, 1])
    assert by_pair.any()


def test_the_removed_rows_are_written_as_before():
    """The certificate's removed cells: the same JSON text as the row-by-row conversion
    [*map(int, cell), int(j), int(k), float(lam)] gives (ints stay ints, lambda a float)."""
    import json

    from fingerlift.hollow.certify.record import removed_rows

    rng = np.random.default_rng(np.random.SeedSequence().entropy)
    cells = rng.integers(0, 1 << 20, (500, 4)).astype(np.int64)
    proofs = np.column_stack([rng.integers(-1, 8, 500), rng.integers(0, 8, 500), rng.random(500)]).astype(float)
    proofs[::7, 2] = 1.0
    old = [[*map(int, cell), int(j), int(k), float(lam)] for cell, (j, k, lam) in zip(cells.tolist(), proofs.tolist())]
    assert json.dumps(removed_rows(cells, proofs)) == json.dumps(old)
    assert removed_rows(np.zeros((0, 4), np.int64), np.zeros((0, 3))) == []


def _witness_inputs(rng, k=500):
    from fingerlift.hollow.certify.bounds import CHILD

    sc = fl.Scenario.from_dict(hollow_dict(object={"nodes": 36}))
    space = HollowCSpace.placed(sc.build_object(), fl.scenario.Placement((13, 20), sc.placement.supports), sc.grasp)
    lev = rng.integers(2, 12, k)
    h = np.ldexp(1.0, -lev)
    m = (rng.random((k, 3)) * 2 - 1) * (1 - h[:, None])
    offs = np.vstack([np.zeros(3), 0.5 * (2 * CHILD - 1), 0.9 * (2 * CHILD - 1)])
    T = space.U @ (rng.standard_normal((3, 3)) * 1e-3)
    return space, m, h, offs, T


def test_the_witness_slack_is_numpys_on_either_path(numpy_path, monkeypatch):
    """The compiled candidate points and slack agree with NumPy's to round-off; what
    kernels.witness_slack returns is NumPy's bit for bit (the compiled result where the probe found
    them equal, else NumPy's), and a compiled result that differs is refused by the probe."""
    rng = np.random.default_rng(np.random.SeedSequence().entropy)
    space, m, h, offs, T = _witness_inputs(rng)
    ref_psi, ref_slack = kernels.witness_slack_numpy(space, m, h, offs, T)
    Q, b, c = space.quadratic_forms
    psi, slack = kernels.get().witness_slack(m, h, offs, T, np.ascontiguousarray(Q.reshape(32, 4)), b, c)
    scale = np.abs(ref_slack).max()
    assert np.allclose(psi, ref_psi, rtol=1e-12, atol=0) and np.allclose(slack, ref_slack, rtol=0, atol=1e-12 * scale)
    monkeypatch.setattr(kernels, "WITNESS_SLACK_EXACT", None)
    got = kernels.witness_slack(space, m, h, offs, T)
    assert np.array_equal(got[0], ref_psi) and np.array_equal(got[1], ref_slack)
    # a batch of another size class is probed too (OpenBLAS may take another kernel for it)
    probed = kernels.WITNESS_SLACK_EXACT
    if probed:
        k = 2 * len(m) + 1
        more = kernels.witness_slack(space, np.resize(m, (k, 3)), np.resize(h, k), offs, T)
        ref_more = kernels.witness_slack_numpy(space, np.resize(m, (k, 3)), np.resize(h, k), offs, T)
        assert np.array_equal(more[1], ref_more[1])
        assert kernels.WITNESS_SLACK_EXACT is False or len(kernels.WITNESS_SLACK_EXACT) == len(probed) + 1
    # a compiled result one ulp off: the probe refuses it and NumPy's path runs from then on
    monkeypatch.setattr(kernels, "WITNESS_SLACK_EXACT", None)
    jit = kernels.get()

    class Off:
        def __getattr__(self, name):
            return getattr(jit, name)

        @staticmethod
        def witness_slack(*args):
            p, s = jit.witness_slack(*args)
            return p, np.nextafter(s, np.inf)

    monkeypatch.setattr(kernels, "get", lambda: Off())
    got = kernels.witness_slack(space, m, h, offs, T)
    assert kernels.WITNESS_SLACK_EXACT is False
    assert np.array_equal(got[1], ref_slack)
